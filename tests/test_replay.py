"""Tests for `canny_twin.replay.recorder`: headless .rrd recording of any MuJoCo model."""

from __future__ import annotations

import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
from rerun.chunk import RrdReader

from canny_twin.replay.recorder import ReplayRecorder, read_entity_paths, read_time_points

MJCF = """
<mujoco model="replay_test">
  <option timestep="0.002"/>
  <asset>
    <mesh name="tet" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.1"/>
    <hfield name="bumps" nrow="3" ncol="4" size="1 1 0.05 0.01"
            elevation="0 0.2 0.4 0.1  0.3 1 0.5 0.2  0 0.1 0.2 0"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.1" rgba="0.8 0.8 0.8 1"/>
    <geom name="terrain" type="hfield" hfield="bumps" pos="3 0 0"/>
    <body name="crate" pos="0 0 0.5">
      <freejoint/>
      <geom name="crate_box" type="box" size="0.1 0.2 0.05" rgba="1 0 0 1"/>
      <geom name="crate_mesh" type="mesh" mesh="tet" pos="0 0 0.1"/>
      <geom type="cylinder" size="0.03 0.1" pos="0.1 0 0" euler="0 90 0"/>
      <geom name="collider" type="box" size="0.12 0.22 0.06" group="3"/>
    </body>
    <body name="arm" pos="1 0 0.5">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom name="link" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
      <geom name="tip" type="sphere" size="0.03" pos="0.3 0 0" rgba="0 1 0 1"/>
      <geom name="blob" type="ellipsoid" size="0.02 0.03 0.04" pos="0.15 0 0"/>
    </body>
  </worldbody>
</mujoco>
"""

N_STEPS = 50


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(MJCF)


def _record(model: mujoco.MjModel, path: Path, n_steps: int = N_STEPS, **kwargs) -> None:
    data = mujoco.MjData(model)
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tip")
    with ReplayRecorder(model, path, recording_name="test", **kwargs) as rec:
        for i in range(n_steps):
            mujoco.mj_step(model, data)
            force = np.array([np.sin(i / 5.0), 0.0, -1.0])
            rec.log_step(
                data,
                scalars={"ft/force": force, "energy": float(i), "qpos0": data.qpos[0]},
                arrows={"push": (data.xpos[1], 0.1 * force)} if i % 10 < 5 else None,
                points={"com": data.xipos[1:]},
                geom_colors={tip: (i / n_steps, 1.0, 0.0, 1.0)},
            )


