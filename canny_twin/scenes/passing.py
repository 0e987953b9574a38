"""Force-feedback passing runs in the hallway (thesis Sec. 5.4.1, 5.5.3): the scene and the
recorded runs that the interaction cycles learn from.

* :class:`HallwayScene`: the compiled hallway (walls, obstacle, people), the twin and one
  :class:`~canny_twin.scenes.people.Person` per people cell.
* :func:`run_pass`: the path follower (v_n) plus the pushes (v_c = k F, Eq. 5.6-5.7) from start
  to goal; returns the recorded trajectory with the people's positions and the pushes.
* :func:`to_grid_path`: a recorded trajectory as an 8-connected cell path on the hallway grid
  (cells ``(i along x, j along y)`` as in ``canny_twin.data.passing_demos``).
* :func:`grid_to_world_path`: a cell path as the smoothed world path the follower drives.

The interaction cycles with IRL are a study: :mod:`canny_twin.studies.interaction`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from canny_twin.robot import constants as C
from canny_twin.robot.floors import Floor
from canny_twin.robot.sensors import SensorNoise
from canny_twin.robot.twin import CannyTwin
from canny_twin.scenes import hallway, walkers
from canny_twin.scenes.navigation import ForceFeedback, ForceSource, PathFollower, navigation_twist
from canny_twin.scenes.people import Participant, Person
from canny_twin.scenes.walkers import Walk

ROBOT_YAW = math.pi  # the robot faces its direction of travel, -x
#: Radius (m) around a person's centre that their resting body and arms occupy: the hanging hands
#: reach 0.125 m forward at 0.21 m beside the torso's axis, plus the hand's radius.
PERSON_FOOTPRINT = 0.33
LIFT = 50.0  # m: how far people and obstacles are lifted while the twin settles


class HallwayScene:
    """A hallway variant with its people, compiled once and reused for many runs."""

    def __init__(
        self,
        lay: hallway.HallwayLayout,
        participants: Sequence[Participant],
        *,
        floor: str | Floor = "vinyl",
        noise: SensorNoise | None = None,
        seed: int | None = 0,
    ) -> None:
        if len(participants) != len(lay.people_cells):
            raise ValueError(
                f"{len(lay.people_cells)} people cells but {len(participants)} participants"
            )
        self.layout = lay
        self.model = hallway.build_hallway_spec(lay, floor=floor).compile()
        # The twin settles its cached rest state once, at the origin, when it is built: lift the
        # people and the obstacles out of the way meanwhile, so that a scene with someone or
        # something standing there cannot start from an overlap (deep contacts blow up).
        lifted_bodies = [b for b in range(self.model.nbody)
                         if self.model.body_parentid[b] == 0 and b > 0
                         and mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, b)
                         and mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, b)
                         .startswith("person")]  # fmt: skip
        box_names = {b.name for b in (*lay.walls(), *lay.obstacles)}
        lifted_geoms = [
            g
            for g in range(self.model.ngeom)
            if mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, g) in box_names
        ]
        self.model.body_pos[lifted_bodies, 2] += LIFT
        self.model.geom_pos[lifted_geoms, 2] += LIFT
        try:
            self.twin = CannyTwin(model=self.model, floor=floor, noise=noise, seed=seed)
        finally:
            self.model.body_pos[lifted_bodies, 2] -= LIFT
            self.model.geom_pos[lifted_geoms, 2] -= LIFT
        self.free = hallway.hallway_grid(lay)
        self.people = [
            Person(
                self.model,
                index=k,
                participant=p,
                start_xy=lay.start_xy,
                goal_xy=lay.goal_xy,
                shell_geom=self.twin.ids.shell_geom,
            )
            for k, p in enumerate(participants)
        ]
        margin = walkers.WALL_CLEARANCE
        for person in self.people:  # walkers step aside no closer to a wall than they walk
            person.bounds = (np.array([lay.wall_x[0], lay.wall_y[0]]) + margin,
                             np.array([lay.wall_x[1], lay.wall_y[1]]) - margin)  # fmt: skip

    def spawn_clearance(self, xy: np.ndarray) -> float:
        """Free space (m) between the shell at ``xy`` and the nearest wall, obstacle or resting
        person (their :data:`PERSON_FOOTPRINT`); negative where they would overlap."""
        xy = np.asarray(xy, float)
        lay = self.layout
        gaps = [
            xy[0] - lay.wall_x[0], lay.wall_x[1] - xy[0], xy[1] - lay.wall_y[0],
            lay.wall_y[1] - xy[1],
        ]  # fmt: skip
        for box in lay.obstacles:
            dx = max(abs(xy[0] - box.pos[0]) - box.size[0], 0.0)
            dy = max(abs(xy[1] - box.pos[1]) - box.size[1], 0.0)
            gaps.append(math.hypot(dx, dy))
        gaps = [g - C.SHELL_CIRCUMRADIUS for g in gaps]
        for p in self.people_xy:
            gaps.append(float(np.linalg.norm(xy - p)) - C.SHELL_CIRCUMRADIUS - PERSON_FOOTPRINT)
        return float(min(gaps))

    @property
    def people_xy(self) -> np.ndarray:
        """Where the people stand now (walkers move), world (P, 2)."""
        return np.array([p.xy for p in self.people]).reshape(-1, 2)

    def reset(
        self,
        xy: np.ndarray,
        *,
        yaw: float = ROBOT_YAW,
        seed: int | None = None,
        walks: Sequence[Walk | None] | None = None,
    ) -> None:
        """Robot at rest at ``xy``, people with arms down and no pushes counted; with ``seed``
        the sensor noise restarts from it, so a run does not depend on the runs before it;
        ``walks`` (one per person, ``None`` standing) sets what the people walk from now on
        (a scene built with ``HallwayLayout(moving=True)``; kept until the next ``walks``).

        Raises ``ValueError`` where the shell would overlap a wall, an obstacle or a person's
        resting body and arms (:meth:`spawn_clearance` < 0): started inside another body the
        contact solver shoots the robot away or tips it over."""
        if walks is not None:
            if len(walks) != len(self.people):
                raise ValueError(f"{len(self.people)} people but {len(walks)} walks")
            for person, walk in zip(self.people, walks, strict=True):
                person.walk = walk
        for person in self.people:
            person.reset()  # at their walk's start: the clearance is checked against it
            if person.movable:  # the twin's reset restores mocap bodies from body_pos
                self.model.body_pos[person.body, :2] = person.xy
        clearance = self.spawn_clearance(xy)
        if clearance < 0.0:
            raise ValueError(
                f"cannot place the robot at {np.round(xy, 3).tolist()}: its shell would overlap "
                f"a wall, obstacle or person by {-clearance:.3f} m"
            )
        self.twin.reset(pose=(float(xy[0]), float(xy[1]), yaw))
        if seed is not None:
            self.twin.seed_noise(seed)
        for person in self.people:
            person.rest(self.twin.data)
        mujoco.mj_forward(self.model, self.twin.data)

    def people_act(self) -> None:
        """Every person decides and sets their arm servos (before the twin steps)."""
        xy, tilt = self.twin.base_pose()[:2], self.twin.tilt()
        for person in self.people:
            person.act(self.twin.data, xy, dt=self.twin.control_dt, tilt=tilt)

    def observe(self) -> np.ndarray:
        """After a step: each person's contact (pushes counted); total hand force, world (3,)."""
        total = np.zeros(3)
        for person in self.people:
            total += person.observe_contact(self.model, self.twin.data).force
        return total


