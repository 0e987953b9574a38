"""Headless visual replays of any MuJoCo model, written as rerun ``.rrd`` files.

`ReplayRecorder` is model-agnostic: it walks the model once, logs every body's visual geoms as
static geometry under ``world/<body>/<geom>``, and then per step only logs what moves (body
poses), named scalar time series, arrows (e.g. a contact force at its impact point), point sets
and geom colour changes (e.g. LEDs that show the force).

Entity layout (names escaped with `rerun.escape_entity_path_part`)::

    world                         ViewCoordinates RIGHT_HAND_Z_UP (static)
    world/<body>                  Transform3D, the body's world pose, per step (body 0 is
                                  ``world/world`` and never moves)
    world/<body>/<geom>           Transform3D of the geom in its body (static) + the geometry
                                  (static) + its colour (per step, only when it changes)
    world/arrows/<name>           Arrows3D, per step
    world/points/<name>           Points3D, per step
    plots/<name>                  Scalars; vectors as plots/<name>/x, /y, /z (2 or 3 components)
                                  or plots/<name>/0, /1, ... (any other length)

Timelines: ``sim_time`` (a duration, seconds, from ``data.time``) and ``step`` (a sequence,
0, 1, ... for each `ReplayRecorder.log_step` call). Wall-clock ``log_time`` is switched off so
the content of a recording depends only on what was logged.

Body poses and scalars are buffered and sent column-wise (`rerun.RecordingStream.send_columns`)
every ``flush_every`` steps, so a step costs a few microseconds per body; a body's pose is only
written at the steps where it changed.

The file is written to ``<path>.rrd.tmp`` (``path.with_suffix(".rrd.tmp")``) and renamed to
``path`` by `ReplayRecorder.close`, so an interrupted run never leaves a file that looks
complete; an exception inside the ``with`` block discards the partial recording.

Example::

    with ReplayRecorder(model, "out/push.rrd", recording_name="push") as rec:
        for _ in range(500):
            mujoco.mj_step(model, data)
            rec.log_step(data, scalars={"ft/force": force}, arrows={"push": (point, 0.01 * f)})
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

import mujoco
import numpy as np
import rerun as rr
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ReplayRecorder",
    "read_entity_paths",
    "read_time_points",
]

#: Timeline names used by `ReplayRecorder`.
SIM_TIME = "sim_time"
STEP = "step"

#: Half extent (m) used for planes declared infinite (size 0) in the model.
INFINITE_PLANE_HALF_SIZE = 50.0

_DEFAULT_GEOM_RGBA = np.array([0.5, 0.5, 0.5, 1.0])
_WXYZ_TO_XYZW = np.array([1, 2, 3, 0])
_RESERVED_WORLD_CHILDREN = frozenset({"arrows", "points"})
_SOLID = rr.components.FillMode.Solid


def _wxyz_to_xyzw(q: ArrayLike) -> NDArray[np.float64]:
    """Reorder MuJoCo quaternions (w, x, y, z) to rerun's (x, y, z, w), along the last axis."""
    return np.asarray(q, dtype=np.float64)[..., _WXYZ_TO_XYZW]


def _to_rgba8(rgba: ArrayLike) -> tuple[int, int, int, int]:
    """Convert a MuJoCo-style colour (3 or 4 floats in [0, 1]) to an RGBA tuple of uint8."""
    c = np.asarray(rgba, dtype=np.float64).ravel()
    if c.shape not in ((3,), (4,)):
        raise ValueError(f"a colour needs 3 or 4 components in [0, 1], got shape {c.shape}")
    if c.shape == (3,):
        c = np.append(c, 1.0)
    c8 = np.round(np.clip(c, 0.0, 1.0) * 255.0).astype(np.uint8)
    return (int(c8[0]), int(c8[1]), int(c8[2]), int(c8[3]))


def _entity_part(name: str) -> str:
    """Escape one user-given name so it is a single entity-path part."""
    return rr.escape_entity_path_part(name)


