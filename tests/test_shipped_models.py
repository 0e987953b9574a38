"""The trained models in models/: each matches its manifest, and a damaged one is refused."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from canny_twin.data import shipped
from canny_twin.provenance import PACKAGES, sha256

NAMES = shipped.names()


def test_models_are_shipped():
    # the full runs' models the main job evaluates (benchmarks/force_filters.py --ship, ...)
    for name in ("force_tdnn", "force_kalman", "force_lowpass"):
        assert name in NAMES, f"{name} is not shipped in models/"


@pytest.mark.parametrize("name", NAMES)
def test_every_manifest_matches_its_file(name):
    info = shipped.manifest(name)
    path = shipped.MODELS_DIR / info["file"]
    assert path.is_file(), path
    assert sha256(path) == info["sha256"]
    assert path.stat().st_size == info["bytes"]
    for key in ("command", "commit", "data", "figures", "description"):
        assert info[key], f"{name}: manifest field {key!r} is empty"
    assert set(PACKAGES) <= set(info["versions"]), "manifest lacks library versions"
    assert shipped.verified_file(name) == path


@pytest.mark.parametrize("name", NAMES)
def test_every_shipped_model_loads(name):
    kind = shipped.manifest(name)["kind"]
    path = shipped.verified_file(name)
    if kind == "tdnn":
        from canny_twin.learners.tdnn import load_checkpoint

        assert load_checkpoint(path).config.memory >= 0
    elif kind == "tdnn_runtime":
        from canny_twin.learners.tdnn import load_checkpoint
        from canny_twin.robot.perception import TDNNRuntime

        runtime = TDNNRuntime.load(path)
        source = shipped.manifest(name)["data"]
        assert source["sha256"] == shipped.manifest(source["model"])["sha256"], (
            "the runtime was exported from another checkpoint than the shipped one"
        )
        checkpoint = load_checkpoint(shipped.verified_file(source["model"])).runtime
        for key, value in checkpoint.arrays().items():
            np.testing.assert_array_equal(runtime.arrays()[key], value, err_msg=key)
    elif kind == "contact_types":
        from canny_twin.learners.contact_types import load_checkpoint

        assert sum(p.numel() for p in load_checkpoint(path).parameters()) > 0
    elif kind == "contact_types_runtime":
        from canny_twin.learners.contact_types import load_checkpoint
        from canny_twin.robot.contact_events import ContactTypeRuntime

        runtime = ContactTypeRuntime.load(path)
        source = shipped.manifest(name)["data"]
        assert source["sha256"] == shipped.manifest(source["model"])["sha256"], (
            "the runtime was exported from another checkpoint than the shipped one"
        )
        sd = load_checkpoint(shipped.verified_file(source["model"])).state_dict()
        np.testing.assert_allclose(runtime.arrays()["w1"], sd["conv.0.weight"].numpy())
    elif kind == "push_ppo":
        import gymnasium as gym

        import canny_twin  # noqa: F401  (registers the ids)
        from canny_twin.learners.push_policy import load_policy

        env = gym.make("CannyPush-v0", participant=0)
        obs, _ = env.reset(seed=0)
        assert env.action_space.contains(load_policy(path).act(obs))
    elif kind == "collision_fcn":
        from canny_twin.learners.collision_fcn import load_checkpoint

        assert sum(p.numel() for p in load_checkpoint(path).parameters()) > 0
    else:
        assert json.loads(path.read_text())


def _copy(tmp_path, name="force_tdnn"):
    info = shipped.manifest(name)
    shutil.copy(shipped.manifest_path(name), tmp_path)
    shutil.copy(shipped.MODELS_DIR / info["file"], tmp_path)
    return tmp_path / info["file"]


def test_an_edited_model_is_refused_with_its_name(tmp_path):
    path = _copy(tmp_path)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped byte in the weights
    path.write_bytes(bytes(data))
    with pytest.raises(shipped.ShippedModelError, match="force_tdnn.*sha256.*retrain with"):
        shipped.verified_file("force_tdnn", root=tmp_path)


def test_a_truncated_model_is_refused(tmp_path):
    path = _copy(tmp_path)
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(shipped.ShippedModelError, match="truncated"):
        shipped.verified_file("force_tdnn", root=tmp_path)


def test_a_missing_model_names_what_is_there(tmp_path):
    _copy(tmp_path)
    with pytest.raises(shipped.ShippedModelError, match="no shipped model 'nope'.*force_tdnn"):
        shipped.verified_file("nope", root=tmp_path)
    (tmp_path / "force_tdnn.pt").unlink()
    with pytest.raises(shipped.ShippedModelError, match="is missing"):
        shipped.verified_file("force_tdnn", root=tmp_path)


def test_publish_writes_file_then_manifest(tmp_path):
    src = tmp_path / "src.json"
    src.write_text('{"order": 4}')
    root = tmp_path / "models"
    shipped.publish("demo", src, kind="lowpass", description="d", command="c", data={"x": 1},
                    figures={"e": 1.0}, root=root)  # fmt: skip
    info = shipped.manifest("demo", root)
    assert info["file"] == "demo.json" and info["sha256"] == sha256(root / "demo.json")
    assert not list(root.glob("*.tmp"))
    assert shipped.load_json_model("demo", root) == {"order": 4}


def test_the_models_travel_with_a_wheel(monkeypatch, tmp_path):
    """Every shipped file matches the package data of ``canny_twin.models`` (the environments
    perceive contact with one of them), and an installed copy without the checkout's models/
    finds the packaged one."""
    import fnmatch

    import tomllib

    from canny_twin import model_store
    from canny_twin.provenance import REPO

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert project["package-dir"]["canny_twin.models"] == "models"
    patterns = project["package-data"]["canny_twin.models"]
    for path in shipped.MODELS_DIR.iterdir():
        if path.is_file():
            assert any(fnmatch.fnmatch(path.name, p) for p in patterns), f"{path.name} not packaged"
    monkeypatch.setattr(model_store, "REPO", tmp_path)  # no models/ there, as in site-packages
    assert model_store._models_dir() == Path(model_store.__file__).resolve().parent / "models"
