"""MuJoCo's OpenGL backend, chosen headless when nothing else is: run by ``import canny_twin``.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is imported, and without it uses GLFW, which
needs a display: on a headless Linux machine every render (and Gymnasium's ``check_env``, which
renders) then fails with ``GLFWError: X11: The DISPLAY environment variable is missing``.
:func:`choose_gl_backend` fills that gap before the environments import MuJoCo. It only acts on
Linux when ``MUJOCO_GL`` is unset and there is no display (no ``DISPLAY``, no
``WAYLAND_DISPLAY``): it sets ``MUJOCO_GL=egl`` where ``libEGL`` is installed, else
``MUJOCO_GL=osmesa`` where ``libOSMesa`` is, and says which in one line on the ``canny_twin``
logger. A ``MUJOCO_GL`` of the user's own, or a display, is left alone.

The check is cheap: a library look-up (:func:`ctypes.util.find_library`); no OpenGL context is
made and MuJoCo is not imported, so ``import canny_twin`` stays light.
"""

from __future__ import annotations

import ctypes.util
import logging
import os
import sys
from collections.abc import Callable, MutableMapping

__all__ = ["HEADLESS_BACKENDS", "choose_gl_backend", "display_available"]

log = logging.getLogger("canny_twin")

HEADLESS_BACKENDS: tuple[tuple[str, str], ...] = (("egl", "EGL"), ("osmesa", "OSMesa"))
"""(``MUJOCO_GL`` value, library name for :func:`ctypes.util.find_library`), in preference
order: EGL renders on the GPU where there is one (and in software with Mesa's EGL), OSMesa always
in software."""


def display_available(
    environ: MutableMapping[str, str] | None = None, platform: str | None = None
) -> bool:
    """Whether an on-screen OpenGL context can be had: on Linux an X or Wayland display; other
    systems (macOS, Windows) always have one."""
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if platform.startswith("linux"):
        return bool(environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"))
    return True


def choose_gl_backend(
    environ: MutableMapping[str, str] | None = None,
    *,
    platform: str | None = None,
    find_library: Callable[[str], str | None] = ctypes.util.find_library,
) -> str | None:
    """Set ``environ["MUJOCO_GL"]`` (default ``os.environ``) to a headless backend if it is unset
    and no display exists; returns the backend set, or ``None`` where nothing was changed.

    Logs the choice (INFO) on the ``canny_twin`` logger. Logs a WARNING instead where no headless
    library is found (rendering will then fail until one is installed, e.g. Debian's
    ``libegl1`` or ``libosmesa6``) or where ``mujoco`` was imported before ``canny_twin`` (it has
    read ``MUJOCO_GL`` already, so the choice only reaches processes started from now on).
    """
    environ = os.environ if environ is None else environ
    if environ.get("MUJOCO_GL") or display_available(environ, platform):
        return None
    for backend, library in HEADLESS_BACKENDS:
        if find_library(library):
            environ["MUJOCO_GL"] = backend
            if environ is os.environ and "mujoco" in sys.modules:
                log.warning(
                    "no display, MUJOCO_GL=%s set, but mujoco was imported first and "
                    "keeps GLFW in this process; set MUJOCO_GL before importing mujoco",
                    backend,
                )
            else:
                log.info(
                    "no display and MUJOCO_GL unset, rendering headless with "
                    "MUJOCO_GL=%s (lib%s found; set MUJOCO_GL to choose another)",
                    backend,
                    library,
                )
            return backend
    log.warning(
        "no display and MUJOCO_GL unset, but neither libEGL nor libOSMesa was found: "
        "rendering will fail (install libegl1 or libosmesa6, or set MUJOCO_GL)"
    )
    return None
