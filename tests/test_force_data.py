"""Force datasets: format, reproducibility, validation on load, resumption, statistics."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from canny_twin.data import force_data as fd

TINY = 300  # frames: a few presses


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One tiny vinyl-motion set."""
    out = tmp_path_factory.mktemp("force")
    return fd.generate("vinyl_motion_test", out_dir=out, seed=5, frames=TINY, progress=False)


def test_file_has_the_documented_datasets_attributes_and_manifest(tiny: Path) -> None:
    data = fd.load(tiny)
    assert data.frames == TINY
    for name, (shape, dtype) in fd.FIELDS.items():
        array = getattr(data, name)
        assert array.shape == (TINY, *shape) and array.dtype == np.dtype(dtype), name
    assert data.attrs["format"] == "canny-force-v1" and data.attrs["rate_hz"] == 50
    assert data.attrs["floor"] == "vinyl" and data.attrs["motion"] is True
    assert data.attrs["seed"] == 5 and data.attrs["frames"] == TINY
    contact = data.contact.astype(bool)
    assert np.isnan(data.impact_point[~contact]).all()
    assert np.isfinite(data.impact_point[contact]).all()
    manifest = json.loads(fd.manifest_path(tiny).read_text())
    assert manifest["sha256"] == fd.sha256(tiny) and manifest["frames"] == TINY
    assert manifest["config"]["floor"]["friction"] == 0.9  # the Floor's parameters
    assert {"mujoco", "numpy", "canny-twin"} <= set(manifest["versions"])
    assert not list(tiny.parent.glob("*.tmp"))  # atomic: nothing left behind


def test_same_seed_gives_identical_bytes_and_another_seed_other_data(
    tiny: Path, tmp_path: Path
) -> None:
    again = fd.generate("vinyl_motion_test", out_dir=tmp_path, seed=5, frames=TINY, progress=False)
    assert again.read_bytes() == tiny.read_bytes()
    other = fd.generate(
        "vinyl_motion_test", out_dir=tmp_path / "b", seed=6, frames=TINY, progress=False
    )
    assert not np.array_equal(fd.load(other).ft, fd.load(tiny).ft)


def test_episodes_are_contiguous_resets_of_30_to_60_seconds(tmp_path: Path) -> None:
    path = fd.generate("vinyl_rest_test", out_dir=tmp_path, seed=1, frames=3200, progress=False)
    data = fd.load(path)
    slices = data.episode_slices()
    assert [data.episode[s][0] for s in slices] == list(range(len(slices)))
    lengths = [s.stop - s.start for s in slices]
    assert len(lengths) >= 2
    assert all(1500 <= n <= 3000 for n in lengths[:-1])
    assert np.abs(data.twist).max() < 0.05  # at rest (a push rocks the wheel servos a little)
    assert (data.command == 0.0).all()


def test_impact_share_and_force_magnitudes_are_in_the_thesis_range(tmp_path: Path) -> None:
    path = fd.generate("vinyl_motion_train", out_dir=tmp_path, seed=2, frames=2000, progress=False)
    stats = fd.statistics(fd.load(path))
    assert 0.3 < stats["impact_share"] < 0.7  # Table 3.1: 0.42-0.52
    assert 10.0 < stats["mean_force"] < 25.0  # Table 3.1: 9.8-17.5 N
    assert stats["max_force"] <= 55.0
    assert 0.2 < stats["mean_v"] < 0.5
    assert stats["impact_sequences"] >= 6
    assert stats["e_F_unfiltered"] > 2.0  # motion disturbs the raw reading


def test_missing_file_and_missing_manifest_raise_file_not_found(tiny: Path, tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="nothing.h5"):
        fd.load(tmp_path / "nothing.h5")
    lone = tmp_path / "lone.h5"
    shutil.copy(tiny, lone)
    with pytest.raises(FileNotFoundError, match="manifest"):
        fd.load(lone)
    assert fd.load(lone, verify=False).frames == TINY


def copy_set(path: Path, folder: Path) -> Path:
    folder.mkdir(exist_ok=True)
    shutil.copy(path, folder / path.name)
    shutil.copy(fd.manifest_path(path), folder / fd.manifest_path(path).name)
    return folder / path.name


