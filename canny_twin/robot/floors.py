"""Parametric floors: texture, tiles and grout, contact softness and friction.

A floor excites the shell only through the physics: the lobed wheels roll over its relief, its
softness is the contact's ``solref`` time constant and damping ratio, and its friction caps the
wheels' traction. A floor without relief is a plane (cheaper and exact); tiles without texture
are box geoms over a grout plane (exact tops and real edges, :attr:`Floor.tiled`); a textured
surface is a MuJoCo height field. The presets follow the three floors of thesis Table 3.3:
stone excites the robot most (unfiltered error 30 N vs 21 N on vinyl), carpet is soft and
damped.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from canny_twin.robot import constants as C

# The range the twin is tested in (tests/test_physics.py drives on floors up to a quarter of it);
# beyond it the physics does not carry the robot as a floor would, or the scene gets too large.
MAX_RELIEF = 0.005  # m, texture RMS, tile lippage and grout depth: a 12th of the wheel radius
MAX_TILES = 10_000  # tile boxes in the scene (stone: 625); each is a geom the wheels collide with
MAX_FRICTION = 2.0  # sliding friction; rubber on dry concrete is about 1


@dataclass(frozen=True)
class Floor:
    """A floor as physical parameters; any parameter set builds a valid scene."""

    name: str = "custom"
    roughness_rms: float = 0.0
    """RMS height of the random surface texture, m (0: no texture)."""
    roughness_wavelength: float = 0.05
    """Correlation length of the texture, m."""
    tile_size: float = 0.0
    """Tile pitch, m (0: no tiles)."""
    grout_width: float = 0.008
    """Width of the grout joint between tiles, m."""
    grout_depth: float = 0.0
    """Depth of the grout joint below the tile surface, m."""
    lippage: float = 0.0
    """Largest height offset of a tile from the nominal floor, m (uniform in +-lippage)."""
    timeconst: float = 0.005
    """Contact solref time constant, s: small = hard floor (>= 2 physics steps)."""
    dampratio: float = 1.0
    """Contact solref damping ratio: > 1 for damped floors such as carpet."""
    friction: float = 0.8
    """Sliding friction coefficient; also caps each wheel's traction at friction * load."""
    extent: float = 12.0
    """Side length of the textured or tiled square centred on the origin, m."""
    resolution: float = 0.01
    """Height-field cell size, m: must resolve grout and texture wavelength. MuJoCo collides a
    wheel with every cell under it, so halving it costs about twice the contact time."""
    seed: int = 0
    """Seed of the texture and tile offsets: same seed, same floor."""

    def __post_init__(self) -> None:
        for field in ("roughness_rms", "grout_width", "grout_depth", "lippage", "tile_size"):
            value = getattr(self, field)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"Floor.{field} must be finite and >= 0, got {value!r}")
        for field in ("roughness_wavelength", "extent", "resolution", "dampratio", "friction"):
            value = getattr(self, field)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"Floor.{field} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.timeconst) and self.timeconst >= 2.0 * C.TIMESTEP):
            raise ValueError(
                f"Floor.timeconst must be >= 2 physics steps ({2 * C.TIMESTEP} s) or MuJoCo "
                f"silently clamps it, got {self.timeconst!r}"
            )
        if self.tile_size and self.grout_width >= self.tile_size:
            raise ValueError("Floor.grout_width must be smaller than Floor.tile_size")
        if self.extent / self.resolution > 4000:
            raise ValueError("Floor.extent / Floor.resolution exceeds 4000 cells per side")
        for field in ("roughness_rms", "lippage", "grout_depth"):
            if getattr(self, field) > MAX_RELIEF:
                raise ValueError(
                    f"Floor.{field} must be <= {MAX_RELIEF} m (the relief the twin's wheels are "
                    f"tested on), got {getattr(self, field)!r}"
                )
        if self.friction > MAX_FRICTION:
            raise ValueError(f"Floor.friction must be <= {MAX_FRICTION}, got {self.friction!r}")
        if self.tile_size:
            tiles = math.ceil(self.extent / self.tile_size) ** 2
            if tiles > MAX_TILES:
                raise ValueError(
                    f"Floor.tile_size {self.tile_size} m over extent {self.extent} m makes "
                    f"{tiles:,} tiles; at most {MAX_TILES:,} (a larger tile_size or a smaller "
                    "extent)"
                )

    @property
    def textured(self) -> bool:
        """Whether the floor is uneven (a height field or tiles; else it is a plane)."""
        return self.roughness_rms > 0.0 or (
            self.tile_size > 0.0 and (self.grout_depth > 0.0 or self.lippage > 0.0)
        )

    @property
    def heightfield(self) -> bool:
        """Whether the floor is a MuJoCo height field: only a textured surface needs one.

        Tiles without texture are box geoms instead (:func:`tile_tops`): their tops are exact
        planes and their edges real steps, where a height field's wheel contacts jump from
        cell to cell. That jumping is a disturbance of its own: on a perfectly flat height
        field the vinyl-trained NN filter of chapter 3 errs 1.5x as much as on the plane."""
        return self.roughness_rms > 0.0

    @property
    def tiled(self) -> bool:
        """Whether the floor is realised as tile boxes over a grout plane."""
        return self.textured and not self.heightfield

    def replace(self, **changes: object) -> Floor:
        """A copy with some parameters changed."""
        return dataclasses.replace(self, **changes)