@dataclass(frozen=True)
class PassRecord:
    """One passing run."""

    xy: np.ndarray  # (T, 2) robot positions at 50 Hz
    force: np.ndarray  # (T, 2) planar hand force on the shell, world, N
    people_xy: np.ndarray  # (P, 2)
    pushes: int  # separate pushes of all people
    reached: bool
    duration_s: float
    discomfort: float  # time integral of the first person's discomfort, m s
    tipped: bool = False  # the base tilted past C.TIPPED_TILT: the pass ended there
    people_track: np.ndarray | None = None  # (T, P, 2) the people's positions (walkers move)
    reaction: np.ndarray | None = None  # (T, 2) the force F of v_c = k F the robot yielded to, N


def run_pass(
    scene: HallwayScene,
    path_xy: np.ndarray,
    *,
    force_source: ForceSource = "ft",
    max_time: float = 40.0,
    pushes_enabled: bool = True,
    on_step: Callable[[HallwayScene, np.ndarray], None] | None = None,
    seed: int = 0,
    walks: Sequence[Walk | None] | None = None,
    velocity: Callable[[HallwayScene, float], np.ndarray] | None = None,
) -> PassRecord:
    """Drive ``path_xy`` from its first point with the path follower and the people's pushes
    (v_r = v_n + k F, Eq. 5.6-5.7) until the goal or ``max_time``; ``on_step(scene, hand)``
    is called after every control step (e.g. to record a replay). ``seed`` seeds the sensor
    noise: the same path and seed give the same run on any scene, whatever ran on it before.
    ``walks`` sets what the people walk (``HallwayScene.reset``); ``velocity(scene, t)``, if
    given, replaces the path follower's v_n (a planner that replans as it goes; the path is then
    only where the robot starts and ends)."""
    follower = PathFollower(path_xy)
    feedback = ForceFeedback(source=force_source)
    scene.reset(follower.path[0], seed=seed, walks=walks)
    twin = scene.twin
    feedback.reset(twin)
    xs, fs, track, reacted = [], [], [], []
    discomfort = 0.0
    reached = tipped = False
    hand = np.zeros(3)  # the hands' force after the previous step (what "contact" reads)
    for _ in range(round(max_time / twin.control_dt)):
        pose = twin.base_pose()
        if follower.at_goal(pose[:2]):
            reached = True
            break
        if pushes_enabled:
            scene.people_act()
        v = follower.velocity(pose[:2]) if velocity is None else velocity(scene, twin.data.time)
        reaction = feedback.force(twin, hand)
        v = v + feedback.velocity(reaction)
        twin.step(navigation_twist(v, yaw=pose[2], yaw_ref=ROBOT_YAW))
        hand = scene.observe()
        if on_step is not None:
            on_step(scene, hand)
        xs.append(twin.base_pose()[:2])
        fs.append(hand[:2])
        reacted.append(reaction)
        track.append(scene.people_xy)
        if scene.people:
            discomfort += scene.people[0].event.discomfort_m * twin.control_dt
        if twin.tilt() > C.TIPPED_TILT:  # as the environments do: a tipped robot's run is over
            tipped = True
            break
    return PassRecord(
        xy=np.array(xs),
        force=np.array(fs),
        people_xy=scene.layout.people_xy,
        pushes=sum(p.pushes for p in scene.people),
        reached=reached,
        duration_s=len(xs) * twin.control_dt,
        discomfort=discomfort,
        tipped=tipped,
        people_track=np.array(track).reshape(len(xs), len(scene.people), 2),
        reaction=np.array(reacted).reshape(len(xs), 2),
    )


