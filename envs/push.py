"""CannyPush-v0: Canny passes standing people in the study's hallway; they push it when it
comes closer than they like (thesis chapter 5, Sec. 5.4.1 and 5.5.3)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from canny_twin.checks import require_real
from canny_twin.envs.base import DEFAULT_SIZE, CannyEnv
from canny_twin.envs.reaction import ContactReaction, make_reaction
from canny_twin.robot import constants as C
from canny_twin.robot.floors import Floor
from canny_twin.robot.kinematics import world_to_body
from canny_twin.robot.perception import DEFAULT_ESTIMATOR, ContactPerception
from canny_twin.robot.sensors import ExternalForceEstimator, SensorNoise
from canny_twin.robot.twin import CannyTwin
from canny_twin.scenes import hallway, walkers
from canny_twin.scenes.navigation import FORCE_GAIN, ForceFeedback, ForceSource
from canny_twin.scenes.passing import ROBOT_YAW, HallwayScene
from canny_twin.scenes.people import Participant, get_participant, study_population

MAX_PEOPLE = 2
GOAL_TOLERANCE = 0.2  # m: an episode succeeds this close to the goal cell's centre
MAX_FORCE_GAIN = 1.0  # s/kg: 30 times the study's k; beyond it a 1 N push asks for > 1 m/s
OBS_BOUND = 1e4  # finite bounds far outside anything the twin reads (values are clipped)


def progress_reward(previous_m: float, now_m: float, weight: float) -> float:
    """Metres gained towards the goal in this step, weighted."""
    return weight * (previous_m - now_m)


def discomfort_reward(discomfort_m: float, dt: float, weight: float) -> float:
    """Minus the people's summed discomfort (m short of their preferred distance) times dt."""
    return -weight * discomfort_m * dt


def push_reward(force_n: float, dt: float, weight: float) -> float:
    """Minus the push effort: the hands' force magnitude on the shell times dt (N s)."""
    return -weight * force_n * dt


