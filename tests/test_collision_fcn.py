"""The collision network (canny_twin.learners.collision_fcn, thesis Sec. 4.3)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from canny_twin.learners import collision_fcn as fcn

torch.set_num_threads(1)  # tiny tensors: threads only contend on a shared 2-core machine


def _map(seed: int = 0, shape: tuple[int, int] = (22, 18)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.choice([0.0, 0.5, 1.0], size=shape, p=[0.6, 0.2, 0.2]).astype(np.float32)


def _model(n: int = 16) -> fcn.DilatedFCN:
    torch.manual_seed(0)
    return fcn.DilatedFCN(n).eval()


def test_dilated_fcn_has_289443_parameters_at_n_60() -> None:
    assert fcn.count_parameters(fcn.DilatedFCN(60)) == 289_443


@pytest.mark.parametrize("n", [20, 60, 100])
def test_receptive_field_equals_the_patch_size(n: int) -> None:
    model = fcn.DilatedFCN(n)
    assert model.receptive_field == n
    assert model(torch.zeros(1, 1, n, n)).shape == (1, 2, 1, 1)
    assert fcn.LeNet(n).receptive_field == n


def test_patch_classification_and_segmentation_agree() -> None:
    """At multiples of 90 deg the rotations are exact: same cells, same probabilities."""
    model, occ = _model(), _map()
    per = fcn.segment_rotations(model, occ)
    rows, cols = np.meshgrid(np.arange(occ.shape[0]), np.arange(occ.shape[1]), indexing="ij")
    rows, cols = rows.ravel(), cols.ravel()
    for j in (0, 2, 4, 6):
        patches = fcn.patches_for_cells(occ, rows, cols, j * np.pi / 4, model.n)
        np.testing.assert_allclose(
            fcn.classify_patches(model, patches), per[j][rows, cols], atol=1e-5
        )


def test_diagonal_rotations_match_patches_on_a_room_map() -> None:
    """At 45 deg the segmentation resamples twice (map to rotated frame, back): on a real room
    map each cell's rotated-frame point stays within half a cell diagonal of the cell centre,
    and the outputs follow the patches of the same heading, not of the mirrored heading (a
    rotation-direction or half-cell mismatch would break either)."""
    from canny_twin.scenes.mapping import occupancy_map
    from canny_twin.scenes.rooms import generate_room

    occ = occupancy_map(generate_room(3), n_poses=20)
    torch.manual_seed(0)
    model = fcn.DilatedFCN(20).eval()
    per = fcn.segment_rotations(model, occ)
    rng = np.random.default_rng(0)
    known = np.argwhere(occ != 0.5)
    pick = known[rng.choice(len(known), 400, replace=False)]
    for j in (1, 3, 5, 7):
        rot = fcn.rotation(occ.shape, j)
        back = rot.back.reshape(occ.shape)[pick[:, 0], pick[:, 1]]
        a, b = np.divmod(back, rot.rot_shape[1])
        pts = np.array([rot.point(int(x), int(y)) for x, y in zip(a, b, strict=True)])
        err = np.hypot(pts[:, 0] - pick[:, 1] - 0.5, pts[:, 1] - pick[:, 0] - 0.5)
        assert err.max() <= np.sqrt(0.5) + 1e-6
        s = per[j][pick[:, 0], pick[:, 1]]
        corr = {}
        for sign in (1, -1):
            patches = fcn.patches_for_cells(occ, pick[:, 0], pick[:, 1], sign * j * np.pi / 4, 20)
            corr[sign] = np.corrcoef(fcn.classify_patches(model, patches), s)[0, 1]
        assert corr[1] > 0.8 and corr[1] > corr[-1] + 0.3, corr


def test_segmentation_fuses_by_maximum_and_restores_unknown() -> None:
    model, occ = _model(), _map(1)
    per = fcn.segment_rotations(model, occ)
    out = fcn.segment(model, occ)
    known = occ != 0.5
    np.testing.assert_allclose(out[known], np.maximum.reduce(per)[known], atol=1e-6)
    assert (out[~known] == 0.5).all()
    mean = fcn.segment(model, occ, fuse="mean")
    np.testing.assert_allclose(mean[known], np.mean(per, axis=0)[known], atol=1e-6)
    assert (mean[known] <= out[known] + 1e-6).all() and (mean[~known] == 0.5).all()
    with pytest.raises(ValueError, match="fuse"):
        fcn.segment(model, occ, fuse="median")
    both = fcn.segment_fusions(model, occ, ("max", "mean"))  # one network pass for both
    assert np.array_equal(both["max"], out) and np.array_equal(both["mean"], mean)


def test_lenet_patchwise_equals_patch_by_patch() -> None:
    torch.manual_seed(0)
    model, occ = fcn.LeNet(16).eval(), _map(2, (20, 20))
    full = fcn.segment_patchwise(model, occ, rotations=1, restore_unknown=False)
    rows, cols = np.meshgrid(np.arange(20), np.arange(20), indexing="ij")
    p = fcn.classify_patches(model, fcn.patches_for_cells(occ, rows.ravel(), cols.ravel(), 0.0, 16))
    np.testing.assert_allclose(full.ravel(), p, atol=1e-5)
    assert fcn.segment_upsampled(model, occ).shape == occ.shape


def test_training_repeats_with_the_seed() -> None:
    rng = np.random.default_rng(0)
    labels = rng.integers(0, 2, 32)
    patches = np.zeros((32, 16, 16), np.float32)
    patches[labels == 1, 8, 8] = 1.0  # collision: the centre cell is occupied

    def source(i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return patches[i], labels[i]

    runs = []
    for _ in range(2):
        model = fcn.DilatedFCN(16)
        info = fcn.train(model, source, 32, fcn.TrainConfig(epochs=2, lr=0.1, seed=0))
        runs.append((info["loss"], [p.detach().clone() for p in model.parameters()]))
    assert runs[0][0] == runs[1][0]
    assert all(torch.equal(a, b) for a, b in zip(runs[0][1], runs[1][1], strict=True))


def test_an_interrupted_training_resumes_to_the_same_model(tmp_path: Path) -> None:
    """Killed after epoch 2 of 3 and started again on its resume file, a training ends with the
    weights and loss of a run that was never interrupted, random patch draws included."""
    labels = np.random.default_rng(1).integers(0, 2, 48)

    def make_source():
        rng = np.random.default_rng(7)

        def source(i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            patches = rng.normal(0.0, 0.1, (len(i), 16, 16)).astype(np.float32)
            patches[labels[i] == 1, 8, 8] += 1.0
            return patches, labels[i]

        source.rng = rng
        return source

    cfg = fcn.TrainConfig(epochs=3, lr=0.1, seed=0, batch=16)
    whole = fcn.DilatedFCN(16)
    info = fcn.train(whole, make_source(), 48, cfg)

    class Killed(Exception):
        pass

    def kill_after_two(line: str) -> None:
        if line.startswith("epoch 2/"):
            raise Killed

    resume = tmp_path / "run.resume.pt"
    with pytest.raises(Killed):
        fcn.train(fcn.DilatedFCN(16), make_source(), 48, cfg, log=kill_after_two, resume=resume)
    lines: list[str] = []
    again = fcn.DilatedFCN(16)
    info2 = fcn.train(again, make_source(), 48, cfg, log=lines.append, resume=resume)
    assert lines[0].startswith("resumed after epoch 2/3") and len(lines) == 2
    assert info2["loss"] == info["loss"]
    assert all(
        torch.equal(a, b) for a, b in zip(whole.parameters(), again.parameters(), strict=True)
    )
    # a resume file of another configuration is not used
    other = fcn.TrainConfig(epochs=3, lr=0.05, seed=0, batch=16)
    lines.clear()
    fcn.train(fcn.DilatedFCN(16), make_source(), 48, other, log=lines.append, resume=resume)
    assert lines[0].startswith("not resuming from run.resume.pt")


def test_checkpoint_round_trip_and_corrupt_file(tmp_path: Path) -> None:
    model = _model()
    path = fcn.save_checkpoint(model, tmp_path / "m.pt")
    again = fcn.load_checkpoint(path)
    assert isinstance(again, fcn.DilatedFCN) and again.n == 16
    occ = _map()
    np.testing.assert_array_equal(fcn.segment(model, occ), fcn.segment(again, occ))
    bad = tmp_path / "bad.pt"
    bad.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="corrupt|truncated|not a"):
        fcn.load_checkpoint(bad)
    with pytest.raises(ValueError, match="does not exist"):
        fcn.load_checkpoint(tmp_path / "missing.pt")


def test_bad_inputs_raise() -> None:
    model = _model()
    with pytest.raises(ValueError, match="float"):
        fcn.segment(model, np.zeros((10, 10), np.int32))
    with pytest.raises(ValueError, match="2-D"):
        fcn.segment(model, np.zeros((1, 10, 10), np.float32))
    with pytest.raises(ValueError, match="shape"):
        fcn.classify_patches(model, np.zeros((2, 19, 19), np.float32))
    with pytest.raises(ValueError, match="multiple of 4"):
        fcn.DilatedFCN(30)


@pytest.mark.parametrize("shape", [(2, 4, 37, 30), (1, 4, 16, 17)])
def test_dft_conv2d_equals_the_dilated_convolution(shape: tuple[int, ...]) -> None:
    torch.manual_seed(0)
    conv = torch.nn.Conv2d(4, 6, 3, dilation=4)
    x = torch.randn(*shape)
    with torch.no_grad():
        torch.testing.assert_close(fcn.dft_conv2d(x, conv), conv(x), atol=2e-5, rtol=1e-4)


def test_dft_and_direct_segmentation_agree() -> None:
    model, occ = fcn.DilatedFCN(20).eval(), _map(3, (30, 26))
    a = fcn.segment_rotations(model, occ, method="dft")
    b = fcn.segment_rotations(model, occ, method="direct")
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, atol=1e-5)
