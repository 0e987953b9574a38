"""The one thin base class of every Canny environment, after Gymnasium's MuJoCo v5 ``MujocoEnv``.

:class:`CannyEnv` holds the plumbing: the :class:`~canny_twin.robot.twin.CannyTwin` (model, data,
the 50 Hz control loop with its frame skip), the twist action space, seeding of the episode
generator and of the sensor noise, action validation and lazy rendering. A concrete environment
overrides only the hooks (``_get_obs``, ``_get_rew``, ``_terminated``, ``reset_model``,
``_get_reset_info``, ``_get_info``) and declares its ``observation_space``.

Nothing unpicklable is made in ``__init__``: the renderer (an OpenGL context) and the on-screen
viewer are created on the first :meth:`CannyEnv.render` and dropped when the env is pickled, so
vector environments can ship it to worker processes (MjModel and MjData pickle by value).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, ClassVar, SupportsFloat, TypeVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import logger, spaces

from canny_twin.checks import require_instance
from canny_twin.gl import display_available
from canny_twin.robot import constants as C
from canny_twin.robot.floors import Floor, get_floor
from canny_twin.robot.kinematics import twist_floats
from canny_twin.robot.model import Box
from canny_twin.robot.sensors import SensorNoise
from canny_twin.robot.twin import CannyTwin

ObsType = TypeVar("ObsType")

DEFAULT_SIZE = 480  # Gymnasium's MuJoCo default render size
RENDER_MODES = ("human", "rgb_array", "depth_array")
_NOISE_SEED_BOUND = np.iinfo(np.int64).max


def _display_available() -> bool:
    """Whether an on-screen window can be opened (Linux needs an X or Wayland display)."""
    return display_available()


class CannyEnv(gym.Env[ObsType, np.ndarray]):
    """Canny on a floor, commanded by body twist at 50 Hz: the base of every Canny environment.

    ## Action Space
    ``Box(-high, high, (3,), float32)`` with ``high = (max_lin_vel, max_lin_vel, max_ang_vel)``:
    the commanded body twist (vx, vy in m/s, omega in rad/s) in the base frame, as a teleoperator
    or the navigation stack sends it. Actions outside the box are clipped to it (like MuJoCo's
    ``ctrlrange``); the twin then limits speed, acceleration and wheel rim speed as the real
    velocity controller does. Malformed actions (wrong shape, NaN/inf, non-numeric) raise
    ``ValueError`` before the simulation is touched.

    ## Observation
    Declared by each subclass (``observation_space`` and ``_get_obs``). The robot's sensors are read
    through ``self.twin.read()`` (tared F/T and IMU with the noise model), ground truth through the
    twin's named accessors (``base_pose``, ``base_twist``, ``mount_deflection``, ...).

    ## Rewards
    Each subclass returns ``(reward, reward_info)`` from ``_get_rew``; ``reward_info`` holds the
    named terms (keys ``reward_<name>``, Gymnasium v5 style), which go into ``info`` and sum to the
    reward. Data-generating environments may return a zero reward with no terms.

    ## Starting State
    ``reset_model`` (default: the settled home keyframe at the origin). Subclasses randomise with
    ``self.np_random`` only, so ``reset(seed=s)`` fixes the episode.

    ## Episode End
    ``terminated`` when the task's ``_terminated`` says so (default never) or when the robot
    tipped over: the base tilts more than ``C.TIPPED_TILT`` (15 deg, past the static tipping angle
    of 14.6 deg), which in-range commands can cause (a turning drive's centripetal acceleration
    adds to the controller's ramps); ``info["tipped"]`` tells the two apart. Truncation is the
    ``TimeLimit`` set by ``max_episode_steps`` at registration, so ``step`` never truncates.

    ## Seeding
    ``reset(seed=s)`` seeds ``self.np_random``; every reset draws the sensor-noise seed of the
    episode from it, so the same seed gives identical observations, a different seed different
    noise, and ``reset()`` without a seed continues the stream reproducibly.

    ## Rendering
    ``rgb_array`` returns an (height, width, 3) uint8 image, ``depth_array`` an (height, width)
    float32 depth in metres, both offscreen (headless, ``import canny_twin`` sets ``MUJOCO_GL`` to
    ``egl`` or ``osmesa`` unless it is set: :mod:`canny_twin.gl`).
    ``human`` opens MuJoCo's passive viewer and paces the loop to real time; where no display
    exists (no ``DISPLAY``/``WAYLAND_DISPLAY`` on Linux) or the viewer cannot start, it warns once
    and renders offscreen instead, keeping the frame in ``last_human_frame`` (``render`` still
    returns ``None``, as Gymnasium's human mode must).

    ## Arguments
    - ``floor``: floor preset (``vinyl``, ``stone``, ``carpet``) or a :class:`Floor`.
    - ``obstacles``: static boxes of the scene (walls, furniture).
    - ``noise``: sensor noise model; ``None`` is the default :class:`SensorNoise`,
      ``SensorNoise.none()`` gives ground-truth sensors.
    - ``max_lin_vel``: bound of vx and vy in the action space, m/s, at most ``C.MAX_LIN_VEL``.
    - ``max_ang_vel``: bound of omega, rad/s, at most ``C.MAX_ANG_VEL``.
    - ``observation_space``: the subclass' observation space (or set it after ``super().__init__``).
    - ``render_mode``: ``None``, ``"human"``, ``"rgb_array"`` or ``"depth_array"``.
    - ``width``, ``height``: image size in pixels (the offscreen buffer grows to fit).
    - ``camera_name``: a camera of the model; ``None`` for the free camera. Canny carries two
      that track it: ``"follow"`` (the default, looking on at 30 deg elevation, for open floors)
      and ``"overhead"`` (77 deg, which walls beside the robot do not hide: the default of the
      environments with walls).

    ## Version History
    - v0: initial base (Gymnasium 1.4, MuJoCo 4).
    """

    reset_options: ClassVar[frozenset[str]] = frozenset()
    """The keys ``reset(options=...)`` accepts (an environment that takes some names them)."""

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": list(RENDER_MODES),
        "render_fps": round(C.CONTROL_HZ),
    }

    def __init__(
        self,
        *,
        floor: str | Floor = "vinyl",
        obstacles: Sequence[Box] = (),
        noise: SensorNoise | None = None,
        max_lin_vel: float = C.MAX_LIN_VEL,
        max_ang_vel: float = C.MAX_ANG_VEL,
        observation_space: spaces.Space[ObsType] | None = None,
        render_mode: str | None = None,
        width: int = DEFAULT_SIZE,
        height: int = DEFAULT_SIZE,
        camera_name: str | None = "follow",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        if not (0.0 < max_lin_vel <= C.MAX_LIN_VEL):
            raise ValueError(f"max_lin_vel must be in (0, {C.MAX_LIN_VEL}] m/s, got {max_lin_vel}")
        if not (0.0 < max_ang_vel <= C.MAX_ANG_VEL):
            raise ValueError(
                f"max_ang_vel must be in (0, {C.MAX_ANG_VEL}] rad/s, got {max_ang_vel}"
            )
        require_instance(type(self).__name__, "noise", noise, (SensorNoise, type(None)))
        require_instance(type(self).__name__, "floor", floor, (str, Floor))
        if int(width) < 1 or int(height) < 1:
            raise ValueError(f"width and height must be positive, got {width} x {height}")

        self.floor = get_floor(floor)  # resolved here once; the scenes get the Floor itself
        self.twin = self._make_twin(floor=self.floor, obstacles=obstacles, noise=noise)
        model = self.twin.model
        if round(1.0 / self.dt) != self.metadata["render_fps"]:
            raise ValueError(
                f"render_fps {self.metadata['render_fps']} != control rate {1.0 / self.dt:g} Hz"
            )

        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.camera_name = camera_name
        self._camera_id = -1  # MuJoCo's free camera
        if camera_name is not None:
            self._camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name)
            if self._camera_id < 0:
                names = [model.camera(i).name for i in range(model.ncam)]
                raise ValueError(f"camera_name {camera_name!r} not in the model; cameras: {names}")
        # Only grow the offscreen framebuffer (a model field, so it pickles), never shrink it.
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)

        high = np.array([max_lin_vel, max_lin_vel, max_ang_vel], dtype=np.float32)
        # Clip to the float32 bounds, so a command never leaves the box it was sampled from.
        self._max_lin_vel, self._max_ang_vel = float(high[0]), float(high[2])
        self.action_space = spaces.Box(low=-high, high=high, dtype=np.float32)
        if observation_space is not None:
            self.observation_space = observation_space

        # Created lazily by render(): neither pickles.
        self._renderer: mujoco.Renderer | None = None
        self._viewer: Any = None
        self._headless_warned = False
        self._last_sync = 0.0
        self.last_human_frame: np.ndarray | None = None

    # --- Gymnasium API ------------------------------------------------------------------------
    @property
    def dt(self) -> float:
        """Seconds per env step: FRAME_SKIP physics steps (0.02 s at 50 Hz)."""
        return self.twin.control_dt

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsType, dict[str, Any]]:
        """Seed (if given), draw this episode's sensor-noise seed, then ``reset_model``.

        ``options``: None or a dict whose keys the environment knows (:attr:`reset_options`;
        none by default): an unknown key is an error, not silently ignored."""
        if seed is not None and (
            isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer))
        ):
            raise TypeError(f"reset seed must be None or an int, got {seed!r}")
        if seed is not None:
            if seed < 0:
                raise ValueError(f"reset seed must be >= 0, got {seed}")
            seed = int(seed)  # Gymnasium takes a Python int only
        if options is not None:
            if not isinstance(options, dict):
                raise TypeError(f"reset options must be a dict or None, got {options!r}")
            unknown = sorted(set(options) - set(self.reset_options))
            if unknown:
                raise ValueError(
                    f"unknown reset options {unknown}; {type(self).__name__} takes "
                    f"{sorted(self.reset_options) or 'none'}"
                )
        super().reset(seed=seed)
        self.twin.seed_noise(int(self.np_random.integers(_NOISE_SEED_BOUND)))
        observation = self.reset_model()
        info = self._get_reset_info()
        if self.render_mode == "human":
            self.render()
        return observation, info

    def step(self, action: object) -> tuple[ObsType, SupportsFloat, bool, bool, dict[str, Any]]:
        """One 50 Hz control step with the twist ``action``; truncation is left to ``TimeLimit``."""
        command = self._command(action)
        self._actuate(command)
        observation = self._get_obs()
        reward, reward_info = self._get_rew(command)
        tipped = self._tipped()
        terminated = tipped or bool(self._terminated())
        info = self._get_info()
        info.update(reward_info)
        info["tipped"] = tipped
        if self.render_mode == "human":
            self.render()
        return observation, float(reward), terminated, False, info

    def render(self) -> np.ndarray | None:
        """A frame as ``render_mode`` says (see Rendering in the class docstring)."""
        if self.render_mode is None:
            logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' "
                "(or 'depth_array', 'human') to the constructor or gym.make"
            )
            return None
        if self.render_mode == "human":
            self._render_human()
            return None
        return self._render_offscreen(depth=self.render_mode == "depth_array")

    def close(self) -> None:
        """Free the renderer and close the viewer (safe to call twice)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # an OpenGL context: rebuilt on the next render()
        state["_viewer"] = None
        return state

    def _command(self, action: object) -> np.ndarray:
        """The validated action clipped to the action box, as a float64 (3,) array."""
        vx, vy, w = twist_floats(action)  # the twin's own check, ValueError naming the problem
        lin, ang = self._max_lin_vel, self._max_ang_vel
        return np.array((min(max(vx, -lin), lin), min(max(vy, -lin), lin), min(max(w, -ang), ang)))

    # --- hooks for subclasses -----------------------------------------------------------------
    def _make_twin(
        self, *, floor: Floor, obstacles: Sequence[Box], noise: SensorNoise | None
    ) -> CannyTwin:
        """The twin this environment steps (called once by the constructor): by default Canny
        on the floor with the obstacles; a scene with more in it (a stick, a room, people)
        builds its own here, so no model is compiled twice."""
        return CannyTwin(floor=floor, obstacles=obstacles, noise=noise)

    def _actuate(self, command: np.ndarray) -> None:
        """Advance the world one control step with the clipped ``command`` (default: the twin
        executes it; an environment with other actors or a feedback term wraps this)."""
        self.twin.step(command)

    def _get_obs(self) -> ObsType:
        """The observation now (after a step or reset); new arrays on every call."""
        raise NotImplementedError

    def _get_rew(self, action: np.ndarray) -> tuple[float, dict[str, float]]:
        """``(reward, reward_info)`` for the step just taken with the clipped ``action``; the
        ``reward_<name>`` terms of ``reward_info`` sum to the reward."""
        raise NotImplementedError

    def _tipped(self) -> bool:
        """Whether the base tilts past ``C.TIPPED_TILT``: it is falling over, the episode ends."""
        return self.twin.tilt() > C.TIPPED_TILT

    def _terminated(self) -> bool:
        """Whether the episode ended in a terminal state of the task (default: never); tipping
        over ends every environment's episode on top of this."""
        return False

    def _get_info(self) -> dict[str, Any]:
        """Extra ``info`` of a step (ground truth etc.); the reward terms are added to it."""
        return {}

    def reset_model(self) -> ObsType:
        """Reset the twin to the episode's start and return the first observation.

        Default: the settled home keyframe at the origin. Draw any randomisation from
        ``self.np_random``.
        """
        self.twin.reset()
        return self._get_obs()

    def _get_reset_info(self) -> dict[str, Any]:
        """The ``info`` returned by ``reset``."""
        return {}

    # --- rendering ----------------------------------------------------------------------------
    def _get_renderer(self) -> mujoco.Renderer:
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.twin.model, self.height, self.width)
        return self._renderer

    def _render_offscreen(self, *, depth: bool) -> np.ndarray:
        renderer = self._get_renderer()
        renderer.update_scene(self.twin.data, camera=self._camera_id)
        if not depth:
            return renderer.render()
        renderer.enable_depth_rendering()
        try:
            return renderer.render()
        finally:
            renderer.disable_depth_rendering()

    def _render_human(self) -> None:
        if self._viewer is None and not self._headless_warned:
            reason = "no display (DISPLAY/WAYLAND_DISPLAY unset)"
            if _display_available():
                try:
                    import mujoco.viewer

                    self._viewer = mujoco.viewer.launch_passive(
                        self.twin.model, self.twin.data, show_left_ui=False, show_right_ui=False
                    )
                except Exception as err:  # no GLFW, no GL on the display, ...
                    reason = f"the viewer could not start ({err})"
            if self._viewer is None:
                self._headless_warned = True
                logger.warn(
                    f"render_mode='human': {reason}; rendering offscreen instead "
                    "(frames in env.last_human_frame)"
                )
        if self._viewer is None:
            self.last_human_frame = self._render_offscreen(depth=False)
            return
        if not self._viewer.is_running():  # the user closed the window
            return
        self._viewer.sync()
        # Real time: wait out the rest of the control period since the last frame.
        pause = self.dt - (time.perf_counter() - self._last_sync)
        if pause > 0.0:
            time.sleep(pause)
        self._last_sync = time.perf_counter()
