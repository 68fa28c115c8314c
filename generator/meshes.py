"""SceneMesh: every triangle of a scene with its object, material, semantic class and solidity.

World frame (Z up, metres). ``build_meshes(spec)`` is a pure function of the spec (numpy only, bit
for bit the same vertices for the same spec). Architecture per room: floor and ceiling (the room's
polygon grown by half a wall thickness under/over the walls, ear-clipped), one wall face per polygon
edge, extended half a wall thickness past its convex corners and ending exactly at its reflex corners
(so rooms are closed for ray casting and nothing pokes into an L- or U-shaped room), holes for openings, reveals through the wall,
skirting boards, door casings and thresholds, window frames, sill boards and glass panes (6 mm
boxes, ``face_solid`` False), door leaves at their opening angle. Furniture: the library's parts
transformed by the object's yaw and position, one object-table row per spec object. Catalog
furniture (objects with an ``asset``): the model's triangles from the CC0 asset library, scaled by
the record's ``scale``, one material per model material group; groups whose MTL opacity is below 1
(glass) are not solid.

UVs are per triangle corner. Procedural geometry is box-projected (the two axes other than the face
normal's dominant one), 1 UV unit = 1 m: world coordinates for architecture, object-local
coordinates for furniture (textures move with the object). xatlas is not used: box projection is
deterministic, seam-free on the box-like parts that make up most pieces, and costs nothing. Catalog
furniture keeps the model's own texture coordinates (unitless, as the model's image textures
expect; 0 where the model has none).

``mesh.npz`` is a ZIP_STORED archive written with fixed timestamps (``np.savez`` stamps the current
time), so its bytes are identical for the same spec.

Over 500 lines on purpose: the SceneMesh and every builder that appends to it stay together, so one
file fixes the face order that the ray caster, the labels and the Blender build share.
"""

from __future__ import annotations

import functools
import io
import json
import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lenscope.atomic import atomic_path, dumps_json
from lenscope.errors import IntegrityError, UserError

from . import polygons as pg
from .records import FloorPlan, Leaf, Opening, Room, SceneObject
from .semantics import semantic_id

if TYPE_CHECKING:
    from .spec import SceneSpec

ARRAYS = ("vertices", "faces", "uv", "face_object", "face_material", "face_semantic", "face_solid")
GLASS_THICKNESS = 0.006
LEAF_THICKNESS = 0.04
CASING_WIDTH = 0.06
CASING_DEPTH = 0.015
WINDOW_FRAME = 0.05
WINDOW_FRAME_DEPTH = 0.06
THRESHOLD_HEIGHT = 0.008
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