def _entity_path(name: str) -> str:
    """Escape a user-given, possibly ``/``-separated name part by part."""
    parts = [p for p in name.split("/") if p]
    if not parts:
        raise ValueError(f"empty name {name!r}")
    return "/".join(_entity_part(p) for p in parts)


def _component_names(n: int) -> list[str]:
    """Names of the per-component series of an ``n``-vector scalar."""
    if n in (2, 3):
        return ["x", "y", "z"][:n]
    return [str(i) for i in range(n)]


def _geom_rgba(model: mujoco.MjModel, geom_id: int) -> NDArray[np.float64]:
    """A geom's colour as MuJoCo draws it: its material's unless its own rgba was set."""
    rgba = np.array(model.geom_rgba[geom_id], dtype=np.float64)
    mat_id = int(model.geom_matid[geom_id])
    if mat_id >= 0 and np.allclose(rgba, _DEFAULT_GEOM_RGBA):
        rgba = np.array(model.mat_rgba[mat_id], dtype=np.float64)
    return rgba


def _mesh_arrays(
    model: mujoco.MjModel, mesh_id: int
) -> tuple[NDArray[np.float32], NDArray[np.uint32], NDArray[np.float32]]:
    """Vertices, triangles and normals of a model mesh, in the geom frame.

    Corners are unshared and given their face's normal (flat shading), so sharp edges stay
    sharp; the normals come from the triangles' winding (MuJoCo's own ``mesh_normal`` is not
    reliable for meshes given without normals).
    """
    vadr, vnum = int(model.mesh_vertadr[mesh_id]), int(model.mesh_vertnum[mesh_id])
    fadr, fnum = int(model.mesh_faceadr[mesh_id]), int(model.mesh_facenum[mesh_id])
    verts = np.asarray(model.mesh_vert[vadr : vadr + vnum], dtype=np.float64)
    faces = np.asarray(model.mesh_face[fadr : fadr + fnum], dtype=np.int64)
    corners = verts[faces]  # (F, 3 corners, 3)
    face_n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(face_n, axis=1, keepdims=True)
    face_n = np.divide(face_n, length, out=np.zeros_like(face_n), where=length > 0)
    positions = corners.reshape(-1, 3).astype(np.float32)
    normals = np.repeat(face_n, 3, axis=0).astype(np.float32)
    triangles = np.arange(3 * fnum, dtype=np.uint32).reshape(fnum, 3)
    return positions, triangles, normals


HFIELD_REPLAY_MAX_CELLS = 200  # per side of a height field in a replay


