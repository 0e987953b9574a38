"""canny-twin: a MuJoCo digital twin of the force-sensitive robot Canny.

Layers (each imports only those before it): the base utilities at this level (``gl``,
``provenance``, ``cli_args``, ``_moved``), ``robot``, ``scenes``, ``envs``, ``data``,
``learners``, ``studies``, then ``replay``, ``cli``, ``reproduce`` and ``dm_env_adapter`` on top.
"""

__version__ = "0.1.0"

# Before anything imports mujoco (which reads MUJOCO_GL once): headless, pick EGL or OSMesa.
from canny_twin.gl import choose_gl_backend as _choose_gl_backend

_choose_gl_backend()

from canny_twin import _moved  # noqa: E402

_moved.install()  # the module paths of 0.1.0 keep importing for one release, with a warning

from canny_twin.envs import register_envs as _register_envs  # noqa: E402

_register_envs()
