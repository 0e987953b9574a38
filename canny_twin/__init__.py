"""canny-twin: a MuJoCo digital twin of the force-sensitive robot Canny."""

__version__ = "0.1.0"

# Before anything imports mujoco (which reads MUJOCO_GL once): headless, pick EGL or OSMesa.
from canny_twin.gl import choose_gl_backend as _choose_gl_backend

_choose_gl_backend()

from canny_twin.envs import register_envs as _register_envs  # noqa: E402

_register_envs()
