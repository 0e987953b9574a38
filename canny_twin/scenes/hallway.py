"""The hallway of the thesis' passing study (Sec. 5.5.3, Fig. 5.5) and its Fig. 5.13 variants.

The scene lives in the frame of the study's navigation costmap
(``../shared/data/passing-demos/README.md``): 100 x 52 cells of 0.1 m, origin (-6.65, -2.6) m,
cell ``(i, j)`` with i along world x and j along world y, centre ``origin + (index + 0.5) * res``.
The robot starts at cell (85, 26) (cycle 1: (85, 22) and (85, 30), 0.4 m right and left of the
centre line), drives towards the goal (22, 26) in -x and passes the person standing at (52, 26).

The walls are placed so that inflating them by the planner's robot radius (0.4 m) reproduces the
lethal cells of the study's costmap: at x = -1.4 m (i = 52) cells j <= 11 and j >= 42 are
lethal, so the wall faces are at y = -1.8 m and y = 2.0 m (a 3.8 m wide corridor, 10 m long
between the end walls at the map's x edges). A 5 m wide corridor would leave free
cells the study's planner never had (its costmap is lethal
beyond j 11..41 at the person), so the twin's IRL grid would differ from the grid the real
demonstrations and published parameters were learned on. :func:`hallway_grid` rebuilds the
free cells from the same walls, so the twin's IRL grid and its MuJoCo scene can never disagree.

Variants (Fig. 5.13): ``two_people`` (two people in the same hallway) and ``obstacle`` (a large
box from the upper wall narrows the corridor next to the person).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from canny_twin.robot.floors import Floor
from canny_twin.robot.model import Box, build_spec

Cell = tuple[int, int]

#: Costmap frame of the study (passing-demos README).
GRID_ORIGIN = (-6.65, -2.6)
GRID_RESOLUTION = 0.1
GRID_SHAPE = (100, 52)
#: Start, goal and person cells of the study.
START_CELL: Cell = (85, 26)
CYCLE1_START_CELLS: tuple[Cell, Cell] = ((85, 22), (85, 30))  # 0.4 m right / left of centre
#: Sideways offset of the cycle-1 starts from the centre line, m (the cells above, 4 cells apart).
CYCLE1_START_OFFSET = 0.4
GOAL_CELL: Cell = (22, 26)
PERSON_CELL: Cell = (52, 26)
#: Inflation radius of the planner's costmap (README: inflated by the robot radius 0.4 m).
INFLATION_RADIUS = 0.4
#: Wall faces reproducing the costmap's lethal band (see the module docstring).
WALL_Y = (-1.8, 2.0)
WALL_X = (GRID_ORIGIN[0], GRID_ORIGIN[0] + GRID_SHAPE[0] * GRID_RESOLUTION)
WALL_THICKNESS = 0.1
WALL_HEIGHT = 1.5
#: Fig. 5.13 (bottom): a large box from the upper wall next to the person.
OBSTACLE_BOX = Box(
    name="hallway_obstacle",
    pos=(-1.4, 1.15, 0.5),
    size=(1.2, 0.85, 0.5),
    rgba=(0.55, 0.45, 0.35, 1.0),
)
OBSTACLE_PERSON_CELL: Cell = (52, 20)  # the person stands in the narrowed passage
TWO_PEOPLE_CELLS: tuple[Cell, Cell] = ((65, 21), (40, 31))


def cell_centre(cell: Sequence[float] | np.ndarray) -> np.ndarray:
    """World (x, y) of cell centres: origin + (index + 0.5) * resolution."""
    return np.asarray(GRID_ORIGIN) + (np.asarray(cell, dtype=float) + 0.5) * GRID_RESOLUTION


def world_to_cell(xy: Sequence[float] | np.ndarray) -> np.ndarray:
    """Cells containing world positions (floor of the scaled offset), shape (..., 2)."""
    return np.floor((np.asarray(xy, dtype=float) - GRID_ORIGIN) / GRID_RESOLUTION).astype(int)


@dataclass(frozen=True)
class HallwayLayout:
    """Walls, obstacles, people, start and goal of one hallway scene (all in the costmap frame)."""

    people_cells: tuple[Cell, ...] = (PERSON_CELL,)
    """Cells the standing people occupy (their feet's centre)."""
    obstacles: tuple[Box, ...] = ()
    """Extra static boxes inside the corridor (the Fig. 5.13 obstacle)."""
    start_cell: Cell = START_CELL
    goal_cell: Cell = GOAL_CELL
    wall_y: tuple[float, float] = WALL_Y
    """y of the lower and upper wall faces, m."""
    wall_x: tuple[float, float] = WALL_X
    """x of the end-wall faces, m."""
    people_yaw: tuple[float, ...] = field(default=())
    """Heading of each person (default: facing the oncoming robot, +x)."""
    moving: bool = False
    """Build the people as mocap bodies that can walk (``Person.walk``,
    :mod:`canny_twin.scenes.walkers`); ``people_cells`` are then where they stand without a walk."""

    @property
    def people_xy(self) -> np.ndarray:
        """World (x, y) of the people, shape (P, 2)."""
        return cell_centre(np.array(self.people_cells, dtype=float).reshape(-1, 2))

    @property
    def start_xy(self) -> np.ndarray:
        return cell_centre(self.start_cell)

    @property
    def goal_xy(self) -> np.ndarray:
        return cell_centre(self.goal_cell)

    def yaw_of(self, index: int) -> float:
        """Heading of person ``index`` (faces +x, towards the robot's start, by default)."""
        return float(self.people_yaw[index]) if index < len(self.people_yaw) else 0.0

    def walls(self) -> tuple[Box, ...]:
        """The four wall boxes (long walls, end walls) as static obstacles."""
        (x0, x1), (y0, y1), t, h = self.wall_x, self.wall_y, WALL_THICKNESS / 2, WALL_HEIGHT / 2
        cx, cy, hx, hy = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2 + 2 * t, (y1 - y0) / 2
        grey = (0.8, 0.8, 0.78, 1.0)
        return (
            Box("wall_south", (cx, y0 - t, h), (hx, t, h), rgba=grey),
            Box("wall_north", (cx, y1 + t, h), (hx, t, h), rgba=grey),
            Box("wall_west", (x0 - t, cy, h), (t, hy, h), rgba=grey),
            Box("wall_east", (x1 + t, cy, h), (t, hy, h), rgba=grey),
        )


def layout(variant: str = "one_person", *, moving: bool = False) -> HallwayLayout:
    """A named scene: ``one_person`` (the study), ``two_people`` or ``obstacle`` (Fig. 5.13);
    ``moving`` builds its people so that they can walk (issue 17 item 4)."""
    if variant == "one_person":
        return HallwayLayout(moving=moving)
    if variant == "two_people":
        return HallwayLayout(people_cells=TWO_PEOPLE_CELLS, moving=moving)
    if variant == "obstacle":
        return HallwayLayout(
            people_cells=(OBSTACLE_PERSON_CELL,), obstacles=(OBSTACLE_BOX,), moving=moving
        )
    raise ValueError(f"unknown hallway variant {variant!r}; use one_person, two_people, obstacle")


VARIANTS = ("one_person", "two_people", "obstacle")


def hallway_grid(lay: HallwayLayout, *, inflation: float = INFLATION_RADIUS) -> np.ndarray:
    """Free cells (bool, shape GRID_SHAPE) of the planner's costmap: cells whose centre lies at
    least ``inflation`` inside the walls and outside every obstacle (people are not obstacles:
    the reward's personal-space term handles them, Eq. 5.25)."""
    ii, jj = np.indices(GRID_SHAPE)
    x = GRID_ORIGIN[0] + (ii + 0.5) * GRID_RESOLUTION
    y = GRID_ORIGIN[1] + (jj + 0.5) * GRID_RESOLUTION
    free = (
        (x >= lay.wall_x[0] + inflation)
        & (x <= lay.wall_x[1] - inflation)
        & (y >= lay.wall_y[0] + inflation)
        & (y <= lay.wall_y[1] - inflation)
    )
    for box in lay.obstacles:
        # distance from the cell centre to the (axis-aligned) box footprint
        dx = np.maximum(np.abs(x - box.pos[0]) - box.size[0], 0.0)
        dy = np.maximum(np.abs(y - box.pos[1]) - box.size[1], 0.0)
        free &= np.hypot(dx, dy) >= inflation
    return free


def build_hallway_spec(
    lay: HallwayLayout,
    *,
    floor: str | Floor = "vinyl",
) -> mujoco.MjSpec:
    """The hallway as an MjSpec: Canny's scene, the walls, obstacles and one articulated person
    per people cell (:func:`canny_twin.scenes.people.add_person`)."""
    from canny_twin.scenes.people import add_person

    spec = build_spec(floor=floor, obstacles=(*lay.walls(), *lay.obstacles))
    for k, xy in enumerate(lay.people_xy):
        add_person(spec, index=k, xy=xy, yaw=lay.yaw_of(k), mocap=lay.moving)
    spec.stat.center = [float(np.mean(lay.wall_x)), float(np.mean(lay.wall_y)), 0.6]
    spec.stat.extent = 6.0
    return spec
