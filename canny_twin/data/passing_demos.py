"""The real passing demonstrations of the thesis' user study (Sec. 5.5.3) and path properties.

``passing_demos.json`` (see ``../shared/data/passing-demos/README.md``) holds the hallway costmap
and, for each of the 13 participants, the force-feedback demonstrations of two passing cycles.
It is test data that lives outside the repository: :func:`default_path` finds it through the
``CANNY_PASSING_DEMOS`` environment variable or at ``../shared/data/passing-demos/`` next to the
repository.

The path properties are those of Fig. 5.11: path length, minimum distance to the person and the
area between the path and the straight start-goal line.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ENV_VAR = "CANNY_PASSING_DEMOS"
CYCLES = ("passing_1", "passing_2")
#: Costmap cost at and above which a cell is an obstacle (Eq. 5.18's S_o; ROS' inscribed 99).
LETHAL_COST = 99.0
_REPO_ROOT = Path(__file__).resolve().parents[2]
_DEFAULT = _REPO_ROOT.parent / "shared" / "data" / "passing-demos" / "passing_demos.json"


def default_path() -> Path:
    """``$CANNY_PASSING_DEMOS`` if set, else ``../shared/data/passing-demos/passing_demos.json``."""
    env = os.environ.get(ENV_VAR)
    return Path(env) if env else _DEFAULT


@dataclass(frozen=True)
class Costmap:
    """A ROS-style navigation costmap, ``cost[i, j]`` with i along world x and j along world y."""

    cost: np.ndarray  # (X, Y) values 0-100
    resolution: float  # m per cell
    origin: np.ndarray  # (2,) world position of the corner of cell (0, 0)

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.cost.shape[0]), int(self.cost.shape[1])

    def free(self, *, lethal: float = LETHAL_COST) -> np.ndarray:
        """Cells the planner may enter, the complement of Eq. 5.18's obstacle states S_o: cost
        below ``lethal`` (the map is already inflated). The one place the rule is written."""
        return self.cost < lethal

    def cell_centres(self, cells: np.ndarray) -> np.ndarray:
        """World positions (m) of cell centres: origin + (index + 0.5) * resolution."""
        return self.origin + (np.asarray(cells, dtype=float) + 0.5) * self.resolution

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """Cell indices containing world positions (m)."""
        return np.floor((np.asarray(xy, dtype=float) - self.origin) / self.resolution).astype(int)


@dataclass(frozen=True)
class PassingDemo:
    """One force-feedback passing demonstration."""

    participant: str
    cycle: str  # "passing_1" or "passing_2"
    index: int  # within the participant's cycle
    world_xy: np.ndarray  # (N, 2) recorded robot positions, m
    grid_path: np.ndarray  # (L, 2) 8-connected cell path, start first, goal last
    people_cells: np.ndarray  # (P, 2) cells of the standing people

    @property
    def start(self) -> tuple[int, int]:
        return int(self.grid_path[0, 0]), int(self.grid_path[0, 1])

    @property
    def goal(self) -> tuple[int, int]:
        return int(self.grid_path[-1, 0]), int(self.grid_path[-1, 1])


@dataclass(frozen=True)
class PassingDemos:
    """The costmap and all demonstrations of the file."""

    costmap: Costmap
    demos: tuple[PassingDemo, ...]
    source: Path

    def cycle(self, cycle: str) -> tuple[PassingDemo, ...]:
        """Demonstrations of one passing cycle, in file order."""
        if cycle not in CYCLES:
            raise ValueError(f"unknown cycle {cycle!r}; expected one of {CYCLES}")
        return tuple(d for d in self.demos if d.cycle == cycle)

    @property
    def participants(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(d.participant for d in self.demos))

    def __iter__(self) -> Iterator[PassingDemo]:
        return iter(self.demos)

    def __len__(self) -> int:
        return len(self.demos)


def _array(value: object, *, where: str, ndim: int, width: int | None = None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where}: expected a numeric array ({err})") from None
    if arr.ndim != ndim or (width is not None and arr.shape[-1] != width) or arr.size == 0:
        raise ValueError(f"{where}: expected a non-empty {ndim}-D array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{where}: contains non-finite numbers")
    return arr


def _cells(value: object, *, where: str) -> np.ndarray:
    arr = _array(value, where=where, ndim=2, width=2)
    if not np.all(arr == np.round(arr)):
        raise ValueError(f"{where}: cell indices must be integers")
    return arr.astype(np.int64)


def load_passing_demos(path: str | os.PathLike[str] | None = None) -> PassingDemos:
    """Read ``passing_demos.json``; ``FileNotFoundError`` or ``ValueError`` with the reason."""
    source = Path(path) if path is not None else default_path()
    if not source.is_file():
        raise FileNotFoundError(
            f"passing demonstrations not found at {source}; set {ENV_VAR} to the path of "
            "passing_demos.json (see ../shared/data/passing-demos/README.md)"
        )
    text = source.read_text(encoding="utf-8")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        hint = "truncated" if err.pos >= len(text.rstrip()) else "malformed"
        raise ValueError(f"{source} is {hint} JSON: {err}") from None
    if not isinstance(data, dict) or "map" not in data or "participants" not in data:
        raise ValueError(f"{source}: expected an object with keys 'map' and 'participants'")
    try:
        m = data["map"]
        cost = _array(m["cost"], where="map.cost", ndim=2)
        shape = tuple(int(x) for x in m.get("shape", cost.shape))
        if cost.shape != shape:
            raise ValueError(f"map.cost has shape {cost.shape}, map.shape says {shape}")
        resolution = float(m["resolution_m"])
        origin = _array(m["origin_xy_m"], where="map.origin_xy_m", ndim=1, width=2)
    except KeyError as err:
        raise ValueError(f"{source}: map lacks the field {err}") from None
    if not resolution > 0:
        raise ValueError(f"{source}: map.resolution_m must be positive, got {resolution}")
    costmap = Costmap(cost=cost, resolution=resolution, origin=origin)

    participants = data["participants"]
    if not isinstance(participants, dict) or not participants:
        raise ValueError(f"{source}: 'participants' must be a non-empty object")
    demos = []
    for pid, cycles in participants.items():
        for cycle in CYCLES:
            for i, demo in enumerate(cycles.get(cycle, [])):
                where = f"participants.{pid}.{cycle}[{i}]"
                try:
                    record = PassingDemo(
                        participant=str(pid),
                        cycle=cycle,
                        index=i,
                        world_xy=_array(
                            demo["world_xy"], where=f"{where}.world_xy", ndim=2, width=2
                        ),
                        grid_path=_cells(demo["grid_path"], where=f"{where}.grid_path"),
                        people_cells=_cells(demo["people_cells"], where=f"{where}.people_cells"),
                    )
                except KeyError as err:
                    raise ValueError(f"{source}: {where} lacks the field {err}") from None
                for name, cells in (
                    ("grid_path", record.grid_path),
                    ("people_cells", record.people_cells),
                ):
                    if (cells < 0).any() or (cells >= np.array(shape)).any():
                        raise ValueError(f"{source}: {where}.{name} leaves the {shape} map")
                demos.append(record)
    if not demos:
        raise ValueError(f"{source}: no demonstrations found")
    return PassingDemos(costmap=costmap, demos=tuple(demos), source=source)


# --------------------------------------------------------------------------------------------
# Path properties (Fig. 5.11)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PathProperties:
    """Fig. 5.11 properties of one path."""

    length_m: float
    min_dist_m: float  # to the person's position
    area_m2: float  # between the path and the straight start-goal line


def path_length(xy: np.ndarray) -> float:
    """Length of a polyline (m)."""
    return float(np.linalg.norm(np.diff(np.asarray(xy, dtype=float), axis=0), axis=1).sum())


def min_distance(xy: np.ndarray, point: np.ndarray) -> float:
    """Smallest distance from the recorded positions to ``point`` (m)."""
    return float(np.linalg.norm(np.asarray(xy, dtype=float) - np.asarray(point), axis=1).min())


def area_to_line(xy: np.ndarray, *, start: np.ndarray, goal: np.ndarray) -> float:
    """Area between a path and the straight line from ``start`` to ``goal`` (m^2).

    The path is expressed in the line's frame (s along the line, d across it) and
    ``integral |d| ds`` is taken piecewise linearly, splitting segments where the path crosses
    the line.
    """
    xy = np.asarray(xy, dtype=float)
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    direction = (goal - start) / np.linalg.norm(goal - start)
    normal = np.array([-direction[1], direction[0]])
    s, d = (xy - start) @ direction, (xy - start) @ normal
    ds, d0, d1 = np.diff(s), d[:-1], d[1:]
    same_side = d0 * d1 >= 0
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing = (d0 * d0 + d1 * d1) / (np.abs(d0) + np.abs(d1))
    area = np.where(same_side, np.abs(d0 + d1), np.nan_to_num(crossing)) * 0.5 * np.abs(ds)
    return float(area.sum())


def path_properties(
    xy: np.ndarray, *, person: np.ndarray, start: np.ndarray, goal: np.ndarray
) -> PathProperties:
    """Length, minimum distance to ``person`` and area to the start-goal line (all in metres)."""
    return PathProperties(
        length_m=path_length(xy),
        min_dist_m=min_distance(xy, person),
        area_m2=area_to_line(xy, start=start, goal=goal),
    )


def demo_properties(demo: PassingDemo, costmap: Costmap) -> PathProperties:
    """Fig. 5.11 properties of a recorded demonstration.

    Distances are to the centre of the (first) person's cell; the straight line joins the centres
    of the demonstration's start and goal cells.
    """
    person = costmap.cell_centres(demo.people_cells[0])
    start = costmap.cell_centres(demo.grid_path[0])
    goal = costmap.cell_centres(demo.grid_path[-1])
    return path_properties(demo.world_xy, person=person, start=start, goal=goal)


def summarize(properties: list[PathProperties]) -> dict[str, dict[str, float]]:
    """Mean and (population) standard deviation of each property over paths."""
    out = {}
    for name in ("length_m", "min_dist_m", "area_m2"):
        values = np.array([getattr(p, name) for p in properties])
        out[name] = {"mean": float(values.mean()), "std": float(values.std())}
    return out