def _hfield_arrays(
    model: mujoco.MjModel, hfield_id: int
) -> tuple[NDArray[np.float32], NDArray[np.uint32], NDArray[np.float32]]:
    """Top surface of a height field as a triangle mesh in the geom frame.

    MuJoCo's layout: ``size = (radius_x, radius_y, elevation_z, base_z)``, row-major data in
    [0, 1] with rows along y, the surface spanning z in [0, elevation_z].
    """
    nrow, ncol = int(model.hfield_nrow[hfield_id]), int(model.hfield_ncol[hfield_id])
    adr = int(model.hfield_adr[hfield_id])
    sx, sy, sz, _base = (float(v) for v in model.hfield_size[hfield_id])
    z = np.asarray(model.hfield_data[adr : adr + nrow * ncol], dtype=np.float64)
    z = z.reshape(nrow, ncol) * sz
    # A replay shows the floor, it does not collide with it: subsample large fields so a 12 m
    # textured floor costs a few MB, not tens (the physics keeps the full resolution).
    stride = max(1, -(-max(nrow, ncol) // HFIELD_REPLAY_MAX_CELLS))
    if stride > 1:
        # keep every stride-th sample; the kept grid spans [-s, -s + 2 s * last / (n - 1)]
        last_col, last_row = (ncol - 1) // stride * stride, (nrow - 1) // stride * stride
        z = z[::stride, ::stride]
        x = np.linspace(-sx, -sx + 2.0 * sx * last_col / (ncol - 1), z.shape[1])
        y = np.linspace(-sy, -sy + 2.0 * sy * last_row / (nrow - 1), z.shape[0])
        nrow, ncol = z.shape
    else:
        x = np.linspace(-sx, sx, ncol)
        y = np.linspace(-sy, sy, nrow)
    xx, yy = np.meshgrid(x, y)
    positions = np.stack([xx, yy, z], axis=-1).reshape(-1, 3).astype(np.float32)
    dzdy, dzdx = np.gradient(z, y, x) if nrow > 1 and ncol > 1 else (np.zeros_like(z),) * 2
    n = np.stack([-dzdx, -dzdy, np.ones_like(z)], axis=-1).reshape(-1, 3)
    normals = (n / np.linalg.norm(n, axis=1, keepdims=True)).astype(np.float32)
    r, c = np.meshgrid(np.arange(nrow - 1), np.arange(ncol - 1), indexing="ij")
    v00 = (r * ncol + c).ravel()
    v01, v10 = v00 + 1, v00 + ncol
    v11 = v10 + 1
    triangles = np.concatenate(
        [np.stack([v00, v01, v11], axis=1), np.stack([v00, v11, v10], axis=1)]
    ).astype(np.uint32)
    return positions, triangles, normals


def _plane_arrays(
    size: ArrayLike,
) -> tuple[NDArray[np.float32], NDArray[np.uint32], NDArray[np.float32]]:
    """A plane geom as a quad (two triangles) facing +z; size 0 means infinite."""
    sx, sy = (float(s) if s > 0 else INFINITE_PLANE_HALF_SIZE for s in np.asarray(size)[:2])
    positions = np.array(
        [[-sx, -sy, 0.0], [sx, -sy, 0.0], [sx, sy, 0.0], [-sx, sy, 0.0]], dtype=np.float32
    )
    triangles = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
    normals = np.tile(np.array([0.0, 0.0, 1.0], dtype=np.float32), (4, 1))
    return positions, triangles, normals


class _GeomVisual:
    """How one geom is drawn: its entity, the archetype used and how to recolour it."""

    __slots__ = ("archetype", "color", "entity", "geometry")

    def __init__(self, entity: str, archetype: type, geometry: Any) -> None:
        self.entity = entity
        self.archetype = archetype
        self.geometry = geometry
        self.color: tuple[int, int, int, int] | None = None

    def color_update(self, rgba8: tuple[int, int, int, int]) -> Any:
        """A partial update of the archetype that changes only the colour."""
        if self.archetype is rr.Mesh3D:
            return rr.Mesh3D.from_fields(albedo_factor=rgba8)
        return self.archetype.from_fields(colors=[rgba8])


def _geom_geometry(model: mujoco.MjModel, geom_id: int) -> tuple[type, Any] | None:
    """The static rerun geometry (without colour) of a geom in its own frame, or None."""
    gtype = int(model.geom_type[geom_id])
    size = np.asarray(model.geom_size[geom_id], dtype=np.float64)
    data_id = int(model.geom_dataid[geom_id])
    g = mujoco.mjtGeom
    if gtype == g.mjGEOM_BOX:
        return rr.Boxes3D, rr.Boxes3D(half_sizes=[size], fill_mode=_SOLID)
    if gtype == g.mjGEOM_SPHERE:
        return rr.Ellipsoids3D, rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], fill_mode=_SOLID)
    if gtype == g.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D, rr.Ellipsoids3D(half_sizes=[size], fill_mode=_SOLID)
    if gtype == g.mjGEOM_CYLINDER:
        return rr.Cylinders3D, rr.Cylinders3D(
            lengths=[2.0 * size[1]], radii=[size[0]], fill_mode=_SOLID
        )
    if gtype == g.mjGEOM_CAPSULE:
        # rerun's capsule runs from (0, 0, 0) to (0, 0, length); MuJoCo's is centred.
        return rr.Capsules3D, rr.Capsules3D(
            lengths=[2.0 * size[1]],
            radii=[size[0]],
            translations=[[0.0, 0.0, -size[1]]],
            fill_mode=_SOLID,
        )
    if gtype in (g.mjGEOM_MESH, g.mjGEOM_SDF) and data_id >= 0:
        pos, tri, nrm = _mesh_arrays(model, data_id)
    elif gtype == g.mjGEOM_HFIELD and data_id >= 0:
        pos, tri, nrm = _hfield_arrays(model, data_id)
    elif gtype == g.mjGEOM_PLANE:
        pos, tri, nrm = _plane_arrays(size)
    else:
        return None
    return rr.Mesh3D, rr.Mesh3D(vertex_positions=pos, triangle_indices=tri, vertex_normals=nrm)


