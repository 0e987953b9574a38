"""Whether this process can render offscreen: tests that render skip without a GL backend."""

from __future__ import annotations

import os
from functools import cache

import mujoco
import pytest


@cache
def gl_works() -> bool:
    """Whether an offscreen OpenGL context can be made with this process' MUJOCO_GL."""
    try:
        model = mujoco.MjModel.from_xml_string("<mujoco/>")
        with mujoco.Renderer(model, 8, 8) as renderer:
            renderer.update_scene(mujoco.MjData(model))
            renderer.render()
    except Exception:
        return False
    return True


def needs_gl() -> None:
    if not gl_works():
        pytest.skip(f"no OpenGL backend for MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}")