# ------------------------------------------------------------------------------------------------
# SceneMesh
# ------------------------------------------------------------------------------------------------
@dataclass
class SceneMesh:
    """Triangles of a scene with per-face attributes and the object table (see docs/architecture.md)."""

    vertices: np.ndarray  #: (V, 3) float64 world positions, metres
    faces: np.ndarray  #: (F, 3) int32 vertex indices
    uv: np.ndarray  #: (F, 3, 2) float32 per-corner UVs: metres (box projection), catalog models' own UVs (unitless)
    face_object: np.ndarray  #: (F,) int32 row of ``objects``
    face_material: np.ndarray  #: (F,) int32 spec material id
    face_semantic: np.ndarray  #: (F,) int16 class id (generator/semantics.py)
    face_solid: np.ndarray  #: (F,) bool, False for glass (and transparent catalog materials) and emitters
    #: [{"name", "category", "semantic", "face_start", "face_count", "material_ids"}], plus "asset" for catalog models
    objects: list = field(default_factory=list)

    def __post_init__(self) -> None:
        f = len(self.faces)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise ValueError(f"vertices: expected (V, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise ValueError(f"faces: expected (F, 3), got {self.faces.shape}")
        if self.uv.shape != (f, 3, 2):
            raise ValueError(f"uv: expected ({f}, 3, 2), got {self.uv.shape}")
        for name in ("face_object", "face_material", "face_semantic", "face_solid"):
            if getattr(self, name).shape != (f,):
                raise ValueError(f"{name}: expected ({f},), got {getattr(self, name).shape}")

    @property
    def n_faces(self) -> int:
        return int(len(self.faces))

    def object_index(self, name: str) -> int:
        """Row of the object called ``name`` (KeyError if absent)."""
        for i, o in enumerate(self.objects):
            if o["name"] == name:
                return i
        raise KeyError(name)

    def object_faces(self, name: str) -> slice:
        """Face range of the object called ``name``."""
        o = self.objects[self.object_index(name)]
        return slice(o["face_start"], o["face_start"] + o["face_count"])

    # -- I/O ------------------------------------------------------------------------------------------
    def to_bytes(self) -> bytes:
        """The ``mesh.npz`` bytes: a stored (uncompressed) zip with fixed timestamps, deterministic."""
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
            arrays = {name: getattr(self, name) for name in ARRAYS}
            arrays["objects"] = np.array(dumps_json(self.objects))
            for name in (*ARRAYS, "objects"):
                member = io.BytesIO()
                np.lib.format.write_array(member, np.ascontiguousarray(arrays[name]), allow_pickle=False)
                info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME)
                info.compress_type = zipfile.ZIP_STORED
                info.external_attr = 0o644 << 16
                info.create_system = 3
                zf.writestr(info, member.getvalue())
        return buf.getvalue()

    def save(self, path: str | os.PathLike) -> None:
        """Write ``mesh.npz`` atomically."""
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                f.write(self.to_bytes())
                f.flush()
                os.fsync(f.fileno())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "SceneMesh":
        """Read a ``mesh.npz`` written by :meth:`save` (IntegrityError if members are missing)."""
        path = Path(path)
        if not path.is_file():
            raise UserError(f"{path}: mesh file not found")
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [n for n in (*ARRAYS, "objects") if n not in z.files]
                if missing:
                    raise IntegrityError(f"{path}: missing arrays {missing}")
                arrays = {n: z[n] for n in ARRAYS}
                objects = json.loads(z["objects"].item())
        except (OSError, ValueError, zipfile.BadZipFile) as exc:
            raise IntegrityError(f"{path}: not a readable mesh.npz ({exc})") from None
        return cls(objects=objects, **arrays)


# ------------------------------------------------------------------------------------------------
# assembling
# ------------------------------------------------------------------------------------------------
def box_uv(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per-corner box-projection UVs (F, 3, 2) in metres of ``vertices`` (any frame)."""
    tri = vertices[faces]  # (F, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    dom = np.argmax(np.abs(n), axis=1)
    uv = np.empty((len(faces), 3, 2), dtype=np.float64)
    for axis, (a, b) in enumerate(((1, 2), (0, 2), (0, 1))):
        m = dom == axis
        uv[m, :, 0] = tri[m][:, :, a]
        uv[m, :, 1] = tri[m][:, :, b]
    return uv.astype(np.float32)


class _Builder:
    """Accumulates triangles object by object."""

    def __init__(self) -> None:
        self.v: list[np.ndarray] = []
        self.f: list[np.ndarray] = []
        self.uv: list[np.ndarray] = []
        self.obj: list[np.ndarray] = []
        self.mat: list[np.ndarray] = []
        self.sem: list[np.ndarray] = []
        self.solid: list[np.ndarray] = []
        self.objects: list[dict] = []
        self.nv = 0
        self.nf = 0
        self._cur: dict | None = None

    def begin(self, name: str, category: str, semantic: str, asset: str | None = None) -> None:
        self._cur = {"name": name, "category": category, "semantic": semantic, "face_start": self.nf,
                     "face_count": 0, "material_ids": set()}
        if asset is not None:  # a catalog model: artist-made normals are smooth (the Blender build)
            self._cur["asset"] = asset

    def add(self, vertices: np.ndarray, faces: np.ndarray, material: int, semantic: int, solid: bool,
            uv_vertices: np.ndarray | None = None, uv: np.ndarray | None = None) -> None:
        """Add triangles to the current object (``uv_vertices``: the frame UVs are projected in;
        ``uv``: given (F, 3, 2) per-corner UVs instead of a projection)."""
        if len(faces) == 0:
            return
        vertices = np.asarray(vertices, dtype=np.float64)
        faces = np.asarray(faces, dtype=np.int64)
        if uv is not None:
            self.uv.append(np.asarray(uv, dtype=np.float32).reshape(len(faces), 3, 2))
        else:
            uvv = vertices if uv_vertices is None else np.asarray(uv_vertices, dtype=np.float64)
            self.uv.append(box_uv(uvv, faces))
        self.v.append(vertices)
        self.f.append((faces + self.nv).astype(np.int32))
        k = len(faces)
        row = len(self.objects)
        self.obj.append(np.full(k, row, np.int32))
        self.mat.append(np.full(k, material, np.int32))
        self.sem.append(np.full(k, semantic, np.int16))
        self.solid.append(np.full(k, bool(solid), bool))
        self.nv += len(vertices)
        self.nf += k
        self._cur["face_count"] += k
        self._cur["material_ids"].add(int(material))

    def end(self) -> None:
        cur = self._cur
        self._cur = None
        if cur["face_count"] == 0:
            return
        cur["material_ids"] = sorted(cur["material_ids"])
        self.objects.append(cur)

    def mesh(self) -> SceneMesh:
        if not self.f:
            raise ValueError("spec: nothing to build")
        return SceneMesh(vertices=np.concatenate(self.v), faces=np.concatenate(self.f), uv=np.concatenate(self.uv),
                         face_object=np.concatenate(self.obj), face_material=np.concatenate(self.mat),
                         face_semantic=np.concatenate(self.sem), face_solid=np.concatenate(self.solid),
                         objects=self.objects)


# ------------------------------------------------------------------------------------------------
# primitives (world frame)
# ------------------------------------------------------------------------------------------------
_BOX_FACES = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                       [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], dtype=np.int64)


def box_mesh(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box with outward-facing triangles: (vertices (8, 3), faces (12, 3))."""
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], dtype=np.float64)
    return v, _BOX_FACES.copy()