# --- grid demonstrations -------------------------------------------------------------------------
def _line_cells(a: np.ndarray, b: np.ndarray) -> list[tuple[int, int]]:
    """8-connected cells from a (exclusive) to b (inclusive): diagonal steps first."""
    out = []
    i, j = int(a[0]), int(a[1])
    while (i, j) != (int(b[0]), int(b[1])):
        i += int(np.sign(b[0] - i))
        j += int(np.sign(b[1] - j))
        out.append((i, j))
    return out


def nearest_free_cells(xy: np.ndarray, free: np.ndarray) -> np.ndarray:
    """The cells (N, 2) holding world positions (N, 2), each moved to the nearest free cell
    where it is not free (off the grid: clipped to it first)."""
    from scipy import ndimage

    cells = hallway.world_to_cell(xy)
    cells[:, 0] = np.clip(cells[:, 0], 0, free.shape[0] - 1)
    cells[:, 1] = np.clip(cells[:, 1], 0, free.shape[1] - 1)
    _, (ni, nj) = ndimage.distance_transform_edt(~free, return_indices=True)
    return np.stack([ni[cells[:, 0], cells[:, 1]], nj[cells[:, 0], cells[:, 1]]], axis=1)


def to_grid_path(
    xy: np.ndarray, *, free: np.ndarray, start: hallway.Cell, goal: hallway.Cell
) -> np.ndarray:
    """An 8-connected cell path (L, 2) from ``start`` to ``goal`` through the cells a recorded
    trajectory visits: positions outside the free cells move to the nearest free cell, cell
    jumps are filled with 8-connected steps, loops are cut, corners are cut (:func:`cut_corners`)
    and the goal ends the path."""
    cells = nearest_free_cells(np.asarray(xy, float), free)
    path: list[tuple[int, int]] = [tuple(start)]
    for c in [*map(tuple, cells), tuple(goal)]:
        if c != path[-1]:
            path.extend(_line_cells(np.array(path[-1]), np.array(c)))
    # cut loops (a cell visited twice: keep the path up to its first visit, then continue)
    seen: dict[tuple[int, int], int] = {}
    out: list[tuple[int, int]] = []
    for c in path:
        if c in seen:
            del out[seen[c] + 1 :]
            seen = {cell: k for k, cell in enumerate(out)}
            continue
        seen[c] = len(out)
        out.append(c)
    goal_at = out.index(tuple(goal))
    return np.array(cut_corners(out[: goal_at + 1]), dtype=np.int64)