def test_truncated_file_gives_a_clear_value_error(tiny: Path, tmp_path: Path) -> None:
    path = copy_set(tiny, tmp_path)
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="truncated"):
        fd.load(path)
    with pytest.raises(ValueError, match="truncated or corrupt"):
        fd.load(path, verify=False)  # HDF5 itself refuses it


def test_changed_byte_gives_a_checksum_value_error(tiny: Path, tmp_path: Path) -> None:
    path = copy_set(tiny, tmp_path)
    raw = bytearray(path.read_bytes())
    raw[-100] ^= 0xFF  # inside the last dataset's data
    path.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="sha256"):
        fd.load(path)


def test_missing_or_misshaped_dataset_gives_a_value_error_naming_it(
    tiny: Path, tmp_path: Path
) -> None:
    path = tmp_path / "bad.h5"
    shutil.copy(tiny, path)
    with h5py.File(path, "a") as f:
        del f["imu"]
    with pytest.raises(ValueError, match="'imu'"):
        fd.load(path, verify=False)
    with h5py.File(path, "a") as f:
        f.create_dataset("imu", data=np.zeros((TINY, 5), np.float32))
    with pytest.raises(ValueError, match="'imu'.*expected"):
        fd.load(path, verify=False)


def test_suite_skips_complete_sets_and_regenerates_broken_ones(tmp_path: Path) -> None:
    sets = ["carpet_motion_test", "vinyl_rest_test"]
    kwargs = {"seed": 3, "scale": 0.01, "workers": 1, "sets": sets, "progress": False}
    first = fd.generate_suite(tmp_path, **kwargs)
    assert not any(m.get("skipped") for m in first.values())
    carpet, rest = (tmp_path / f"{s}.h5" for s in sets)
    stamp = rest.stat().st_mtime_ns
    # an interrupted run: a half-written temporary, a file whose manifest was never written
    (tmp_path / "carpet_motion_test.h5.tmp").write_bytes(b"partial")
    fd.manifest_path(carpet).unlink()
    second = fd.generate_suite(tmp_path, **kwargs)
    assert second["vinyl_rest_test"]["skipped"] and rest.stat().st_mtime_ns == stamp
    assert not second["carpet_motion_test"].get("skipped")
    assert second["carpet_motion_test"]["sha256"] == first["carpet_motion_test"]["sha256"]
    assert not list(tmp_path.glob("*.tmp"))
    fd.load(carpet)


def test_two_workers_write_the_same_bytes_as_one(tmp_path: Path) -> None:
    sets = ["vinyl_motion_val", "carpet_motion_test"]
    one = fd.generate_suite(tmp_path / "one", scale=0.01, workers=1, sets=sets, progress=False)
    two = fd.generate_suite(tmp_path / "two", scale=0.01, workers=2, sets=sets, progress=False)
    assert {k: m["sha256"] for k, m in one.items()} == {k: m["sha256"] for k, m in two.items()}


def test_set_seeds_differ_per_set_and_follow_the_suite_seed() -> None:
    seeds = {fd.set_seed(0, name) for name in fd.SUITE}
    assert len(seeds) == len(fd.SUITE)
    assert fd.set_seed(0, "vinyl_motion_train") != fd.set_seed(1, "vinyl_motion_train")


def test_suite_sizes_are_those_of_table_3_1() -> None:
    sizes = {name: s.frames for name, s in fd.SUITE.items()}
    assert sizes == {
        "vinyl_motion_train": 42180,
        "vinyl_motion_val": 12545,
        "vinyl_motion_test": 26334,
        "vinyl_rest_test": 32847,
        "stone_motion_test": 13370,
        "carpet_motion_test": 10539,
    }


def test_cli_generates_the_requested_sets_and_prints_their_statistics(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "missing" / "force"  # an output folder is created with its parents
    code = fd.main(
        [
            "--out",
            str(out),
            "--scale",
            "0.005",
            "--sets",
            "carpet_motion_test",
            "--workers",
            "1",
            "--quiet",
        ]
    )
    assert code == 0
    assert (out / "carpet_motion_test.h5").is_file()
    assert "carpet_motion_test" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_:
        fd.main(["--out", str(tmp_path), "--sets", "marble_motion_test"])
    assert exit_.value.code == 2
    assert "argument --sets: unknown name 'marble_motion_test'" in capsys.readouterr().err