def test_records_expected_entities_and_time_points(model: mujoco.MjModel, tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    _record(model, path)

    assert path.is_file()
    assert not path.with_suffix(".rrd.tmp").exists()
    assert list(tmp_path.iterdir()) == [path]
    assert path.stat().st_size > 10_000

    entities = read_entity_paths(path)
    expected = {
        "world",
        "world/world/floor",
        "world/world/terrain",
        "world/crate",
        "world/crate/crate_box",
        "world/crate/crate_mesh",
        "world/crate/geom_4",  # the unnamed cylinder is geom 4
        "world/arm",
        "world/arm/link",
        "world/arm/tip",
        "world/arm/blob",
        "world/arrows/push",
        "world/points/com",
        "plots/ft/force/x",
        "plots/ft/force/y",
        "plots/ft/force/z",
        "plots/energy",
        "plots/qpos0",
    }
    assert expected <= entities
    assert "world/crate/collider" not in entities  # group 3 is not drawn

    # Every step gets one time point on both timelines, for moving bodies and scalars alike.
    np.testing.assert_array_equal(read_time_points(path, "step"), np.arange(N_STEPS))
    np.testing.assert_array_equal(read_time_points(path, "step", entity="world/arm"), np.arange(50))
    np.testing.assert_array_equal(
        read_time_points(path, "step", entity="plots/ft/force/x"), np.arange(N_STEPS)
    )
    sim_ns = read_time_points(path, "sim_time", entity="world/crate")
    expected_ns = np.round(np.arange(1, N_STEPS + 1) * model.opt.timestep * 1e9).astype(np.int64)
    np.testing.assert_allclose(sim_ns, expected_ns, atol=2)


def _rows(path: Path, entity: str, component: str) -> list[tuple[int, list]]:
    """(step, value) rows of one temporal component of one entity, sorted by step."""
    rows = []
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path != "/" + entity or "step" not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        steps = batch.column("step").to_pylist()
        values = batch.column(component).to_pylist()
        rows += [(s, v) for s, v in zip(steps, values, strict=True) if v is not None]
    return sorted(rows, key=lambda r: r[0])


def test_body_poses_are_world_poses_in_xyzw(model: mujoco.MjModel, tmp_path: Path) -> None:
    path = tmp_path / "poses.rrd"
    data = mujoco.MjData(model)
    data.qvel[6] = 20.0  # swing the hinge so the arm's quaternion is far from identity
    poses = []
    with ReplayRecorder(model, path, flush_every=7) as rec:  # several partial flushes
        for _ in range(20):
            mujoco.mj_step(model, data)
            rec.log_step(data)
            poses.append((data.xpos[2].copy(), data.xquat[2].copy()))
    quats = _rows(path, "world/arm", "Transform3D:quaternion")
    trans = _rows(path, "world/arm", "Transform3D:translation")
    assert [s for s, _ in quats] == list(range(20))
    for (_, q), (_, t), (xpos, xquat) in zip(quats, trans, poses, strict=True):
        w, x, y, z = xquat
        np.testing.assert_allclose(q[0], [x, y, z, w], atol=1e-6)
        np.testing.assert_allclose(t[0], xpos, atol=1e-6)
    assert abs(poses[-1][1][2]) > 0.1  # really rotated about y


def test_unchanged_colours_and_poses_are_not_relogged(
    model: mujoco.MjModel, tmp_path: Path
) -> None:
    path = tmp_path / "still.rrd"
    data = mujoco.MjData(model)
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tip")
    mujoco.mj_forward(model, data)
    with ReplayRecorder(model, path) as rec:
        for i in range(10):  # no stepping: nothing moves
            data.time = 0.01 * i
            rgba = (1.0, 0.0, 0.0, 1.0) if i >= 5 else model.geom_rgba[tip]
            rec.log_step(data, geom_colors={tip: rgba})
    colors = _rows(path, "world/arm/tip", "Ellipsoids3D:colors")
    assert [s for s, _ in colors] == [0, 5]  # the initial colour, then the one change
    assert colors[1][1] == [0xFF0000FF]
    assert [s for s, _ in _rows(path, "world/arm", "Transform3D:translation")] == [0]


def test_arrows_are_cleared_when_absent(model: mujoco.MjModel, tmp_path: Path) -> None:
    path = tmp_path / "arrows.rrd"
    data = mujoco.MjData(model)
    with ReplayRecorder(model, path) as rec:
        for i in range(6):
            mujoco.mj_step(model, data)
            arrows = {"f": (np.zeros(3), np.array([0.0, 0.0, 0.1 * i]))} if i < 3 else None
            rec.log_step(data, arrows=arrows)
    assert [s for s, _ in _rows(path, "world/arrows/f", "Arrows3D:vectors")] == [0, 1, 2]
    assert [s for s, _ in _rows(path, "world/arrows/f", "Clear:is_recursive")] == [3]


def test_awkward_names_and_wrong_data(model: mujoco.MjModel, tmp_path: Path) -> None:
    odd = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body name="arrows"><freejoint/><geom size="0.1"/></body>'
        '<body name="my arm"><geom name="a/b" size="0.1"/></body><body><geom size="0.1"/></body>'
        "</worldbody></mujoco>"
    )
    path = tmp_path / "odd.rrd"
    with ReplayRecorder(odd, path) as rec:
        assert rec.body_entities == [
            "world/world",
            "world/arrows_body",
            r"world/my\ arm",
            "world/body_3",
        ]
        rec.log_step(mujoco.MjData(odd), arrows={"f": (np.zeros(3), np.ones(3))})
        with pytest.raises(ValueError, match="bodies"):
            rec.log_step(mujoco.MjData(model))
    entities = read_entity_paths(path)
    assert {"world/arrows_body/geom_0", r"world/my\ arm/a\/b", "world/arrows/f"} <= entities