def cut_corners(path: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The path with every corner of two axis steps that one diagonal step spans replaced by
    that diagonal step (pure).

    Why: a robot driving at an angle to the grid crosses its cells in a staircase of axis steps
    (0.4 m/s forward and up to 0.2 m/s sideways: one lateral for every two forward cells), so
    every lateral cell adds a state and every corner adds 2 - sqrt(2) cells of length. The real
    study's demonstrations have almost none of that: at most 3 such corners in a path (16 in
    52 paths) and on average fewer than 2 steps more than their forward cells
    (``tests/test_interaction.py`` checks both on ``shared/data/passing-demos``). Left in,
    the staircase is a demonstration that lingers off the nominal path longer than the same
    drive does in the real data, and the IRL's k, which weighs the states off it, is held at
    its clamp at 0."""
    out: list[tuple[int, int]] = []
    for c in path:
        if len(out) >= 2 and max(abs(c[0] - out[-2][0]), abs(c[1] - out[-2][1])) <= 1:
            out[-1] = c  # out[-2] -> c is one diagonal (or axis) step: the corner goes
        else:
            out.append(c)
    return out


def grid_to_world_path(cells: np.ndarray) -> np.ndarray:
    """Cell centres of a grid path, lightly smoothed (3-cell moving average) for the follower."""
    xy = hallway.cell_centre(cells)
    if len(xy) < 3:
        return xy
    smooth = xy.copy()
    smooth[1:-1] = (xy[:-2] + xy[1:-1] + xy[2:]) / 3.0
    return smooth


def to_timed_grid_path(
    xy: np.ndarray,
    *,
    free: np.ndarray,
    start: hallway.Cell,
    goal: hallway.Cell,
    record_dt: float,
    step_s: float,
) -> np.ndarray:
    """A recorded trajectory (``xy[k]`` at ``(k + 1) record_dt``) as a path in space and time for
    the time-extended IRL (:mod:`canny_twin.learners.timed_irl`): the cell at every ``step_s``
    from ``start`` at time 0, moving at most one cell per index per step. Where the robot moved
    faster than that (a push), the path follows a step behind and catches up when it slows; after
    the recording it walks on to ``goal``. Positions outside the free cells move to the nearest
    free cell."""
    xy = np.asarray(xy, float)
    times = (np.arange(len(xy)) + 1) * record_dt
    steps = np.arange(1, int(times[-1] / step_s) + 1) * step_s
    at = np.stack([np.interp(steps, times, xy[:, 0]), np.interp(steps, times, xy[:, 1])], axis=1)
    cells = nearest_free_cells(at, free)
    path = [np.array(start)]
    goal_a = np.array(goal)
    for c in [*cells, *([goal_a] * (free.shape[0] + free.shape[1]))]:
        if (path[-1] == goal_a).all():
            break
        nxt = path[-1] + np.clip(c - path[-1], -1, 1)
        if not free[tuple(nxt)]:  # a diagonal past a corner: move along one index only
            nxt = path[-1] + np.r_[np.clip(c[0] - path[-1][0], -1, 1), 0]
        path.append(nxt)
    return np.array(path, dtype=np.int64)