class CannyPushEnv(CannyEnv[np.ndarray]):
    """Canny drives through the study's hallway past people with hidden passing preferences.

    The scene is the hallway of the thesis' passing study in its costmap frame
    (:mod:`canny_twin.scenes.hallway`): the robot starts near cell (85, 26), the goal is cell
    (22, 26) 6.3 m further down the corridor (-x), and one articulated person stands at cell
    (52, 26)
    (variants: two people, or one person next to a large obstacle, Fig. 5.13). Each person is a
    simulated participant (:class:`~canny_twin.scenes.people.Participant`) with a preferred passing
    distance and side, a tolerance, a push strength and a reach; when the robot's course comes
    too close and the shell is within reach, they push it sideways with their hand through a
    real MuJoCo contact, and the robot yields as in the study: the executed velocity is the
    agent's command plus v_c = k F from the measured force (Eq. 5.6-5.7).

    ## Action Space
    ``Box(-0.75, 0.75, (3,), float32)`` (omega up to 1.5 rad/s): the navigation twist v_n
    (vx, vy in m/s, omega in rad/s) in the robot's base frame, as the path follower would send
    it (0.4 m/s along the path in the study). The robot executes v_n + v_c; malformed actions
    raise ``ValueError`` (the base class' check).

    ## Observation
    ``Box(-1e4, 1e4, (21 + 2 P,), float32)`` (``21 + 4 P`` with ``walk``), P the number of
    people, in this order:

    | index | quantity | unit |
    | --- | --- | --- |
    | 0-1 | robot position x, y (hallway frame) | m |
    | 2-3 | cos, sin of the robot's heading | |
    | 4-6 | measured body twist vx, vy, omega | m/s, rad/s |
    | 7-8 | goal relative to the robot, base frame | m |
    | 9-(8+2P) | each person relative to the robot, base frame | m |
    | (with ``walk``) next 2P | each person's walking velocity, base frame | m/s |
    | next 6 | tared F/T reading Fx, Fy, Fz, Tx, Ty, Tz (sensor frame) | N, N m |
    | next 3 | IMU specific force | m/s^2 |
    | last 3 | IMU angular rate | rad/s |

    ## Rewards
    The sum of three terms, each in ``info`` as ``reward_<name>``:
    - ``progress``: ``progress_weight`` times the metres gained towards the goal in the step;
    - ``discomfort``: minus ``discomfort_weight`` times the summed discomfort of the people
      under their hidden preference (metres the predicted passing distance falls short of the
      preferred one, :func:`canny_twin.scenes.people.discomfort`) times dt;
    - ``push``: minus ``push_weight`` times the hands' force on the shell (N) times dt;
    plus ``reward_goal`` (``goal_reward``) on the step that reaches the goal.

    ## Starting State
    The robot at rest facing -x at the start cell's centre, shifted sideways by a uniform offset
    in ``[-start_offset, start_offset]`` m (the study's cycle-1 starts were +-0.4 m); the people
    stand with their arms down (with ``walk``: at the start of a walk drawn from the episode's
    seed, :func:`canny_twin.scenes.walkers.sample_walk`).

    ## Episode End
    Terminated when the robot is within ``goal_tolerance`` of the goal (``info["is_success"]``),
    when it tips over (``info["tipped"]``, the base class) or, with ``reaction``, when it stops
    at a classified collision. Truncated by the
    ``TimeLimit`` of the registration (``max_episode_steps=2000``: 40 s at 50 Hz, more than
    twice the 16 s the study's 0.4 m/s needs).

    ## Arguments
    - ``participant``: study index, id (``p00`` ...), :class:`Participant`, or a sequence of
      them (one per person); ``None`` takes the study population from the first.
    - ``n_people``: 1 (the study) or 2 (Fig. 5.13, top).
    - ``walk``: ``None`` (the study: people stand), a kind of :data:`canny_twin.scenes.walkers.
      WALK_KINDS` (``"oncoming"``, ``"crossing"``, ``"overtaking"``) or ``"mixed"`` (one of them
      per person and episode): the people walk the hallway and push a robot that comes closer
      than they like (issue 17 item 4); the observation then also holds their velocities.
    - ``obstacle``: the narrowed corridor of Fig. 5.13 (bottom); one person only.
    - ``reaction``: the reaction policy of ``CannyCollision-v0``
      (:class:`~canny_twin.envs.reaction.ContactReaction`, issue 17 item 2) between the action and
      the robot: on the TDNN's estimate, comply from an event's onset, yield to a classified push,
      stop at a classified collision (the episode ends), hand a lean or nothing back to the
      action; it replaces the study's own v_c = k F. ``info`` then also holds
      ``reaction_mode``, ``contact_type`` and ``collision_mark``. A
      :class:`~canny_twin.envs.reaction.ContactReaction` instance is used as given (another
      classifier runtime).
    - ``perception``: what the reaction perceives with, ``"tdnn"`` (the shipped TDNN) or any
      estimator (e.g. another TDNN runtime); unused without ``reaction``.
    - ``floor``: floor preset or :class:`Floor`; ``noise``: sensor noise model.
    - ``force_source``: ``"ft"`` (filtered F/T reading), ``"tdnn"`` (the perception's estimate),
      ``"contact"`` (ground truth) or a filter with ``update(ft, imu) -> (wrench, p)``
      (:mod:`canny_twin.scenes.navigation`); every source but ``"ft"`` has the shell's lean added,
      as the F/T reading holds it (``ForceFeedback.lean``: without it a base the hands had tipped
      fell when they let go).
    - ``force_gain``: k of Eq. 5.7, s/kg.
    - ``start_offset``, ``goal_tolerance``: m.
    - ``progress_weight``, ``discomfort_weight``, ``push_weight``, ``goal_reward``.
    - ``render_mode``, ``width``, ``height``, ``camera_name``: as :class:`CannyEnv`; the default
      camera is ``"overhead"``, steep enough that the hallway's walls never hide the robot
      (``"follow"`` looks on from behind a wall where the robot drives along one).

    ## Version History
    - v0: initial version (hallway of the study, articulated people with hidden preferences,
      F/T force feedback); ``walk`` added later (people who walk), the default unchanged.
    """

    def __init__(
        self,
        *,
        participant: str | int | Participant | Sequence[str | int | Participant] | None = None,
        n_people: int = 1,
        obstacle: bool = False,
        walk: str | None = None,
        reaction: bool | ContactReaction = False,
        perception: str | ExternalForceEstimator = DEFAULT_ESTIMATOR,
        floor: str | Floor = "vinyl",
        noise: SensorNoise | None = None,
        force_source: ForceSource = "ft",
        force_gain: float = FORCE_GAIN,
        start_offset: float = hallway.CYCLE1_START_OFFSET,
        goal_tolerance: float = GOAL_TOLERANCE,
        progress_weight: float = 1.0,
        discomfort_weight: float = 5.0,
        push_weight: float = 0.01,
        goal_reward: float = 5.0,
        render_mode: str | None = None,
        width: int = DEFAULT_SIZE,
        height: int = DEFAULT_SIZE,
        camera_name: str | None = "overhead",
    ) -> None:
        if n_people not in (1, MAX_PEOPLE):
            raise ValueError(f"n_people must be 1 or 2, got {n_people}")
        if obstacle and n_people != 1:
            raise ValueError("the obstacle scene (Fig. 5.13, bottom) has one person")
        owner = "CannyPushEnv"
        require_real(owner, "start_offset", start_offset, low=0.0)
        require_real(owner, "goal_tolerance", goal_tolerance, low=0.0, open_low=True)
        require_real(owner, "force_gain", force_gain, low=0.0, high=MAX_FORCE_GAIN)
        weights = {"progress_weight": progress_weight, "discomfort_weight": discomfort_weight,
                   "push_weight": push_weight, "goal_reward": goal_reward}  # fmt: skip
        for name, value in weights.items():
            require_real(owner, name, value, low=-math.inf)
        # the reaction yields to a push itself (v = k F on the TDNN's estimate, the perception its
        # classifier was trained on): the study's own v_c = k F is then off
        self.reaction = make_reaction("CannyPushEnv", reaction, gain=force_gain)
        try:
            self.perception = ContactPerception(perception) if self.reaction else None
        except (TypeError, ValueError) as err:
            raise type(err)(f"CannyPushEnv: {err}") from None
        self.percept = None  # with the reaction: the perception of the last step
        if walk is not None and walk not in (*walkers.WALK_KINDS, "mixed"):
            raise ValueError(f"walk must be None, 'mixed' or one of {walkers.WALK_KINDS}, got "
                             f"{walk!r}")  # fmt: skip
        self.walk = walk
        variant = "obstacle" if obstacle else ("two_people" if n_people == 2 else "one_person")
        self.layout = hallway.layout(variant, moving=walk is not None)
        self.participants = _participants(participant, n_people)
        super().__init__(  # builds the hallway scene and steps its twin (_make_twin)
            floor=floor,
            noise=noise,
            max_lin_vel=C.TELEOP_MAX_LIN_VEL,
            max_ang_vel=C.TELEOP_MAX_ANG_VEL,
            render_mode=render_mode,
            width=width,
            height=height,
            camera_name=camera_name,
        )
        for side in (-1.0, 1.0):
            corner = self.layout.start_xy + np.array([0.0, side * start_offset])
            if self.scene.spawn_clearance(corner) < 0.0:
                raise ValueError(
                    f"start_offset {start_offset} m puts the robot into a wall or a person"
                )
        self.feedback = ForceFeedback(source=force_source, gain=force_gain)
        self.start_offset = float(start_offset)
        self.goal_tolerance = float(goal_tolerance)
        self.weights = (float(progress_weight), float(discomfort_weight), float(push_weight))
        self.goal_reward = float(goal_reward)
        self._goal = self.layout.goal_xy
        dim = 21 + (2 if walk is None else 4) * n_people
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (dim,), np.float32)
        self._dist = self._prev_dist = 0.0
        self._hand = np.zeros(3)
        self._min_dist = math.inf

    def _make_twin(self, *, floor, obstacles, noise) -> CannyTwin:
        """The hallway scene (walls, people and their hands are in its model) and its twin."""
        self.scene = HallwayScene(self.layout, self.participants, floor=floor, noise=noise)
        return self.scene.twin

    # --- stepping -------------------------------------------------------------------------------
    def _actuate(self, command: np.ndarray) -> None:
        """The people act, then one 50 Hz step of v_n (the action) + v_c = k F (Eq. 5.6-5.7)."""
        self.scene.people_act()
        pose = self.twin.base_pose()
        if self.reaction is not None:
            executed = self.reaction.command(command, yaw=float(pose[2]))
        else:
            v_c = self.feedback.velocity(self.feedback.force(self.twin, self._hand))
            executed = command.copy()
            executed[:2] += world_to_body(v_c, pose[2])
        self.twin.step(executed)
        self._hand = self.scene.observe()
        self._reading = self.twin.read()  # the step's outcome, read by obs, reward, end, info
        if self.reaction is not None:
            self.percept = self.perception.read(self._reading)  # the replay draws it
            self.reaction.after_step(self.twin, self.percept, self._reading)
        xy = self.twin.base_pose()[:2]
        self._prev_dist, self._dist = self._dist, float(np.linalg.norm(self._goal - xy))
        people = self.scene.people_xy
        self._min_dist = min(self._min_dist, float(np.linalg.norm(people - xy, axis=1).min()))

    def _get_obs(self) -> np.ndarray:
        pose = self.twin.base_pose()
        reading = self._reading
        rel = [world_to_body(t - pose[:2], pose[2]) for t in (self._goal, *self.scene.people_xy)]
        if self.walk is not None:
            rel += [world_to_body(p.velocity, pose[2]) for p in self.scene.people]
        return (
            np.concatenate(
                [
                    pose[:2],
                    (math.cos(pose[2]), math.sin(pose[2])),
                    self.twin.base_twist(),
                    *rel,
                    reading.ft,
                    reading.imu_acc,
                    reading.imu_gyro,
                ]
            )
            .clip(-OBS_BOUND, OBS_BOUND)
            .astype(np.float32)
        )

    def _get_rew(self, action: np.ndarray) -> tuple[float, dict[str, float]]:
        dist = self._dist
        w_prog, w_disc, w_push = self.weights
        dt = self.dt
        terms = {
            "reward_progress": progress_reward(self._prev_dist, dist, w_prog),
            "reward_discomfort": discomfort_reward(
                sum(p.event.discomfort_m for p in self.scene.people), dt, w_disc
            ),
            "reward_push": push_reward(float(np.linalg.norm(self._hand)), dt, w_push),
            "reward_goal": self.goal_reward if dist <= self.goal_tolerance else 0.0,
        }
        return sum(terms.values()), terms

    def _terminated(self) -> bool:
        stopped = self.reaction is not None and self.reaction.stopped  # a classified collision
        return self._dist <= self.goal_tolerance or stopped

    def _get_info(self) -> dict[str, Any]:
        return {
            "robot_xy": self.twin.base_pose()[:2],
            "distance_to_goal": self._dist,
            "min_person_distance": self._min_dist,
            "hand_force": self._hand.copy(),
            "pushes": sum(p.pushes for p in self.scene.people),
            "discomfort": [p.event.discomfort_m for p in self.scene.people],
            "is_success": self._dist <= self.goal_tolerance,
            **(self.reaction.info() if self.reaction is not None else {}),
        }

    def reset_model(self) -> np.ndarray:
        offset = float(self.np_random.uniform(-self.start_offset, self.start_offset))
        start = self.layout.start_xy + np.array([0.0, offset])
        walks = None
        if self.walk is not None:
            kinds = walkers.WALK_KINDS
            walks = [
                walkers.sample_walk(self.walk if self.walk != "mixed"
                                    else kinds[int(self.np_random.integers(len(kinds)))],
                                    self.np_random, lay=self.layout)
                for _ in self.scene.people
            ]  # fmt: skip
        self.scene.reset(start, yaw=ROBOT_YAW, walks=walks)
        self.feedback.reset(self.twin)
        if self.reaction is not None:
            self.reaction.reset()
        self._hand = np.zeros(3)
        self._dist = self._prev_dist = float(np.linalg.norm(self._goal - start))
        self._min_dist = float(np.linalg.norm(self.scene.people_xy - start, axis=1).min())
        self._reading = self.twin.read()
        if self.reaction is not None:  # from the reading at rest, as push following's does
            self.perception.start(self._reading)
        return self._get_obs()

    def _get_reset_info(self) -> dict[str, Any]:
        return {
            "robot_xy": self.twin.base_pose()[:2],
            "goal_xy": self._goal.copy(),
            "people_xy": self.scene.people_xy.copy(),
            "participants": [p.id for p in self.participants],
        }


def _participants(
    participant: str | int | Participant | Sequence[str | int | Participant] | None,
    n_people: int,
) -> list[Participant]:
    if participant is None:
        return list(study_population()[:n_people])
    if isinstance(participant, str | int | Participant | np.integer):
        chosen = [get_participant(participant)]
        pop = study_population()
        chosen += [p for p in pop if p.id != chosen[0].id][: n_people - 1]
        return chosen
    chosen = [get_participant(p) for p in participant]
    if len(chosen) != n_people:
        raise ValueError(f"{len(chosen)} participants given for n_people={n_people}")
    return chosen
