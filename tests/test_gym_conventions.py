"""Gymnasium conventions out of the box, on every registered id with its default arguments:
Gymnasium's and Stable-Baselines3's env checkers, a headless OpenGL backend chosen by
``import canny_twin``, and default cameras that see the robot rather than a wall."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import textwrap
import warnings

# isort: off
import canny_twin  # noqa: F401  first: registers the ids and, headless, sets MUJOCO_GL for mujoco

# isort: on
import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gl_support import gl_works, needs_gl
from gymnasium.utils.env_checker import check_env, data_equivalence
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from canny_twin.envs import REGISTRATIONS
from canny_twin.gl import choose_gl_backend

IDS = [reg.id for reg in REGISTRATIONS]
# Unavoidable by design: the action is a physical twist (m/s, rad/s), not a [-1, 1] box; and,
# headless, human mode says once that it renders offscreen.
EXPECTED_WARNINGS = (
    "symmetric and normalized",
    "rendering offscreen instead",
)


def unexpected(caught: list[warnings.WarningMessage]) -> list[str]:
    messages = [str(w.message) for w in caught]
    return [m for m in messages if not any(e in m for e in EXPECTED_WARNINGS)]


# --- env checkers ------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env_passes_with_default_arguments(
    env_id: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Human mode must not open a window in a test run: without a display it renders offscreen.
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make(env_id).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=not gl_works())
    env.close()
    assert unexpected(caught) == []


@pytest.mark.parametrize("env_id", IDS)
def test_stable_baselines3_check_env_passes_with_default_arguments(env_id: str) -> None:
    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env)
    env.close()
    assert unexpected(caught) == []


def test_force_infos_of_the_same_seed_and_action_are_equal() -> None:
    # The old check_env failure: without contact the impact point was NaN, and NaN != NaN under
    # np.allclose and ==, though the step was the same. The env's default is now a finite 0.
    env = gym.make("CannyForce-v0").unwrapped
    action = np.array([0.3, -0.2, 0.4], np.float32)
    infos = []
    for _ in range(2):
        env.reset(seed=123)
        infos.append(env.step(action)[4])
    a, b = infos
    assert not a["contact"] and (a["impact_point"] == 0.0).all()
    assert data_equivalence(a, b, exact=True)
    env.close()


# --- headless OpenGL backend -------------------------------------------------------------------
def _choose(environ: dict[str, str], libs: set[str], platform: str = "linux") -> str | None:
    return choose_gl_backend(
        environ,
        platform=platform,
        find_library=lambda name: f"lib{name}.so" if name in libs else None,
    )


@pytest.mark.parametrize(
    ("environ", "libs", "platform", "chosen"),
    [
        ({}, {"EGL", "OSMesa"}, "linux", "egl"),
        ({}, {"OSMesa"}, "linux", "osmesa"),
        ({"MUJOCO_GL": "osmesa"}, {"EGL"}, "linux", None),  # the user's choice stands
        ({"DISPLAY": ":0"}, {"EGL"}, "linux", None),  # GLFW on the display
        ({"WAYLAND_DISPLAY": "wayland-0"}, {"EGL"}, "linux", None),
        ({}, {"EGL"}, "darwin", None),  # macOS and Windows always have a display
    ],
)
def test_gl_backend_choice(
    environ: dict[str, str], libs: set[str], platform: str, chosen: str | None
) -> None:
    before = dict(environ)
    assert _choose(environ, libs, platform) == chosen
    expected = before if chosen is None else {**before, "MUJOCO_GL": chosen}
    assert environ == expected


def test_gl_backend_choice_says_which_in_one_log_line(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO, logger="canny_twin"):
        _choose({}, {"OSMesa"})
    assert [(r.name, r.levelno) for r in caplog.records] == [("canny_twin", logging.INFO)]
    assert "MUJOCO_GL=osmesa" in caplog.records[0].getMessage()
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="canny_twin"):
        assert _choose({}, set()) is None  # nothing to choose: say so, change nothing
    assert [r.levelno for r in caplog.records] == [logging.WARNING]


def _headless_python(code: str) -> subprocess.CompletedProcess[str]:
    environ = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    environ.pop("WAYLAND_DISPLAY", None)
    environ.pop("PYOPENGL_PLATFORM", None)
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        env=environ,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_import_canny_twin_renders_headless_without_mujoco_gl_and_stays_light() -> None:
    import ctypes.util

    if not (ctypes.util.find_library("EGL") or ctypes.util.find_library("OSMesa")):
        pytest.skip("neither libEGL nor libOSMesa installed")
    done = _headless_python(
        """
        import logging, os, sys
        logging.basicConfig(level=logging.INFO, format="%(name)s %(levelname)s %(message)s")
        import canny_twin
        assert "mujoco" not in sys.modules, "import canny_twin imported mujoco"
        print("MUJOCO_GL", os.environ["MUJOCO_GL"])
        import gymnasium as gym
        env = gym.make("CannyForce-v0", render_mode="rgb_array", width=64, height=48)
        env.reset(seed=0)
        frame = env.render()
        print("frame", frame.shape, frame.dtype, float(frame.std()))
        """
    )
    assert done.returncode == 0, done.stderr[-3000:]
    backend = done.stdout.split("MUJOCO_GL ")[1].split()[0]
    assert backend in ("egl", "osmesa")
    lines = [line for line in done.stderr.splitlines() if line.startswith("canny_twin ")]
    assert len(lines) == 1 and f"MUJOCO_GL={backend}" in lines[0], done.stderr
    shape, _, std = done.stdout.split("frame ")[1].rsplit(" ", 2)
    assert "(48, 64, 3)" in shape and float(std) > 5.0


# --- default cameras ---------------------------------------------------------------------------
def robot_pixels(env: gym.Env, *, robot_only: bool) -> np.ndarray:
    """Mask of the pixels that show a robot geom in a segmentation render of the env's camera;
    ``robot_only`` hides the world (geom groups 0 and 1: floor, walls, furniture, people)."""
    base = env.unwrapped
    model, data = base.twin.model, base.twin.data
    robot = np.zeros(model.nbody, bool)
    robot[list(base.twin.ids.robot_bodies)] = True
    option = mujoco.MjvOption()
    if robot_only:
        option.geomgroup[0] = option.geomgroup[1] = 0
    renderer = base._get_renderer()
    renderer.update_scene(data, camera=base._camera_id, scene_option=option)
    renderer.enable_segmentation_rendering()
    try:
        seg = renderer.render()
    finally:
        renderer.disable_segmentation_rendering()
    ids, types = seg[..., 0], seg[..., 1]
    geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
    body = model.geom_bodyid[np.where(geom, ids, 0)]
    return geom & robot[body]


def view(env: gym.Env) -> tuple[float, float, float]:
    """(share of the frame the robot covers, share of it not hidden by the world, rgb std)."""
    frame = env.render()
    alone = robot_pixels(env, robot_only=True)
    seen = robot_pixels(env, robot_only=False) & alone
    return float(alone.mean()), float(seen.sum() / max(alone.sum(), 1)), float(frame.std())


SMALL = {"render_mode": "rgb_array", "width": 96, "height": 96}


@pytest.mark.parametrize("env_id", IDS)
def test_default_camera_sees_the_whole_robot_for_several_seeds(env_id: str) -> None:
    needs_gl()
    env = gym.make(env_id, **SMALL)
    for seed in range(4):
        env.reset(seed=seed)
        # a few steps driving forward too: in a room the robot soon touches what it drove at
        for steps in (0, 60):
            for _ in range(steps):
                *_, terminated, truncated, _ = env.step(np.array([0.6, 0.0, 0.0], np.float32))
                if terminated or truncated:
                    break
            cover, visible, std = view(env)
            where = f"{env_id} seed {seed} after {steps} steps"
            assert cover > 0.03, f"{where}: the robot covers {cover:.1%} of the frame"
            assert visible > 0.95, f"{where}: only {visible:.0%} of the robot is in view"
            assert std > 20.0, f"{where}: a flat frame (pixel std {std:.1f})"
    env.close()


def test_the_occlusion_measure_sees_the_wall_in_front_of_the_follow_camera() -> None:
    # The measure can fail: the old default, "follow", looks from inside a wall of room 0 at
    # reset(seed=0) and shows a nearly flat grey frame.
    needs_gl()
    env = gym.make("CannyCollision-v0", camera_name="follow", **SMALL)
    env.reset(seed=0)
    cover, visible, std = view(env)
    env.close()
    assert cover > 0.03 and visible < 0.5 and std < 20.0


# --- pure hooks ---------------------------------------------------------------------------------
def _world_state(env) -> tuple:
    twin = env.unwrapped.twin
    return (twin.data.time, twin.data.qpos.copy(), twin.data.qvel.copy(), twin._noise_row,
            twin.rng.bit_generator.state["state"]["state"])  # fmt: skip


@pytest.mark.parametrize("env_id", IDS)
def test_observation_reward_and_info_hooks_only_compute(env_id: str) -> None:
    """After a step, _get_obs, _get_rew and _get_info change nothing (physics, sensor noise,
    generators) and give the same values when called again: the step's state changes all
    happen in _actuate."""
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    action = np.array([0.2, 0.1, 0.3])
    env.step(action)
    before = _world_state(env)
    command = env._command(action)
    first = (env._get_obs(), env._get_rew(command), env._terminated(), env._get_info())
    second = (env._get_obs(), env._get_rew(command), env._terminated(), env._get_info())
    after = _world_state(env)
    assert before[0] == after[0] and before[3:] == after[3:]
    np.testing.assert_array_equal(before[1], after[1])
    np.testing.assert_array_equal(before[2], after[2])
    assert data_equivalence(first, second)
    env.close()