class ReplayRecorder:
    """Record a MuJoCo simulation to a rerun ``.rrd`` file, headlessly.

    Args:
        model: the model whose bodies and geoms are drawn. Geometry is read once, here.
        path: the ``.rrd`` file to write; its directory must exist. The recording goes to
            ``path.with_suffix(".rrd.tmp")`` first and is renamed on `close`.
        application_id: rerun application id (groups recordings in the viewer).
        recording_name: optional human-readable name of the recording.
        geom_groups: only geoms in these MuJoCo groups are drawn (visual groups by default).
        flush_every: body poses and scalars are buffered and sent every this many steps.

    Use as a context manager; leaving the block normally finalises the file (as `close`, alias
    `save`, does), leaving it with an exception discards it (as `abort` does).

    Attributes:
        path: the final ``.rrd`` path; ``tmp_path`` is where it is written until `close`.
        body_entities: entity path of each body, by body id (``world/<name>``; an unnamed body
            is ``body_<id>``; a clash with another body or with ``world/arrows``/``world/points``
            gets a ``_body`` suffix).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        path: str | Path,
        *,
        application_id: str = "canny_twin",
        recording_name: str | None = None,
        geom_groups: Iterable[int] = (0, 1, 2),
        flush_every: int = 256,
    ) -> None:
        self.path = Path(path)
        self.tmp_path = self.path.with_suffix(".rrd.tmp")
        parent = self.path.parent
        if not parent.is_dir():
            raise FileNotFoundError(
                f"cannot record a replay to {str(self.path)!r}: directory {str(parent)!r} "
                "does not exist (create it first)"
            )
        if self.path.is_dir():
            raise IsADirectoryError(f"replay path {str(self.path)!r} is a directory")
        if flush_every < 1:
            raise ValueError(f"flush_every must be >= 1, got {flush_every}")

        self.model = model
        self._flush_every = int(flush_every)
        self._groups = frozenset(int(g) for g in geom_groups)
        self._closed = False
        self._n_steps = 0

        # Entity names: one per body, unique, never shadowing world/arrows or world/points.
        used: set[str] = set()
        self.body_entities: list[str] = []
        for b in range(model.nbody):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body_{b}"
            part = _entity_part(name)
            while part in used or part in _RESERVED_WORLD_CHILDREN:
                part += "_body"
            used.add(part)
            self.body_entities.append(f"world/{part}")

        self._rec = rr.RecordingStream(
            application_id, make_default=False, make_thread_default=False
        )
        self._rec.set_log_time_enabled(False)
        self._rec.set_log_tick_enabled(False)
        try:
            self._rec.save(self.tmp_path)
            if recording_name is not None:
                self._rec.send_recording_name(recording_name)
            self._rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            self._geoms: dict[int, _GeomVisual] = {}
            self._log_static_geometry()
        except BaseException:
            self._discard()
            raise

        # Column buffers for the moving bodies (body 0, the world, never moves).
        nb = max(model.nbody - 1, 0)
        self._buf_step = np.zeros(self._flush_every, dtype=np.int64)
        self._buf_time = np.zeros(self._flush_every, dtype=np.float64)
        self._buf_pos = np.zeros((self._flush_every, nb, 3), dtype=np.float64)
        self._buf_quat = np.zeros((self._flush_every, nb, 4), dtype=np.float64)
        self._last_pose: NDArray[np.float64] | None = None  # (nb, 7) last pose sent per body
        self._n_buf = 0
        self._scalar_buf: dict[str, tuple[list[int], list[NDArray[np.float64]]]] = {}
        self._scalar_size: dict[str, int | None] = {}  # None: a plain scalar
        self._shown: dict[str, set[str]] = {"arrows": set(), "points": set()}

    # ------------------------------------------------------------------ setup

    def _log_static_geometry(self) -> None:
        """Log every drawable geom once, statically, in its body's frame."""
        m = self.model
        used: dict[int, set[str]] = {}
        for i in range(m.ngeom):
            if int(m.geom_group[i]) not in self._groups:
                continue
            made = _geom_geometry(m, i)
            if made is None:
                continue
            archetype, geometry = made
            body = int(m.geom_bodyid[i])
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) or f"geom_{i}"
            part = _entity_part(name)
            taken = used.setdefault(body, set())
            while part in taken:
                part += "_geom"
            taken.add(part)
            entity = f"{self.body_entities[body]}/{part}"
            local = rr.Transform3D(
                translation=np.asarray(m.geom_pos[i], dtype=np.float64),
                quaternion=rr.Quaternion(xyzw=_wxyz_to_xyzw(m.geom_quat[i])),
            )
            self._rec.log(entity, local, geometry, static=True)
            self._geoms[i] = _GeomVisual(entity, archetype, geometry)

    @property
    def n_steps(self) -> int:
        """Number of `log_step` calls so far."""
        return self._n_steps

    # ------------------------------------------------------------------ per step

    def log_step(
        self,
        data: mujoco.MjData,
        *,
        scalars: Mapping[str, float | ArrayLike] | None = None,
        arrows: Mapping[str, tuple[ArrayLike, ArrayLike]] | None = None,
        points: Mapping[str, ArrayLike] | None = None,
        geom_colors: Mapping[int, ArrayLike] | None = None,
    ) -> None:
        """Record one time point: body poses from ``data`` plus optional extras.

        Args:
            data: the simulation state; ``data.xpos``/``data.xquat`` must be current (as after
                `mujoco.mj_step` or `mujoco.mj_forward`). Its ``time`` is the ``sim_time``.
            scalars: named values plotted under ``plots/<name>``; ``/`` in a name nests. A
                vector gives one series per component. A name's length must not change.
            arrows: ``name -> (origin, vector)`` in world coordinates, shapes (3,) or (N, 3),
                drawn at ``world/arrows/<name>``. An arrow logged before but missing now is
                cleared, so e.g. a contact force disappears when the contact ends.
            points: ``name -> (N, 3)`` world positions at ``world/points/<name>``; cleared like
                arrows when missing.
            geom_colors: ``geom id -> rgba`` (floats in [0, 1], as ``model.geom_rgba``); only
                geoms whose colour actually changed are re-logged. Ids of geoms that are not
                drawn (filtered group, unsupported type) are ignored.
        """
        if self._closed:
            raise RuntimeError(f"ReplayRecorder for {str(self.path)!r} is already closed")
        if data.xpos.shape[0] != self.model.nbody:
            raise ValueError(
                f"data has {data.xpos.shape[0]} bodies but the recorded model has "
                f"{self.model.nbody}: pass the MjData of the model given to ReplayRecorder"
            )
        step = self._n_steps
        t = float(data.time)

        k = self._n_buf
        self._buf_step[k] = step
        self._buf_time[k] = t
        self._buf_pos[k] = data.xpos[1:]
        self._buf_quat[k] = data.xquat[1:, _WXYZ_TO_XYZW]
        if scalars:
            self._buffer_scalars(k, scalars)
        self._n_buf += 1
        self._n_steps += 1

        immediate = step == 0 or bool(
            arrows or points or geom_colors or self._shown["arrows"] or self._shown["points"]
        )
        if immediate:
            self._rec.set_time(STEP, sequence=step)
            self._rec.set_time(SIM_TIME, duration=t)
            if step == 0:
                self._log_initial_colors()
            if geom_colors:
                self._log_colors(geom_colors)
            self._log_shapes("arrows", arrows or {}, self._arrows_archetype)
            self._log_shapes("points", points or {}, self._points_archetype)

        if self._n_buf == self._flush_every:
            self._send_buffers()

    def _buffer_scalars(self, k: int, scalars: Mapping[str, float | ArrayLike]) -> None:
        for name, value in scalars.items():
            v = np.asarray(value, dtype=np.float64)
            size = None if v.ndim == 0 else int(v.size)
            known = self._scalar_size.setdefault(name, size)
            if known != size:
                raise ValueError(
                    f"scalar {name!r} changed shape: {known} components before, now {size}"
                )
            rows, values = self._scalar_buf.setdefault(name, ([], []))
            rows.append(k)
            values.append(v.ravel())

    def _log_initial_colors(self) -> None:
        """Colours are temporal (so they can change), logged at the first step."""
        for i, g in self._geoms.items():
            g.color = _to_rgba8(_geom_rgba(self.model, i))
            self._rec.log(g.entity, g.color_update(g.color))

    def _log_colors(self, geom_colors: Mapping[int, ArrayLike]) -> None:
        for i, rgba in geom_colors.items():
            g = self._geoms.get(int(i))
            if g is None:
                continue
            c = _to_rgba8(rgba)
            if c != g.color:
                g.color = c
                self._rec.log(g.entity, g.color_update(c))

    @staticmethod
    def _arrows_archetype(value: Any) -> Any:
        origin, vector = value
        o = np.asarray(origin, dtype=np.float64).reshape(-1, 3)
        v = np.asarray(vector, dtype=np.float64).reshape(-1, 3)
        return rr.Arrows3D(origins=o, vectors=v)

    @staticmethod
    def _points_archetype(value: Any) -> Any:
        return rr.Points3D(np.asarray(value, dtype=np.float64).reshape(-1, 3))

    def _log_shapes(self, kind: str, items: Mapping[str, Any], make: Any) -> None:
        shown = self._shown[kind]
        now = set()
        for name, value in items.items():
            entity = f"world/{kind}/{_entity_path(name)}"
            self._rec.log(entity, make(value))
            now.add(entity)
        for entity in shown - now:
            self._rec.log(entity, rr.Clear(recursive=False))
        self._shown[kind] = now

    def _send_buffers(self) -> None:
        """Send buffered body poses (only rows where a body moved) and scalars as columns."""
        n = self._n_buf
        if n == 0:
            return
        steps, times = self._buf_step[:n], self._buf_time[:n]
        nb = self._buf_pos.shape[1]
        if nb:
            poses = np.concatenate([self._buf_pos[:n], self._buf_quat[:n]], axis=2)  # (n, nb, 7)
            prev = np.concatenate(
                [
                    poses[:1] if self._last_pose is None else self._last_pose[None],
                    poses[:-1],
                ]
            )
            changed = np.any(poses != prev, axis=2)  # (n, nb)
            if self._last_pose is None:
                changed[0] = True
            self._last_pose = poses[-1].copy()
            for b in range(nb):
                rows = np.flatnonzero(changed[:, b])
                if rows.size == 0:
                    continue
                self._rec.send_columns(
                    self.body_entities[b + 1],
                    indexes=[
                        rr.TimeColumn(STEP, sequence=steps[rows]),
                        rr.TimeColumn(SIM_TIME, duration=times[rows]),
                    ],
                    columns=rr.Transform3D.columns(
                        translation=poses[rows, b, :3], quaternion=poses[rows, b, 3:]
                    ),
                )
        for name, (rows_list, values) in self._scalar_buf.items():
            if not rows_list:
                continue
            rows = np.asarray(rows_list, dtype=np.int64)
            index = [
                rr.TimeColumn(STEP, sequence=steps[rows]),
                rr.TimeColumn(SIM_TIME, duration=times[rows]),
            ]
            table = np.stack(values)  # (rows, components)
            base = f"plots/{_entity_path(name)}"
            if self._scalar_size[name] is None:
                self._rec.send_columns(base, index, rr.Scalars.columns(scalars=table[:, 0]))
            else:
                for j, comp in enumerate(_component_names(table.shape[1])):
                    self._rec.send_columns(
                        f"{base}/{comp}", index, rr.Scalars.columns(scalars=table[:, j])
                    )
            rows_list.clear()
            values.clear()
        self._n_buf = 0

    def log_text(self, entity: str, text: str, *, step: int) -> None:
        """A text entry (``rr.TextLog``) at ``entity`` on the step timeline at ``step`` (for
        what is known only later, e.g. an event's classification at its onset)."""
        if self._closed:
            raise RuntimeError(f"ReplayRecorder for {str(self.path)!r} is already closed")
        self._rec.reset_time()
        self._rec.set_time(STEP, sequence=int(step))
        self._rec.log(entity, rr.TextLog(text))

    def log_static(self, entity: str, archetype: Any) -> None:
        """Log ``archetype`` (a rerun archetype) at ``entity`` once, for the whole recording."""
        if self._closed:
            raise RuntimeError(f"ReplayRecorder for {str(self.path)!r} is already closed")
        self._rec.log(entity, archetype, static=True)

    def send_blueprint(self, blueprint: Any) -> None:
        """Store a default viewer layout (a `rerun.blueprint.Blueprint`) in the recording."""
        self._rec.send_blueprint(blueprint, make_active=True, make_default=True)

    # ------------------------------------------------------------------ finishing

    def flush(self) -> None:
        """Send everything buffered so far and wait until it reached the (temporary) file."""
        if self._closed:
            return
        self._send_buffers()
        self._rec.flush()

    def close(self) -> Path:
        """Finalise the recording and atomically move it to `path`; idempotent.

        Returns:
            The path of the complete ``.rrd`` file.
        """
        if self._closed:
            return self.path
        try:
            self._send_buffers()
            self._rec.flush()
            self._rec.disconnect()  # writes the footer and closes the file
        except BaseException:
            self._discard()
            raise
        self._closed = True
        os.replace(self.tmp_path, self.path)
        return self.path

    save = close

    def abort(self) -> None:
        """Stop recording and delete the partial file; no ``.rrd`` is produced."""
        if not self._closed:
            self._discard()

    def _discard(self) -> None:
        self._closed = True
        try:
            self._rec.disconnect()
        finally:
            self.tmp_path.unlink(missing_ok=True)

    def __enter__(self) -> ReplayRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


