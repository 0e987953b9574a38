"""Procedurally furnished indoor rooms for the collision chapter (thesis Sec. 4.4.1).

The thesis trained and tested on 52 SceneNet rooms of five categories (office, kitchen, bedroom,
living room, bathroom), split 34 train / 9 validation / 9 test. SceneNet is not redistributable
with the twin, so :func:`generate_room` builds rooms of the same kinds from MuJoCo primitives:
a rectangle of walls 4-7 m across, furnished with pieces whose parts the planar laser (scan plane
0.25 m above the floor) cannot see: table and desk tops on thin legs, chair seats, shelves and
counters whose tops overhang a recessed base, bed frames on posts, plant foliage and lamp shades,
office-chair star bases below the scan plane; plus walls and clutter that it does see.

Everything is described by plain dataclasses (:class:`Part`, :class:`Furniture`, :class:`Room`),
so the ground-truth collision map (:mod:`canny_twin.scenes.mapping`) is computed from the very
description that :meth:`Room.build_spec` turns into MuJoCo geoms. A room is a pure function of
its seed: the same seed gives the same room, on any machine.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from canny_twin.robot import constants as C
from canny_twin.robot.floors import Floor
from canny_twin.robot.model import build_spec
from canny_twin.robot.perception import exceeds
from canny_twin.robot.sensors import SensorNoise
from canny_twin.robot.twin import CannyTwin

CATEGORIES = ("office", "kitchen", "bedroom", "living_room", "bathroom")
N_ROOMS = 52  # thesis: 59 SceneNet rooms less 7 unusable
SPLIT_SIZES = {"train": 34, "val": 9, "test": 9}  # thesis Sec. 4.4.1
WALL_THICKNESS = 0.10
WALL_HEIGHT = 2.0
CLEARANCE = 0.55  # free gap kept between free-standing pieces, m (the robot is 0.55 m across)
FURNITURE_RGBA = (0.62, 0.47, 0.32, 1.0)
WALL_RGBA = (0.85, 0.85, 0.8, 1.0)
#: Tared F/T force magnitude that counts as a perceived collision with a room, N.
FORCE_THRESHOLD = 50.0  # N, tared |F|: driving at 0.4 m/s on vinyl stays below 30 N, impacts > 70


def perceives_collision(ft, threshold: float = FORCE_THRESHOLD) -> bool:
    """Whether a tared F/T reading is a perceived collision (Sec. 4.4.1): |F| > ``threshold``.

    The one test of the chapter: the dataset generator and the replays call it, and the
    environments' :class:`~canny_twin.robot.perception.ContactPerception` applies the same
    :func:`~canny_twin.robot.perception.exceeds` to its estimate.
    """
    return exceeds(ft, threshold)


@dataclass(frozen=True)
class Part:
    """One primitive of a room, in world coordinates.

    ``shape`` is ``"box"`` (``size`` = half extents x, y, z, rotated by ``yaw`` about z) or
    ``"cylinder"`` (``size`` = (radius, half height, 0)). ``pos`` is the centre.
    """

    shape: str
    pos: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0

    @property
    def z_range(self) -> tuple[float, float]:
        """Bottom and top height of the part, m (a cylinder's half height is ``size[1]``)."""
        half = self.size[1] if self.shape == "cylinder" else self.size[2]
        return (self.pos[2] - half, self.pos[2] + half)

    def crosses(self, z: float) -> bool:
        """Whether the horizontal plane at height ``z`` cuts the part (the laser sees it)."""
        low, high = self.z_range
        return low <= z <= high

    def overlaps(self, low: float, high: float) -> bool:
        """Whether the part reaches into the height band [low, high]."""
        bottom, top = self.z_range
        return bottom <= high and top >= low


@dataclass(frozen=True)
class Furniture:
    """A named piece of furniture (or a wall, or clutter) made of :class:`Part` s."""

    kind: str
    parts: tuple[Part, ...]


@dataclass(frozen=True)
class Room:
    """A furnished rectangular room: interior [0, width] x [0, depth], walls outside it."""

    seed: int
    category: str
    width: float
    depth: float
    furniture: tuple[Furniture, ...] = field(default_factory=tuple)

    @property
    def parts(self) -> tuple[Part, ...]:
        """Every primitive of the room, walls included."""
        return tuple(p for f in self.furniture for p in f.parts)

    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add the room's primitives to ``spec`` as static world geoms.

        contype = conaffinity = 1 so the robot's shell and chassis collide with them, group 0 so
        the planar laser (which ignores the robot's groups 2 and 3) sees them.
        """
        for i, piece in enumerate(self.furniture):
            rgba = WALL_RGBA if piece.kind == "wall" else FURNITURE_RGBA
            for j, part in enumerate(piece.parts):
                geom = spec.worldbody.add_geom()
                geom.name = f"room_{i}_{piece.kind}_{j}"
                if part.shape == "box":
                    geom.type = mujoco.mjtGeom.mjGEOM_BOX
                    geom.size = list(part.size)
                else:
                    geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
                    geom.size = [part.size[0], part.size[1], 0.0]
                geom.pos = list(part.pos)
                geom.quat = [math.cos(part.yaw / 2.0), 0.0, 0.0, math.sin(part.yaw / 2.0)]
                geom.rgba = list(rgba)
                geom.contype = 1
                geom.conaffinity = 1
                geom.group = 0
                geom.friction = [C.CONTACT_FRICTION, 0.005, 0.0001]

    def build_spec(self, *, floor: str | Floor = "vinyl") -> mujoco.MjSpec:
        """Canny's scene with this room's furniture added (compile it for a CannyTwin)."""
        spec = build_spec(floor=floor)
        self.add_to_spec(spec)
        return spec

    def build_model(self, *, floor: str | Floor = "vinyl") -> mujoco.MjModel:
        """The compiled scene with this room."""
        return self.build_spec(floor=floor).compile()

    def make_twin(
        self,
        *,
        floor: str | Floor = "vinyl",
        noise: SensorNoise | None = None,
        seed: int | None = None,
    ) -> CannyTwin:
        """A :class:`CannyTwin` in this room.

        The twin settles once at the origin when it is made and caches that rest state; the
        origin is the room's corner, inside a wall, so the room's geoms are made non-colliding
        for that first settle and restored afterwards.
        """
        model = self.build_model(floor=floor)
        room_geoms = np.flatnonzero(
            [model.geom(i).name.startswith("room_") for i in range(model.ngeom)]
        )
        contype = model.geom_contype[room_geoms].copy()
        conaffinity = model.geom_conaffinity[room_geoms].copy()
        model.geom_contype[room_geoms] = 0
        model.geom_conaffinity[room_geoms] = 0
        try:
            twin = CannyTwin(model=model, floor=floor, noise=noise, seed=seed)
        finally:
            model.geom_contype[room_geoms] = contype
            model.geom_conaffinity[room_geoms] = conaffinity
        return twin


# --- the furniture catalogue: local frame x along the width, +y towards the back (the wall) ---

Local = tuple[str, tuple[float, float, float], tuple[float, float, float]]  # shape, pos, size


def _box(x: float, y: float, z0: float, z1: float, hx: float, hy: float) -> Local:
    return ("box", (x, y, (z0 + z1) / 2.0), (hx, hy, (z1 - z0) / 2.0))


def _cyl(x: float, y: float, z0: float, z1: float, r: float) -> Local:
    return ("cylinder", (x, y, (z0 + z1) / 2.0), (r, (z1 - z0) / 2.0, 0.0))


def _legs(hx: float, hy: float, z1: float, r: float = 0.025, inset: float = 0.05) -> list[Local]:
    return [
        _cyl(sx * (hx - inset), sy * (hy - inset), 0.0, z1, r) for sx in (-1, 1) for sy in (-1, 1)
    ]


def table(rng: np.random.Generator, *, desk: bool = False) -> tuple[list[Local], float, float]:
    """A table or desk: a top at about 0.72 m on four thin legs (the laser sees only the legs);
    a desk may have a drawer pedestal under one end (visible)."""
    w = rng.uniform(1.2, 1.8) if desk else rng.uniform(0.9, 1.8)
    d = rng.uniform(0.6, 0.8) if desk else rng.uniform(0.7, 1.0)
    h = rng.uniform(0.70, 0.76)
    parts = [_box(0.0, 0.0, h - 0.03, h, w / 2, d / 2), *_legs(w / 2, d / 2, h - 0.03)]
    if desk and rng.random() < 0.5:
        side = rng.choice([-1.0, 1.0])
        parts.append(_box(side * (w / 2 - 0.22), 0.02, 0.0, h - 0.05, 0.2, d / 2 - 0.05))
    return parts, w, d


def chair(rng: np.random.Generator) -> tuple[list[Local], float, float]:
    """A four-legged chair: seat at about 0.45 m, a backrest on the +y side."""
    s = rng.uniform(0.40, 0.48) / 2
    h = rng.uniform(0.43, 0.47)
    parts = [_box(0.0, 0.0, h - 0.03, h, s, s), *_legs(s, s, h - 0.03, r=0.015, inset=0.03)]
    parts.append(_box(0.0, s - 0.015, h, h + rng.uniform(0.35, 0.45), s, 0.015))
    return parts, 2 * s, 2 * s


def office_chair(rng: np.random.Generator) -> tuple[list[Local], float, float]:
    """An office chair: round seat on a thin column over a five-star base below the scan plane."""
    r = rng.uniform(0.23, 0.27)
    h = rng.uniform(0.44, 0.50)
    parts = [_cyl(0.0, 0.0, h - 0.06, h, r), _cyl(0.0, 0.0, 0.08, h - 0.06, 0.03)]
    for k in range(5):
        a = 2 * math.pi * k / 5
        parts.append(_cyl(0.3 * math.cos(a), 0.3 * math.sin(a), 0.0, 0.07, 0.03))
    parts.append(_cyl(0.0, 0.0, 0.04, 0.08, 0.12))
    parts.append(_box(0.0, r - 0.02, h, h + 0.45, r * 0.8, 0.02))
    return parts, 0.64, 0.64


def shelf(rng: np.random.Generator) -> tuple[list[Local], float, float]:
    """A bookcase whose body overhangs a recessed plinth: the laser sees only the plinth."""
    w, d = rng.uniform(0.8, 1.6), rng.uniform(0.35, 0.45)
    plinth = rng.uniform(0.28, 0.34)
    recess = rng.uniform(0.12, 0.2)
    parts = [
        _box(0.0, recess / 2, 0.0, plinth, w / 2 - 0.05, d / 2 - recess / 2),
        _box(0.0, 0.0, plinth, rng.uniform(1.6, 2.0), w / 2, d / 2),
    ]
    return parts, w, d


def counter(rng: np.random.Generator, *, island: bool = False) -> tuple[list[Local], float, float]:
    """A kitchen counter (or island/breakfast bar): a worktop at 0.9 m overhanging the cabinets
    below it, with a toe kick under the cabinet front."""
    w = rng.uniform(1.2, 2.6)
    d = rng.uniform(0.8, 1.0) if island else rng.uniform(0.6, 0.7)
    overhang = rng.uniform(0.3, 0.45) if island else rng.uniform(0.04, 0.1)
    body = d - overhang
    kick = 0.07
    top_h = rng.uniform(0.88, 0.92)
    yb = d / 2 - body / 2  # cabinets at the back (+y), the overhang at the front
    parts = [
        _box(0.0, yb + kick / 2, 0.0, 0.12, w / 2 - 0.02, body / 2 - kick / 2),
        _box(0.0, yb, 0.12, top_h - 0.04, w / 2 - 0.02, body / 2),
        _box(0.0, 0.0, top_h - 0.04, top_h, w / 2, d / 2),
    ]
    return parts, w, d


def bed(rng: np.random.Generator) -> tuple[list[Local], float, float]:
    """A bed: frame and mattress from 0.30 m on posts (invisible to the laser) and a headboard."""
    w, d = rng.choice([0.9, 1.4, 1.6, 1.8]), rng.uniform(2.0, 2.1)
    parts = [
        _box(0.0, 0.0, 0.30, rng.uniform(0.5, 0.6), w / 2, d / 2),
        *_legs(w / 2, d / 2, 0.30, r=0.03, inset=0.04),
        _box(0.0, d / 2 - 0.03, 0.0, 1.0, w / 2, 0.03),
    ]
    return parts, w, d


def sofa(rng: np.random.Generator, *, seats: int | None = None) -> tuple[list[Local], float, float]:
    """A sofa: a visible base, a seat cushion overhanging its front, back and armrests."""
    n = seats if seats is not None else int(rng.integers(1, 4))
    w, d = 0.6 * n + 0.4, rng.uniform(0.85, 0.95)
    parts = [
        _box(0.0, 0.08, 0.05, 0.30, w / 2 - 0.2, d / 2 - 0.08),
        _box(0.0, 0.0, 0.30, 0.45, w / 2 - 0.2, d / 2),
        _box(0.0, d / 2 - 0.1, 0.05, 0.85, w / 2, 0.1),
        _box(-(w / 2 - 0.1), 0.0, 0.05, 0.62, 0.1, d / 2),
        _box(w / 2 - 0.1, 0.0, 0.05, 0.62, 0.1, d / 2),
        *_legs(w / 2, d / 2, 0.05, r=0.02, inset=0.03),
    ]
    return parts, w, d


def low_table(rng: np.random.Generator) -> tuple[list[Local], float, float]:
    """A coffee or side table: a top at 0.40-0.50 m on legs (it hits the shell, not the base)."""
    w, d = rng.uniform(0.5, 1.2), rng.uniform(0.45, 0.7)
    h = rng.uniform(0.40, 0.50)
    return [_box(0.0, 0.0, h - 0.03, h, w / 2, d / 2), *_legs(w / 2, d / 2, h - 0.03)], w, d


def sideboard(rng: np.random.Generator) -> tuple[list[Local], float, float]:
    """A TV sideboard or dresser on legs: its body starts above the scan plane."""
    w, d = rng.uniform(1.0, 1.8), rng.uniform(0.4, 0.5)
    top = rng.uniform(0.55, 0.9)
    parts = [_box(0.0, 0.0, 0.30, top, w / 2, d / 2), *_legs(w / 2, d / 2, 0.30, r=0.02)]
    return parts, w, d


def cabinet(rng: np.random.Generator, *, tall: bool = True) -> tuple[list[Local], float, float]:
    """A wardrobe, fridge or filing cabinet: a solid box the laser sees whole."""
    w, d = rng.uniform(0.5, 1.2), rng.uniform(0.45, 0.65)
    return [_box(0.0, 0.0, 0.0, rng.uniform(1.2, 2.0) if tall else 0.7, w / 2, d / 2)], w, d


def bathtub(rng: np.random.Generator) -> tuple[list[Local], float, float]:
    """A bathtub: solid, visible."""
    w, d = rng.uniform(1.5, 1.8), rng.uniform(0.7, 0.8)
    return [_box(0.0, 0.0, 0.0, 0.55, w / 2, d / 2)], w, d


def toilet(rng: np.random.Generator) -> tuple[list[Local], float, float]:
    """A toilet: a visible bowl and a cistern at the wall above the scan plane."""
    return [_cyl(0.0, -0.05, 0.0, 0.42, 0.19), _box(0.0, 0.2, 0.35, 0.8, 0.2, 0.09)], 0.4, 0.6


def sink(rng: np.random.Generator) -> tuple[list[Local], float, float]:
    """A wall-hung wash basin at 0.85 m (nothing below it but a thin drain pipe)."""
    w, d = rng.uniform(0.5, 0.7), rng.uniform(0.4, 0.5)
    return [_box(0.0, 0.0, 0.7, 0.88, w / 2, d / 2), _cyl(0.0, d / 2 - 0.08, 0.0, 0.7, 0.025)], w, d


def plant(rng: np.random.Generator) -> tuple[list[Local], float, float]:
    """A potted plant: a visible pot and foliage that spreads above the scan plane."""
    pot, leaves = rng.uniform(0.12, 0.2), rng.uniform(0.3, 0.45)
    return [_cyl(0.0, 0.0, 0.0, 0.4, pot), _cyl(0.0, 0.0, 0.5, 1.3, leaves)], 2 * leaves, 2 * leaves


def floor_lamp(rng: np.random.Generator) -> tuple[list[Local], float, float]:
    """A floor lamp: a flat foot, a thin pole and a shade reaching into the shell band."""
    shade = rng.uniform(0.18, 0.25)
    parts = [_cyl(0.0, 0.0, 0.0, 0.03, 0.15), _cyl(0.0, 0.0, 0.03, 1.2, 0.015)]
    parts.append(_cyl(0.0, 0.0, 1.15, 1.45, shade))
    return parts, 2 * shade, 2 * shade


def clutter(rng: np.random.Generator) -> tuple[list[Local], float, float]:
    """Boxes and bins on the floor, all visible to the laser."""
    if rng.random() < 0.5:
        r = rng.uniform(0.12, 0.22)
        return [_cyl(0.0, 0.0, 0.0, rng.uniform(0.35, 0.8), r)], 2 * r, 2 * r
    w, d = rng.uniform(0.25, 0.6), rng.uniform(0.25, 0.6)
    return [_box(0.0, 0.0, 0.0, rng.uniform(0.3, 0.7), w / 2, d / 2)], w, d


Maker = Callable[[np.random.Generator], tuple[list[Local], float, float]]


# --- placement ---------------------------------------------------------------------------------


def _transform(local: Sequence[Local], x: float, y: float, yaw: float) -> tuple[Part, ...]:
    c, s = math.cos(yaw), math.sin(yaw)
    out = []
    for shape, (px, py, pz), size in local:
        out.append(Part(shape, (x + c * px - s * py, y + s * px + c * py, pz), size, yaw))
    return tuple(out)


class _Placer:
    """Rejection sampling of footprints (axis-aligned after a yaw of a multiple of 90 degrees)."""

    def __init__(self, rng: np.random.Generator, width: float, depth: float) -> None:
        self.rng, self.width, self.depth = rng, width, depth
        self.boxes: list[tuple[float, float, float, float]] = []  # xmin, ymin, xmax, ymax
        self.furniture: list[Furniture] = []

    def _free(self, box: tuple[float, float, float, float], gap: float) -> bool:
        x0, y0, x1, y1 = box
        if x0 < -1e-9 or y0 < -1e-9 or x1 > self.width + 1e-9 or y1 > self.depth + 1e-9:
            return False
        return all(
            x0 >= b[2] + gap or x1 <= b[0] - gap or y0 >= b[3] + gap or y1 <= b[1] - gap
            for b in self.boxes
        )

    def put(
        self,
        kind: str,
        local: list[Local],
        x: float,
        y: float,
        yaw: float,
        w: float,
        d: float,
        *,
        gap: float = CLEARANCE,
        force: bool = False,
    ) -> bool:
        quarter = round(yaw / (math.pi / 2)) % 2
        hx, hy = (d / 2, w / 2) if quarter else (w / 2, d / 2)
        box = (x - hx, y - hy, x + hx, y + hy)
        if not force and not self._free(box, gap):
            return False
        self.boxes.append(box)
        self.furniture.append(Furniture(kind, _transform(local, x, y, yaw)))
        return True

    def against_wall(self, kind: str, maker: Maker, *, tries: int = 30) -> tuple[float, ...] | None:
        """Put a piece with its back (+y local) to a random wall; returns (x, y, yaw, w, d)."""
        local, w, d = maker(self.rng)
        for _ in range(tries):
            wall = int(self.rng.integers(4))
            yaw = (math.pi, 0.0, math.pi / 2, -math.pi / 2)[wall]  # south, north, west, east
            along = self.width if wall < 2 else self.depth
            if w > along:
                continue
            t = self.rng.uniform(w / 2, along - w / 2)
            if wall == 0:
                x, y = t, d / 2
            elif wall == 1:
                x, y = t, self.depth - d / 2
            elif wall == 2:
                x, y = d / 2, t
            else:
                x, y = self.width - d / 2, t
            if self.put(kind, local, x, y, yaw, w, d):
                return (x, y, yaw, w, d)
        return None

    def free_standing(
        self, kind: str, maker: Maker, *, tries: int = 30
    ) -> tuple[float, ...] | None:
        """Put a piece anywhere, at a yaw of a multiple of 90 degrees, a gap from the others."""
        local, w, d = maker(self.rng)
        for _ in range(tries):
            yaw = float(self.rng.integers(4)) * math.pi / 2
            span_x, span_y = (d, w) if round(yaw / (math.pi / 2)) % 2 else (w, d)
            lo_x, lo_y = span_x / 2 + CLEARANCE, span_y / 2 + CLEARANCE
            if lo_x >= self.width - lo_x or lo_y >= self.depth - lo_y:
                continue
            x = self.rng.uniform(lo_x, self.width - lo_x)
            y = self.rng.uniform(lo_y, self.depth - lo_y)
            if self.put(kind, local, x, y, yaw, w, d):
                return (x, y, yaw, w, d)
        return None

    def chairs_at(
        self,
        where: tuple[float, ...] | None,
        count: int,
        *,
        office: bool = False,
        tuck: float = 0.12,
    ) -> None:
        """Chairs at the long sides of the table/desk just placed, their fronts tucked under it,
        kept inside the room and clear of every other piece."""
        if where is None or count <= 0:
            return
        x, y, yaw, w, d = where
        c, s = math.cos(yaw), math.sin(yaw)
        slots = [
            ((k - 0.5) * w / 2 if w > 1.1 else 0.0, side) for side in (-1.0, 1.0) for k in range(2)
        ]
        order = self.rng.permutation(len(slots))
        others, table_box = self.boxes[:-1], self.boxes[-1]
        placed: list[tuple[float, float, float, float]] = []
        for index in order:
            if len(placed) == count:
                break
            u, side = slots[int(index)]
            local, _cw, cd = (office_chair if office else chair)(self.rng)
            v = side * (d / 2 + cd / 2 - tuck)
            cx, cy = x + c * u - s * v, y + s * u + c * v
            # backrest (+y local) away from the table, slightly turned
            chair_yaw = yaw + (0.0 if side > 0 else math.pi) + self.rng.uniform(-0.3, 0.3)
            r = cd / 2 * math.sqrt(2.0)
            box = (cx - r, cy - r, cx + r, cy + r)
            inside = box[0] > 0 and box[1] > 0 and box[2] < self.width and box[3] < self.depth
            clear = all(
                box[0] >= b[2] or box[2] <= b[0] or box[1] >= b[3] or box[3] <= b[1]
                for b in [*others, *placed]
            )
            if inside and clear:
                placed.append(box)
                self.furniture.append(Furniture("chair", _transform(local, cx, cy, chair_yaw)))
        self.boxes[-1] = (
            min(table_box[0], *(b[0] for b in placed), table_box[0]),
            min(table_box[1], *(b[1] for b in placed), table_box[1]),
            max(table_box[2], *(b[2] for b in placed), table_box[2]),
            max(table_box[3], *(b[3] for b in placed), table_box[3]),
        )


def _walls(width: float, depth: float) -> Furniture:
    t, h = WALL_THICKNESS, WALL_HEIGHT
    parts = (
        Part("box", (width / 2, -t / 2, h / 2), (width / 2 + t, t / 2, h / 2)),
        Part("box", (width / 2, depth + t / 2, h / 2), (width / 2 + t, t / 2, h / 2)),
        Part("box", (-t / 2, depth / 2, h / 2), (t / 2, depth / 2, h / 2)),
        Part("box", (width + t / 2, depth / 2, h / 2), (t / 2, depth / 2, h / 2)),
    )
    return Furniture("wall", parts)


def _furnish(p: _Placer, category: str) -> None:
    rng = p.rng
    n = lambda lo, hi: int(rng.integers(lo, hi + 1))  # noqa: E731
    if category == "office":
        for _ in range(n(2, 4)):
            where = (p.against_wall if rng.random() < 0.6 else p.free_standing)(
                "desk", lambda r: table(r, desk=True)
            )
            p.chairs_at(where, 1, office=True)
        if rng.random() < 0.5:
            p.chairs_at(p.free_standing("table", table), n(2, 4))
        for _ in range(n(1, 2)):
            p.against_wall("shelf", shelf)
        for _ in range(n(0, 2)):
            p.against_wall("cabinet", lambda r: cabinet(r, tall=False))
    elif category == "kitchen":
        for _ in range(n(2, 3)):
            p.against_wall("counter", counter)
        p.against_wall("fridge", cabinet)
        if rng.random() < 0.6:
            p.chairs_at(p.free_standing("island", lambda r: counter(r, island=True)), 0)
        p.chairs_at(p.free_standing("table", table), n(2, 4))
    elif category == "bedroom":
        p.against_wall("bed", bed)
        for _ in range(n(1, 2)):
            p.against_wall("nightstand", low_table)
        p.against_wall("wardrobe", cabinet)
        if rng.random() < 0.7:
            p.chairs_at(p.against_wall("desk", lambda r: table(r, desk=True)), 1)
        if rng.random() < 0.6:
            p.against_wall("dresser", sideboard)
    elif category == "living_room":
        p.against_wall("sofa", sofa)
        for _ in range(n(0, 2)):
            (p.against_wall if rng.random() < 0.5 else p.free_standing)(
                "armchair", lambda r: sofa(r, seats=1)
            )
        p.free_standing("coffee_table", low_table)
        p.against_wall("sideboard", sideboard)
        if rng.random() < 0.7:
            p.against_wall("shelf", shelf)
        for _ in range(n(0, 2)):
            p.against_wall("floor_lamp", floor_lamp)
        if rng.random() < 0.5:
            p.chairs_at(p.free_standing("table", table), n(2, 4))
    elif category == "bathroom":
        p.against_wall("bathtub", bathtub)
        p.against_wall("toilet", toilet)
        for _ in range(n(1, 2)):
            p.against_wall("sink", sink)
        if rng.random() < 0.6:
            p.against_wall("vanity", counter)
        if rng.random() < 0.6:
            p.against_wall("shelf", shelf)
    else:
        raise ValueError(f"unknown room category {category!r}; choose from {CATEGORIES}")
    for _ in range(n(1, 3)):
        (p.against_wall if rng.random() < 0.5 else p.free_standing)("plant", plant)
    for _ in range(n(1, 4)):
        (p.against_wall if rng.random() < 0.4 else p.free_standing)("clutter", clutter)


def generate_room(
    seed: int, *, category: str | None = None, size: tuple[float, float] | None = None
) -> Room:
    """The furnished room of ``seed`` (category ``CATEGORIES[seed % 5]`` unless given).

    Width and depth are drawn in 4-7 m (bathrooms 4-5 m) unless ``size`` fixes them. The same
    arguments always give the same room (a numpy generator seeded by ``seed`` draws everything).
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"room seed must be a non-negative int, got {seed!r}")
    seed = int(seed)
    category = CATEGORIES[seed % len(CATEGORIES)] if category is None else category
    if category not in CATEGORIES:
        raise ValueError(f"unknown room category {category!r}; choose from {CATEGORIES}")
    rng = np.random.default_rng([seed, 0x4C0])
    hi = 5.0 if category == "bathroom" else 7.0
    if size is None:
        width, depth = (round(float(rng.uniform(4.0, hi)), 2) for _ in range(2))
    else:
        width, depth = float(size[0]), float(size[1])
        if not (1.5 <= width <= 20.0 and 1.5 <= depth <= 20.0):
            raise ValueError(f"room size must be within 1.5-20 m, got {size}")
    placer = _Placer(rng, width, depth)
    _furnish(placer, category)
    return Room(seed, category, width, depth, (_walls(width, depth), *placer.furniture))


def split_seeds(split: str, *, n_rooms: int = N_ROOMS) -> list[int]:
    """Room seeds of a split: the first 34 seeds train, the next 9 validate, the last 9 test
    (thesis Sec. 4.4.1); other ``n_rooms`` keep the proportions."""
    if split not in SPLIT_SIZES:
        raise ValueError(f"split must be one of {tuple(SPLIT_SIZES)}, got {split!r}")
    n_test = max(1, round(n_rooms * SPLIT_SIZES["test"] / N_ROOMS))
    n_val = max(1, round(n_rooms * SPLIT_SIZES["val"] / N_ROOMS))
    n_train = n_rooms - n_val - n_test
    bounds = {
        "train": (0, n_train),
        "val": (n_train, n_train + n_val),
        "test": (n_train + n_val, n_rooms),
    }
    lo, hi = bounds[split]
    return list(range(lo, hi))


def small_room(seed: int = 0, *, category: str = "office") -> Room:
    """A 4 x 4 m room for tests and examples."""
    return generate_room(seed, category=category, size=(4.0, 4.0))


def table_room(*, top_height: float = 0.72) -> Room:
    """A hand-made 3 x 3 m room with one 1.2 x 0.8 m table in the middle (tests, Fig. 4.1)."""
    local = [_box(0.0, 0.0, top_height - 0.03, top_height, 0.6, 0.4), *_legs(0.6, 0.4, 0.69)]
    table_piece = Furniture("table", _transform(local, 1.5, 1.5, 0.0))
    return Room(-1, "office", 3.0, 3.0, (_walls(3.0, 3.0), table_piece))


class RoomContact:
    """Ground-truth contact between the robot's and the room's geoms (QA, navigation counts):
    ``(touching, the first contact's x, y)``. Room geoms carry collision bit 1; the floor
    (contype 0) and stone tiles (bit 2, wheels only) are not the room."""

    def __init__(self, model: mujoco.MjModel, robot_bodies: Sequence[int]) -> None:
        robot = np.isin(model.geom_bodyid, np.asarray(robot_bodies))
        self.room = ~robot & ((model.geom_contype & 1) > 0)

    def __call__(self, data: mujoco.MjData) -> tuple[bool, np.ndarray | None]:
        for i in range(data.ncon):
            c = data.contact[i]
            if self.room[c.geom1] != self.room[c.geom2]:
                return True, c.pos[:2].copy()
        return False, None

    def pose(self, data: mujoco.MjData) -> np.ndarray | None:
        """The first contact's (x, y, heading of its normal from the robot into the room)."""
        for i in range(data.ncon):
            c = data.contact[i]
            if self.room[c.geom1] != self.room[c.geom2]:
                n = c.frame[:2] * (1.0 if self.room[c.geom2] else -1.0)  # frame: geom1 -> 2
                return np.array([c.pos[0], c.pos[1], math.atan2(n[1], n[0])])
        return None