def _wall_box(axis: str, a0: float, a1: float, c0: float, c1: float, z0: float, z1: float):
    """Box given along-wall extent [a0, a1], across extent [c0, c1] (world x or y by ``axis``)."""
    c0, c1 = min(c0, c1), max(c0, c1)
    if axis == "x":  # wall line x = const: across is x, along is y
        return box_mesh(c0, c1, a0, a1, z0, z1)
    return box_mesh(a0, a1, c0, c1, z0, z1)


def quad(p0, p1, p2, p3) -> tuple[np.ndarray, np.ndarray]:
    """Two triangles of the quad p0 p1 p2 p3 (counter-clockwise seen from the front)."""
    return np.array([p0, p1, p2, p3], dtype=np.float64), np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)


def wall_face(axis: str, coord: float, inward: int, lo: float, hi: float, z0: float, z1: float,
              holes: list[tuple[float, float, float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """A vertical wall face in the plane ``axis = coord`` spanning [lo, hi] x [z0, z1], facing
    ``inward``, with rectangular holes (a0, a1, h0, h1). Triangulated on the grid of all hole edges
    (no T-junctions inside the face)."""
    us = sorted({lo, hi, *[min(max(h[0], lo), hi) for h in holes], *[min(max(h[1], lo), hi) for h in holes]})
    vs = sorted({z0, z1, *[min(max(h[2], z0), z1) for h in holes], *[min(max(h[3], z0), z1) for h in holes]})
    us, vs = np.array(us), np.array(vs)
    nu, nv = len(us), len(vs)
    uu, vv = np.meshgrid(us, vs, indexing="ij")
    if axis == "y":
        verts = np.stack([uu.ravel(), np.full(uu.size, coord), vv.ravel()], axis=1)
    else:
        verts = np.stack([np.full(uu.size, coord), uu.ravel(), vv.ravel()], axis=1)
    faces = []
    for i in range(nu - 1):
        for j in range(nv - 1):
            cu, cv = (us[i] + us[i + 1]) / 2, (vs[j] + vs[j + 1]) / 2
            if any(h[0] < cu < h[1] and h[2] < cv < h[3] for h in holes):
                continue
            a, b, c, d = i * nv + j, (i + 1) * nv + j, (i + 1) * nv + j + 1, i * nv + j + 1
            faces += [[a, b, c], [a, c, d]]
    faces = np.array(faces, dtype=np.int64).reshape(-1, 3)
    # orient towards the room: normal of (b - a) x (c - a) for the grid is along +normal of the plane
    normal_sign = 1 if axis == "x" else -1  # (u, z) grid: x-plane -> +x normal; y-plane -> -y normal
    if normal_sign != inward:
        faces = faces[:, ::-1].copy()
    return verts, faces


def _rot_z(yaw_deg: float) -> np.ndarray:
    th = math.radians(yaw_deg)
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# ------------------------------------------------------------------------------------------------
# architecture
# ------------------------------------------------------------------------------------------------
def _room_openings(plan: FloorPlan, room: Room, axis: str, face: float, lo: float | None = None,
                   hi: float | None = None) -> list[Opening]:
    """The openings of ``room`` in its wall face ``axis = face`` (world metres), by id; with ``lo``,
    ``hi``: only those within that stretch of the face (a room may have two faces on one line)."""
    t = plan.building.wall_thickness
    out = []
    for o in plan.openings:
        if room.id in o.rooms and o.axis == axis and abs(abs(o.coord - face) - t / 2) < 1e-4:
            if lo is not None and (o.hi <= lo + 1e-6 or o.lo >= hi - 1e-6):
                continue
            out.append(o)
    return sorted(out, key=lambda o: o.id)


def outline(room: Room, grow: float) -> list[tuple[float, float]]:
    """The room's polygon grown by ``grow`` metres (mitred; exact for rectilinear polygons): each
    edge moves outwards along its normal, corners where the moved edges meet. CCW, world XY."""
    poly = room.polygon
    n = len(poly)
    out = []
    for i in range(n):
        p0, p1, p2 = np.array(poly[i - 1]), np.array(poly[i]), np.array(poly[(i + 1) % n])
        d0 = (p1 - p0) / np.linalg.norm(p1 - p0)
        d1 = (p2 - p1) / np.linalg.norm(p2 - p1)
        n0 = np.array([d0[1], -d0[0]])  # outward normal of a CCW edge
        n1 = np.array([d1[1], -d1[0]])
        # corner of the two offset lines: p1 + grow * (n0 + n1) / (1 + n0 . n1) (mitre)
        k = 1.0 + float(n0 @ n1)
        q = p1 + grow * (n0 + n1) / k if k > 1e-9 else p1 + grow * n0
        out.append((float(q[0]), float(q[1])))
    return out


def polygon_mesh(poly: list[tuple[float, float]], z: float, up: bool) -> tuple[np.ndarray, np.ndarray]:
    """A horizontal polygon at height ``z`` triangulated by ear clipping; faces up (+Z) or down."""
    tri = pg.triangulate(poly)
    v = np.array([(x, y, z) for x, y in poly], dtype=np.float64)
    return v, (tri if up else tri[:, ::-1].copy())


def _wall_pieces(room: Room, w, lo: float, hi: float, z0: float, z1: float, holes: list) -> list:
    """The face of wall ``w`` over [lo, hi] (world metres) up to the ceiling: a flat ceiling's face is
    one rectangle with holes; under a sloped ceiling the face reaches its lower end's height with the
    holes, and a sloped strip (a triangle) closes it up to the ceiling plane."""
    if not room.slope:
        return [wall_face(w.axis, w.coord, w.inward, lo, hi, z0, z1, holes)]

    def at(u: float) -> tuple[float, float]:
        return (w.coord, u) if w.axis == "x" else (u, w.coord)

    za, zb = room.ceiling_z(*at(lo)), room.ceiling_z(*at(hi))
    low = min(za, zb)
    out = [wall_face(w.axis, w.coord, w.inward, lo, hi, z0, low, holes)]
    if abs(za - zb) > 1e-9:
        pa, pb = at(lo), at(hi)
        v = np.array([(pa[0], pa[1], low), (pb[0], pb[1], low), (pb[0], pb[1], zb), (pa[0], pa[1], za)])
        f = np.array([[0, 1, 2]] if zb > za else [[0, 1, 3]], dtype=np.int64)  # the fourth corner is the low end
        normal = np.cross(v[f[0, 1]] - v[f[0, 0]], v[f[0, 2]] - v[f[0, 0]])
        inward = np.array([w.inward, 0.0, 0.0]) if w.axis == "x" else np.array([0.0, w.inward, 0.0])
        if float(normal @ inward) < 0:
            f = f[:, ::-1].copy()
        out.append((v, f))
    return out


def angled_face(a: tuple[float, float], b: tuple[float, float], z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """The vertical wall face over the polygon edge a -> b (CCW room, world metres) facing into the
    room (the edge's left side). It ends exactly at both corners: the axis-aligned faces beside it
    pass through them too, so the corner is closed without an extension."""
    v, f = quad((a[0], a[1], z0), (b[0], b[1], z0), (b[0], b[1], z1), (a[0], a[1], z1))
    n = np.cross(v[1] - v[0], v[3] - v[0])
    left = np.array([-(b[1] - a[1]), b[0] - a[0], 0.0])
    if float(n @ left) < 0:
        f = f[:, ::-1].copy()
    return v, f


def _build_room(b: _Builder, plan: FloorPlan, room: Room) -> None:
    t = plan.building.wall_thickness
    h = t / 2
    z0 = room.floor_z
    z1 = z0 + room.height
    mats = room.materials
    sem_floor, sem_wall, sem_ceil, sem_skirt = (semantic_id(n) for n in ("floor", "wall", "ceiling", "skirting"))
    under = outline(room, h)  # floor and ceiling reach under the walls to their centre lines

    b.begin(f"room{room.id}_floor", "floor", "floor")
    v, f = polygon_mesh(under, z0, up=True)
    b.add(v, f, mats["floor"], sem_floor, True)
    b.end()

    b.begin(f"room{room.id}_ceiling", "ceiling", "ceiling")
    v, f = polygon_mesh(under, z1, up=False)
    if room.slope:  # a sloped ceiling: the same polygon on the tilted plane
        v[:, 2] = [room.ceiling_z(x, y) for x, y in under]
    b.add(v, f, mats["ceiling"], sem_ceil, True)
    b.end()

    walls = room.walls()
    b.begin(f"room{room.id}_walls", "walls", "wall")
    for w in walls:
        holes = [(o.lo, o.hi, z0 + o.sill, z0 + o.top) for o in _room_openings(plan, room, w.axis, w.coord, w.lo, w.hi)]
        # past convex corners the face runs on to the wall's centre line (the room is closed for rays);
        # at reflex corners it ends at the corner (more would poke into the room)
        lo = w.lo - (h if w.convex_lo else 0.0)
        hi = w.hi + (h if w.convex_hi else 0.0)
        for v, f in _wall_pieces(room, w, lo, hi, z0, z1, holes):
            b.add(v, f, mats["wall"], sem_wall, True)
    for (ax, ay), (bx, by) in pg.edges(room.polygon):  # an angled (45-degree) wall: one plain face
        if abs(ax - bx) > 1e-9 and abs(ay - by) > 1e-9:
            v, f = angled_face((ax, ay), (bx, by), z0, z1)
            b.add(v, f, mats["wall"], sem_wall, True)
    b.end()

    if room.structures:  # columns and beams: boxes in the wall material
        b.begin(f"room{room.id}_structure", "structure", "otherstructure")
        for st in room.structures:
            x0, y0, sz0, x1, y1, sz1 = st["box"]
            v, f = box_mesh(x0, x1, y0, y1, sz0, sz1)
            b.add(v, f, mats["wall"], semantic_id("otherstructure"), True)
        b.end()

    sk_h = plan.building.skirting_height
    sk_d = plan.building.skirting_depth
    if sk_h > 0:
        b.begin(f"room{room.id}_skirting", "skirting", "skirting")
        for w in walls:
            axis, coord, lo, hi, inward = w.axis, w.coord, w.lo, w.hi, w.inward
            # boards along x walls run corner to corner (and on past reflex corners by a board's depth,
            # closing the corner); boards along y walls stop at them at convex corners
            if axis == "x":
                lo, hi = lo + (sk_d if w.convex_lo else 0.0), hi - (sk_d if w.convex_hi else 0.0)
            else:
                lo, hi = lo - (0.0 if w.convex_lo else sk_d), hi + (0.0 if w.convex_hi else sk_d)
            cuts = []
            for o in _room_openings(plan, room, axis, coord, w.lo, w.hi):
                if o.kind == "window" or o.sill > sk_h:
                    continue
                pad = CASING_WIDTH if o.kind == "door" else 0.0
                cuts.append((o.lo - pad, o.hi + pad))
            segs = pg.subtract_intervals(lo, hi, cuts)
            for a0, a1 in segs:
                if a1 - a0 < 0.01:
                    continue
                v, f = _wall_box(axis, a0, a1, coord, coord + inward * sk_d, z0, z0 + sk_h)
                b.add(v, f, mats["skirting"], sem_skirt, True)
        b.end()


def _build_opening(b: _Builder, plan: FloorPlan, o: Opening) -> None:
    t = plan.building.wall_thickness
    rooms = plan.rooms
    axis, c, a0, a1 = o.axis, o.coord, o.lo, o.hi
    fz = rooms[o.rooms[0]].floor_z
    s0, s1 = fz + o.sill, fz + o.top
    m = o.materials
    frame_mat = m["frame"]
    sem_frame = semantic_id("frame") if o.kind != "portal" else semantic_id("wall")
    cA, cB = c - t / 2, c + t / 2

    def P(along: float, across: float, z: float) -> tuple[float, float, float]:
        return (across, along, z) if axis == "x" else (along, across, z)

    b.begin(f"opening{o.id}_frame", "frame", "frame" if o.kind != "portal" else "wall")
    # reveals: the faces of the hole through the wall, facing into the hole
    v, f = quad(P(a0, cA, s0), P(a0, cB, s0), P(a0, cB, s1), P(a0, cA, s1))  # start jamb
    b.add(v, f if axis == "y" else f[:, ::-1], frame_mat, sem_frame, True)
    v, f = quad(P(a1, cA, s0), P(a1, cA, s1), P(a1, cB, s1), P(a1, cB, s0))  # end jamb
    b.add(v, f if axis == "y" else f[:, ::-1], frame_mat, sem_frame, True)
    if o.top < rooms[o.rooms[0]].height - 1e-6:  # a full-height (open-plan) portal has no head
        v, f = quad(P(a0, cA, s1), P(a0, cB, s1), P(a1, cB, s1), P(a1, cA, s1))  # head
        b.add(v, f if axis == "x" else f[:, ::-1], frame_mat, sem_frame, True)
    if o.kind == "window":
        v, f = quad(P(a0, cA, s0), P(a1, cA, s0), P(a1, cB, s0), P(a0, cB, s0))  # sill of the hole
        b.add(v, f if axis == "x" else f[:, ::-1], frame_mat, sem_frame, True)
    else:
        v, f = _wall_box(axis, a0, a1, cA, cB, s0, s0 + THRESHOLD_HEIGHT)
        b.add(v, f, frame_mat, sem_frame, True)
    if o.kind == "door":  # casings on both faces
        for face, sgn in ((cA, -1), (cB, 1)):
            out = face + sgn * CASING_DEPTH
            for v, f in (_wall_box(axis, a0 - CASING_WIDTH, a0, face, out, s0, s1 + CASING_WIDTH),
                         _wall_box(axis, a1, a1 + CASING_WIDTH, face, out, s0, s1 + CASING_WIDTH),
                         _wall_box(axis, a0, a1, face, out, s1, s1 + CASING_WIDTH)):
                b.add(v, f, frame_mat, sem_frame, True)
    if o.kind == "window":
        fw, fd = WINDOW_FRAME, WINDOW_FRAME_DEPTH
        bars = [(a0, a1, s0, s0 + fw), (a0, a1, s1 - fw, s1), (a0, a0 + fw, s0 + fw, s1 - fw),
                (a1 - fw, a1, s0 + fw, s1 - fw)]
        panes_u = [(a0 + fw, a1 - fw)]
        if a1 - a0 > 1.2:  # a mullion
            mid = (a0 + a1) / 2
            bars.append((mid - fw / 2, mid + fw / 2, s0 + fw, s1 - fw))
            panes_u = [(a0 + fw, mid - fw / 2), (mid + fw / 2, a1 - fw)]
        for u0, u1, z0, z1 in bars:
            v, f = _wall_box(axis, u0, u1, c - fd / 2, c + fd / 2, z0, z1)
            b.add(v, f, frame_mat, sem_frame, True)
        # interior sill board on the room side
        side = o.side_of(rooms[o.rooms[0]])
        face = c + side * t / 2
        v, f = _wall_box(axis, a0 - 0.05, a1 + 0.05, c + side * fd / 2, face + side * 0.04, s0 - 0.005, s0 + 0.02)
        b.add(v, f, frame_mat, sem_frame, True)
        b.end()
        b.begin(f"opening{o.id}_glass", "glass", "window")
        for u0, u1 in panes_u:
            v, f = _wall_box(axis, u0, u1, c - GLASS_THICKNESS / 2, c + GLASS_THICKNESS / 2, s0 + fw, s1 - fw)
            b.add(v, f, m["glass"], semantic_id("window"), False)
        b.end()
        return
    b.end()
    if o.kind == "door" and o.leaf:
        b.begin(f"opening{o.id}_leaf", "door_leaf", "door")
        v, f = door_leaf_mesh(o, t, fz)
        b.add(v, f, m["leaf"], semantic_id("door"), True)
        b.end()


def door_leaf_mesh(o: Opening | dict, t: float, floor_z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The door leaf of opening ``o`` (an Opening or its spec record; wall thickness ``t`` and floor
    height in metres) as a box rotated ``open_deg`` about its hinge: (vertices (8, 3) world, faces)."""
    if isinstance(o, Opening):
        axis, coord, lo, hi, top, leaf, rooms = o.axis, o.coord, o.lo, o.hi, o.top, o.leaf, o.rooms
    else:  # a spec record, or the part of one a leaf needs (axis, coord, from, to, top, leaf)
        axis, coord, lo, hi, top, leaf = o["axis"], o["coord"], o["from"], o["to"], o["top"], Leaf.from_dict(o["leaf"])
        rooms = tuple(o.get("rooms", (0, 0)))
    # a closed front door fills its frame: nothing is seen (and no ray escapes) past it
    gap = 0.0 if -1 in rooms and leaf.open_deg == 0.0 else 0.005
    a0, a1 = lo + gap, hi - gap
    w = a1 - a0
    s = int(leaf.swing)
    across = coord + s * t / 2  # the leaf closes flush with the wall face on the swing side
    if leaf.hinge == "start":
        hinge, L = np.array([a0, across]), np.array([1.0, 0.0])
    else:
        hinge, L = np.array([a1, across]), np.array([-1.0, 0.0])
    N = np.array([0.0, float(s)])
    th = math.radians(leaf.open_deg)
    Lr = math.cos(th) * L + math.sin(th) * N
    T = -N
    # rotate T in the same sense as L -> Lr (the rotation that takes L to N by +90 degrees)
    cross = L[0] * N[1] - L[1] * N[0]
    rot = np.array([[math.cos(th), -cross * math.sin(th)], [cross * math.sin(th), math.cos(th)]])
    Tr = rot @ T
    corners2 = [hinge, hinge + w * Lr, hinge + w * Lr + LEAF_THICKNESS * Tr, hinge + LEAF_THICKNESS * Tr]
    z0, z1 = floor_z + THRESHOLD_HEIGHT + gap, floor_z + top - gap
    pts = []
    for z in (z0, z1):
        for q in corners2:
            along, acr = float(q[0]), float(q[1])
            pts.append((acr, along, z) if axis == "x" else (along, acr, z))
    v = np.array(pts, dtype=np.float64)
    f = _BOX_FACES.copy()
    # make the winding outward whatever the handedness of (L, T)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    centre = v.mean(axis=0)
    flip = np.einsum("ij,ij->i", n, tri.mean(axis=1) - centre) < 0
    f[flip] = f[flip][:, ::-1]
    return v, f


# ------------------------------------------------------------------------------------------------
# furniture
# ------------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=512)
def _parts_cached(registry_id: int, category: str, key: str) -> tuple:
    t = _REGISTRIES[registry_id][category]
    parts = t.build(json.loads(key))
    return tuple((p.slot, bool(p.solid), bool(p.emitter), np.asarray(p.mesh.vertices, dtype=np.float64).copy(),
                  np.asarray(p.mesh.faces, dtype=np.int64).copy(), p.semantic) for p in parts)


_REGISTRIES: dict[int, dict] = {}


def furniture_parts(registry: dict, category: str, params: dict) -> tuple:
    """The built parts of one furniture object as (slot, solid, emitter, vertices, faces, semantic) tuples
    (object-local), cached per (category, params): placement and meshing build each piece once."""
    _REGISTRIES[id(registry)] = registry
    return _parts_cached(id(registry), category, json.dumps(params, sort_keys=True, separators=(",", ":")))


def furniture_size(registry: dict, category: str, params: dict) -> tuple[float, float, float]:
    """Size (sx, sy, sz) of the box centred on the local origin in x, y (z from 0) that bounds every
    part of the object: the footprint placement checks, measured on the built parts (a category's own
    ``footprint`` is used only as a lower bound). A catalog piece's params carry its size."""
    if "asset" in params:
        from .asset_furniture import catalog_size

        return catalog_size(params)
    parts = furniture_parts(registry, category, params)
    v = np.vstack([p[3] for p in parts])
    sx = 2.0 * float(np.abs(v[:, 0]).max())
    sy = 2.0 * float(np.abs(v[:, 1]).max())
    sz = float(v[:, 2].max())
    fx, fy, fz = registry[category].footprint(params)
    return (max(sx, float(fx)), max(sy, float(fy)), max(sz, float(fz)))


def _build_object(b: _Builder, ob: SceneObject, registry: dict, solid_family) -> None:
    t = registry[ob.category]
    parts = furniture_parts(registry, ob.category, ob.params)
    R = _rot_z(ob.yaw_deg)
    pos = np.asarray(ob.position, dtype=np.float64)
    sem = semantic_id(t.semantic) if t.semantic else semantic_id("otherfurniture")
    b.begin(f"obj{ob.id}_{ob.category}", ob.category, t.semantic or "otherfurniture")
    for slot, part_solid, emitter, local, faces, part_sem in parts:
        world = local @ R.T + pos
        mat = int(ob.materials[slot])
        solid = part_solid and not emitter and solid_family(mat)
        b.add(world, faces, mat, semantic_id(part_sem) if part_sem else sem, solid, uv_vertices=local)
    b.end()


def _build_catalog_object(b: _Builder, ob: SceneObject, library, registry: dict, solid_family) -> None:
    """A catalog piece: its model's groups scaled, turned by the yaw and moved to the position, with
    the model's UVs and one spec material per group."""
    from .asset_furniture import catalog_semantic, load_verified_mesh

    model = load_verified_mesh(library, ob.asset, ob.asset_sha256)
    R = _rot_z(ob.yaw_deg)
    pos = np.asarray(ob.position, dtype=np.float64)
    scale = np.asarray(ob.scale, dtype=np.float64)
    semantic = catalog_semantic(ob.category, registry)
    sem = semantic_id(semantic)
    b.begin(f"obj{ob.id}_{ob.category}", ob.category, semantic, asset=ob.asset)
    for i, g in enumerate(model.groups):
        world = (g.vertices.astype(np.float64) * scale) @ R.T + pos
        uv = g.uvs[g.faces] if g.uvs is not None else np.zeros((len(g.faces), 3, 2), np.float32)
        mat = int(ob.materials[f"g{i:03d}"])
        b.add(world, g.faces, mat, sem, solid_family(mat), uv=uv)
    b.end()


def _scene_library(spec: SceneSpec, library):
    """The asset library a spec's catalog objects come from: ``library`` when given, else the one its
    config names (IntegrityError naming the first catalog object when there is none)."""
    catalog_objects = [ob for ob in spec.objects if ob.is_catalog]
    if not catalog_objects or library is not None:
        return library
    from .asset_furniture import resolve_library

    library = resolve_library(spec.config.get("assets", "auto"))
    if library is None:
        ob = catalog_objects[0]
        raise IntegrityError(f"object {ob.id} ({ob.category}) is catalog asset {ob.asset!r}, but no "
                             "asset library is installed (lenscope assets fetch)")
    return library


def build_meshes(spec: SceneSpec, *, registry: dict | None = None, library=None) -> SceneMesh:
    """All triangles of ``spec``: architecture first, then furniture.

    ``library`` is the AssetLibrary of the spec's catalog objects (default: the one its config names);
    each model's ``mesh.npz`` must hash to the object's ``asset_sha256``.
    """
    if registry is None:
        from .furniture import REGISTRY as registry  # noqa: N811
    from .materials import is_solid_material

    plan = spec.plan()
    objects = spec.objects
    library = _scene_library(spec, library)
    materials = spec.materials

    def solid_family(mid: int) -> bool:
        return is_solid_material(materials[mid])  # glass, emitters, see-through catalog materials: False

    b = _Builder()
    for room in plan.rooms:
        _build_room(b, plan, room)
    for o in plan.openings:
        _build_opening(b, plan, o)
    for ob in objects:
        if ob.is_catalog:
            _build_catalog_object(b, ob, library, registry, solid_family)
        else:
            _build_object(b, ob, registry, solid_family)
    return b.mesh()