# ---------------------------------------------------------------------- reading back


def _reader(path: str | Path) -> Any:
    from rerun.chunk import RrdReader

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no recording at {str(p)!r}")
    return RrdReader(p)


def read_entity_paths(path: str | Path, *, include_properties: bool = False) -> set[str]:
    """Entity paths stored in a ``.rrd`` file, without the leading ``/`` (as they are logged).

    Uses `rerun.chunk.RrdReader` (rerun >= 0.41), which needs the file's footer, so this also
    checks the file is complete.
    """
    schema = _reader(path).store().schema()
    return {p.lstrip("/") for p in schema.entity_paths(include_properties=include_properties)}


def read_time_points(
    path: str | Path, timeline: str = STEP, *, entity: str | None = None
) -> NDArray[np.int64]:
    """Sorted distinct values a timeline takes in a ``.rrd`` file (optionally for one entity).

    ``sim_time`` values come back as integer nanoseconds, ``step`` values as integers.
    """
    want = None if entity is None else "/" + entity.lstrip("/")
    values: list[NDArray[np.int64]] = []
    for chunk in _reader(path).stream().to_chunks():
        if want is not None and chunk.entity_path != want:
            continue
        if timeline not in chunk.timeline_names:
            continue
        column = chunk.to_record_batch().column(timeline)
        values.append(np.asarray(column.cast("int64").to_numpy(zero_copy_only=False)))
    if not values:
        return np.zeros(0, dtype=np.int64)
    return np.unique(np.concatenate(values))