def test_geom_groups_filter(model: mujoco.MjModel, tmp_path: Path) -> None:
    path = tmp_path / "collision.rrd"
    _record(model, path, n_steps=3, geom_groups=(3,))
    entities = read_entity_paths(path)
    assert "world/crate/collider" in entities
    assert "world/crate/crate_box" not in entities


def test_exception_leaves_no_complete_looking_file(model: mujoco.MjModel, tmp_path: Path) -> None:
    path = tmp_path / "crash.rrd"
    data = mujoco.MjData(model)
    with pytest.raises(RuntimeError, match="boom"), ReplayRecorder(model, path) as rec:
        for i in range(10):
            mujoco.mj_step(model, data)
            rec.log_step(data, scalars={"i": float(i)})
        raise RuntimeError("boom")
    assert not path.exists()
    assert not path.with_suffix(".rrd.tmp").exists()
    assert list(tmp_path.iterdir()) == []


def test_unfinished_recording_is_only_a_tmp_file(model: mujoco.MjModel, tmp_path: Path) -> None:
    path = tmp_path / "live.rrd"
    data = mujoco.MjData(model)
    rec = ReplayRecorder(model, path)
    mujoco.mj_step(model, data)
    rec.log_step(data)
    rec.flush()
    assert not path.exists()
    assert path.with_suffix(".rrd.tmp").is_file()
    assert rec.close() == path
    assert path.is_file() and not path.with_suffix(".rrd.tmp").exists()
    assert rec.close() == path  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        rec.log_step(data)


def test_missing_directory_raises_clear_error(model: mujoco.MjModel, tmp_path: Path) -> None:
    path = tmp_path / "does" / "not" / "exist" / "run.rrd"
    with pytest.raises(FileNotFoundError, match="does not exist"):
        ReplayRecorder(model, path)
    assert not (tmp_path / "does").exists()


def test_scalar_shape_change_is_an_error(model: mujoco.MjModel, tmp_path: Path) -> None:
    data = mujoco.MjData(model)
    with (
        pytest.raises(ValueError, match="changed shape"),
        ReplayRecorder(model, tmp_path / "bad.rrd") as rec,
    ):
        rec.log_step(data, scalars={"f": np.zeros(3)})
        rec.log_step(data, scalars={"f": np.zeros(2)})
    assert list(tmp_path.iterdir()) == []


def test_step_logging_is_fast(tmp_path: Path) -> None:
    """A ~15-body model must log a step in well under 5 ms."""
    links = "".join(
        f'<body name="b{i}" pos="{i * 0.3} 0 0.2"><freejoint/>'
        f'<geom type="box" size="0.1 0.1 0.1"/><geom type="sphere" size="0.05" pos="0 0 0.1"/>'
        "</body>"
        for i in range(15)
    )
    model = mujoco.MjModel.from_xml_string(
        f'<mujoco><worldbody><geom type="plane" size="5 5 0.1"/>{links}</worldbody></mujoco>'
    )
    data = mujoco.MjData(model)
    n = 300
    elapsed = 0.0
    with ReplayRecorder(model, tmp_path / "speed.rrd") as rec:
        for _ in range(n):
            mujoco.mj_step(model, data)
            t0 = time.perf_counter()
            rec.log_step(data, scalars={"ft/force": data.qvel[:3], "t": data.time})
            elapsed += time.perf_counter() - t0
        t0 = time.perf_counter()
    elapsed += time.perf_counter() - t0  # closing (final flush) counts too
    assert elapsed / n < 2e-3, f"{elapsed / n * 1e3:.3f} ms per step"