FLOORS: dict[str, Floor] = {
    # Sheet vinyl in a lab: smooth, slightly compliant, grippy.
    "vinyl": Floor(name="vinyl", timeconst=0.006, dampratio=1.0, friction=0.9),
    # Polished stone tiles: hard and slippery, 0.4 m tiles with 6 mm joints. Adjacent tops differ
    # by up to 0.8 mm (lippage +-0.4 mm), the 1/32 in step tile standards allow; +-1 mm made a
    # rougher floor than polished stone. Polishing leaves micrometre roughness, far below what a
    # wheel feels, so there is no texture: the tiles are box geoms with exact tops and edges
    # (Floor.tiled). The joint width is an ASSUMPTION set so that stone excites the sensor more
    # than vinyl at constant speed (1.2x RMS; 3 mm joints give 1.03x).
    "stone": Floor(
        name="stone",
        tile_size=0.4,
        grout_width=0.006,
        grout_depth=0.0005,
        lippage=0.0004,
        # The contact's compliance is mostly the wheel's own rubber rollers, so the hard floor
        # keeps vinyl's softness; stone differs by its tiles' steps and its friction.
        timeconst=0.006,
        dampratio=1.0,
        friction=0.6,
        extent=10.0,  # 25 x 25 tiles; the teleoperated robot stays within 4.5 m of the origin
    ),
    # Low-pile carpet: soft and strongly damped; its pile evens out texture, so it is a plane.
    "carpet": Floor(
        name="carpet",
        timeconst=0.015,
        dampratio=1.0,
        friction=1.0,
    ),
}


def get_floor(floor: str | Floor) -> Floor:
    """A preset by name, or the given Floor itself."""
    if isinstance(floor, Floor):
        return floor
    try:
        return FLOORS[floor]
    except KeyError:
        raise ValueError(f"unknown floor {floor!r}; presets are {sorted(FLOORS)}") from None


def tile_tops(floor: Floor) -> tuple[np.ndarray, np.ndarray]:
    """Centres (n, 2) and top heights (n,) of the tiles of a tiled floor, m.

    Tiles of ``tile_size`` pitch cover the floor's square, separated by ``grout_width`` joints;
    each top is offset uniformly in +-lippage (deterministic in ``floor.seed``). The grout
    plane lies ``grout_depth`` below the lowest possible top.
    """
    if floor.tile_size <= 0.0:
        raise ValueError(f"floor {floor.name!r} has no tiles")
    n = int(math.ceil(floor.extent / floor.tile_size))
    rng = np.random.default_rng(floor.seed)
    offsets = rng.uniform(-floor.lippage, floor.lippage, size=(n, n))
    c = (np.arange(n) - (n - 1) / 2.0) * floor.tile_size
    xx, yy = np.meshgrid(c, c, indexing="ij")
    return np.column_stack([xx.ravel(), yy.ravel()]), offsets.ravel()


def heightmap(floor: Floor) -> np.ndarray:
    """Surface height in metres on the floor's grid, shape (n, n), row index along y.

    Deterministic in ``floor.seed``. The texture is white noise smoothed with a Gaussian of the
    texture wavelength and scaled to the requested RMS; tiles get a uniform random offset in
    +-lippage and grout joints are cut ``grout_depth`` below the tile surface.
    """
    n = int(round(floor.extent / floor.resolution)) + 1
    coords = (np.arange(n) - (n - 1) / 2.0) * floor.resolution
    rng = np.random.default_rng(floor.seed)
    height = np.zeros((n, n))
    if floor.roughness_rms > 0.0:
        from scipy.ndimage import gaussian_filter

        noise = gaussian_filter(
            rng.standard_normal((n, n)),
            sigma=floor.roughness_wavelength / floor.resolution,
            mode="wrap",
        )
        height += noise * (floor.roughness_rms / max(float(noise.std()), 1e-12))
    if floor.tile_size > 0.0:
        tiles = int(math.ceil(floor.extent / floor.tile_size)) + 1
        offsets = rng.uniform(-floor.lippage, floor.lippage, size=(tiles, tiles))
        shifted = coords + floor.extent / 2.0
        index = np.floor(shifted / floor.tile_size).astype(int)
        height += offsets[index[:, None], index[None, :]]
        in_grout = np.mod(shifted, floor.tile_size) < floor.grout_width
        height -= floor.grout_depth * (in_grout[:, None] | in_grout[None, :])
    return height
