"""Panorama poses in the free space of a scene: where the optical centres go, and their orientation.

A pose is a camera-to-world 4x4 matrix (OpenCV camera axes, world frame of the scene, metres;
docs/conventions.md). Every pose is gravity-aligned: its rotation is a yaw about world +Z applied to
the horizontal OpenCV camera ``R0 = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]`` (looking along world +X).

Placement is rejection sampling, all of it deterministic for a given ``rng``:

1. draw a room with probability proportional to its floor area, a point uniformly in its polygon
   shrunk by the clearance (drawn in the bounding box, points outside the polygon rejected), a height above its floor uniformly in ``heights``, and a yaw;
2. reject the point if it lies inside the bounding box of any furniture object grown by the
   clearance (a catalog model: its convex hull in XY grown by the clearance, over the box's height),
   so cameras are never inside or under furniture, or if the **exact** distance from the
   point to the nearest triangle of the scene mesh (all surfaces, glass included) is below the
   clearance; the distance is exact: triangles whose bounding box comes within the clearance are
   gathered and measured with ``trimesh.triangles.closest_point``;
3. reject it if it is closer than ``min_spacing`` to an accepted optical centre.

The number of poses is ``round(per_m2 * free floor area)`` clipped to ``[min_count, max_count]``;
free floor area is the rooms' area minus the footprints (boxes; catalog models: hulls) of furniture
standing on the floor.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
import trimesh

from lenscope.errors import UserError
from lenscope.scene_records import PoseRecord

if TYPE_CHECKING:
    from .spec import SceneSpec

#: the horizontal OpenCV camera looking along world +X (camera x = -Y, y = -Z, z = +X)
R_HORIZONTAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class PoseConfig:
    """How many panorama poses a scene gets and where they may go."""

    per_m2: float = 1.5  #: poses per square metre of free floor area (dense scenes average ~74, as in the paper)
    min_count: int = 4  #: fewest poses per scene (placement fails below this)
    max_count: int = 160  #: most poses per scene
    height_min: float = 1.0  #: lowest optical centre above the room's floor, metres
    height_max: float = 1.8  #: highest optical centre above the room's floor, metres
    clearance: float = 0.3  #: least distance from the optical centre to any surface, metres
    min_spacing: float = 0.5  #: least distance between two optical centres, metres
    attempts_per_pose: int = 400  #: candidate draws per requested pose before giving up
    batch: int = 256  #: candidates drawn per batch (does not change the result's distribution)

    def __post_init__(self) -> None:
        if self.per_m2 <= 0:
            raise ValueError(f"per_m2: must be positive, got {self.per_m2}")
        if not 1 <= self.min_count <= self.max_count:
            raise ValueError(f"min_count/max_count: need 1 <= min <= max, got {self.min_count}, {self.max_count}")
        if not 0 <= self.height_min <= self.height_max:
            raise ValueError(f"height_min/height_max: need 0 <= min <= max, got {self.height_min}, {self.height_max}")
        if self.clearance < 0 or self.min_spacing < 0:
            raise ValueError("clearance and min_spacing: must be non-negative")
        if self.attempts_per_pose < 1 or self.batch < 1:
            raise ValueError("attempts_per_pose and batch: must be at least 1")

    def to_dict(self) -> dict:
        """JSON-safe record."""
        return asdict(self)


#: pose counts per render preset: the tiny test preset and the CPU preview keep few poses
PRESET_POSES: dict[str, PoseConfig] = {
    "test": PoseConfig(min_count=2, max_count=3),
    "preview": PoseConfig(min_count=4, max_count=8),
    "final": PoseConfig(),
    "gen1": PoseConfig(min_count=4, max_count=8),  # the paper's first-generation packs: eight poses a room
}


def pose_config_for(preset_name: str) -> PoseConfig:
    """The default pose configuration of a render preset (``final`` for unknown names)."""
    return PRESET_POSES.get(preset_name.removesuffix("-plain"), PoseConfig())


def yaw_rotation(yaw: float) -> np.ndarray:
    """Camera-to-world rotation of a gravity-aligned camera with yaw ``yaw`` (radians) about world +Z."""
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return rz @ R_HORIZONTAL


def _furniture_boxes(mesh: Any) -> np.ndarray:
    """(M, 2, 3) world bounding boxes (min, max) of the furniture objects ("obj<id>_..." rows)."""
    objects = mesh.objects if not isinstance(mesh.objects, str) else json.loads(mesh.objects)
    boxes = []
    faces = np.asarray(mesh.faces)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    for o in objects:
        if not str(o["name"]).startswith("obj") or o["face_count"] == 0:
            continue
        f = faces[o["face_start"] : o["face_start"] + o["face_count"]]
        v = vertices[f.reshape(-1)]
        boxes.append((v.min(axis=0), v.max(axis=0)))
    return np.array(boxes, dtype=np.float64).reshape(-1, 2, 3)


def _catalog_hulls(mesh: Any) -> dict[int, np.ndarray]:
    """Row (in :func:`_furniture_boxes` order) -> the (K, 2) convex hull in XY of each catalog model
    (mesh rows with an ``asset``), whose real outline replaces its bounding box for placement."""
    from scipy.spatial import ConvexHull

    objects = mesh.objects if not isinstance(mesh.objects, str) else json.loads(mesh.objects)
    faces = np.asarray(mesh.faces)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    out, row = {}, 0
    for o in objects:
        if not str(o["name"]).startswith("obj") or o["face_count"] == 0:
            continue
        if o.get("asset"):
            xy = vertices[faces[o["face_start"] : o["face_start"] + o["face_count"]].reshape(-1), :2]
            try:
                out[row] = xy[ConvexHull(xy).vertices]
            except Exception:  # a degenerate (flat in XY) model keeps its box
                pass
        row += 1
    return out


def _standing(boxes: np.ndarray, floor_z: float) -> np.ndarray:
    """(M,) True for boxes that stand on the floor (rugs, thinner than 5 cm, do not count)."""
    return (boxes[:, 0, 2] < floor_z + 0.05) & (boxes[:, 1, 2] - boxes[:, 0, 2] > 0.05)


def free_floor_area(spec: SceneSpec, mesh: Any) -> float:
    """Floor area of all rooms minus the footprints of furniture standing on a floor, m^2."""
    rooms = spec.rooms
    area = sum(r.area for r in rooms)
    floor_z = min(r.floor_z for r in rooms) if rooms else 0.0
    boxes = _furniture_boxes(mesh)
    hulls = _catalog_hulls(mesh)
    for j in np.flatnonzero(_standing(boxes, floor_z)):
        lo, hi = boxes[j]
        area -= shapely.Polygon(hulls[j]).area if j in hulls else float((hi[0] - lo[0]) * (hi[1] - lo[1]))
    return max(float(area), 0.0)


def pose_count(spec: SceneSpec, mesh: Any, config: PoseConfig) -> int:
    """How many poses the scene gets under ``config``."""
    n = int(round(config.per_m2 * free_floor_area(spec, mesh)))
    return int(np.clip(n, config.min_count, config.max_count))


class Clearance:
    """Exact distance from points to the nearest triangle of a mesh, below a cut-off."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        self.triangles = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
        self.lo = self.triangles.min(axis=1)
        self.hi = self.triangles.max(axis=1)

    def nearest(self, point: np.ndarray, cutoff: float) -> float:
        """Distance from ``point`` (3,) to the mesh, or ``inf`` when no triangle is within ``cutoff``."""
        near = np.all((self.lo - cutoff <= point) & (point <= self.hi + cutoff), axis=1)
        if not near.any():
            return float("inf")
        tris = self.triangles[near]
        closest = trimesh.triangles.closest_point(tris, np.repeat(point[None], len(tris), axis=0))
        return float(np.min(np.linalg.norm(closest - point, axis=1)))


def place_poses(spec: SceneSpec, mesh: Any, config: PoseConfig, rng: np.random.Generator) -> np.ndarray:
    """Place panorama poses in the free space of a scene.

    Args:
        spec: the SceneSpec (its rooms: rect, floor_z, height, world metres).
        mesh: the SceneMesh (vertices, faces, objects) of the same spec.
        config: counts, heights, clearance and spacing.
        rng: the only source of randomness (same state, same poses bit for bit).

    Returns:
        (K, 4, 4) float64 camera-to-world matrices, OpenCV camera axes, world frame.

    Raises:
        UserError: fewer than ``config.min_count`` poses fit in the scene's free space.
    """
    rooms = spec.rooms
    if not rooms:
        raise UserError("poses: the scene has no rooms")
    want = pose_count(spec, mesh, config)
    rects = np.array([r.rect for r in rooms], dtype=np.float64)
    floors = np.array([r.floor_z for r in rooms], dtype=np.float64)
    ceilings = floors + np.array([r.height for r in rooms], dtype=np.float64)
    area = np.array([r.area for r in rooms], dtype=np.float64)
    prob = area / area.sum()
    # where optical centres may go in each non-rectangular room: its polygon shrunk by the clearance
    shrunk = {k: shapely.Polygon(r.polygon).buffer(-config.clearance, join_style="mitre")
              for k, r in enumerate(rooms) if not r.is_rectangle}
    boxes = _furniture_boxes(mesh).copy()
    # A panorama is taken from a tripod on free floor: nothing stands above a piece that stands on
    # the floor (a table, a bed), so those boxes reach up to the ceiling. Rugs (thinner than 5 cm)
    # and wall-hung or ceiling pieces keep their own extent.
    boxes[_standing(boxes, floors.min()), 1, 2] = np.inf
    clearance = Clearance(mesh.vertices, mesh.faces)
    c = config.clearance
    hulls = {j: shapely.Polygon(h).buffer(c) for j, h in _catalog_hulls(mesh).items()}

    centres: list[np.ndarray] = []
    yaws: list[float] = []
    drawn = 0
    budget = config.attempts_per_pose * want
    while len(centres) < want and drawn < budget:
        n = config.batch
        drawn += n
        room = rng.choice(len(rooms), size=n, p=prob)
        u = rng.random((n, 3))
        yaw = rng.random(n) * 2.0 * np.pi
        lo = rects[room, :2] + c
        hi = rects[room, 2:] - c
        xy = lo + u[:, :2] * (hi - lo)
        z = floors[room] + config.height_min + u[:, 2] * (config.height_max - config.height_min)
        ok = np.all(hi > lo, axis=1) & (z <= ceilings[room] - c)
        for k, region in shrunk.items():
            m = room == k
            if m.any():
                ok[m] &= shapely.contains_xy(region, xy[m, 0], xy[m, 1])
        pts = np.column_stack([xy, z])
        if len(boxes):
            inside = np.all((pts[:, None, :] >= boxes[None, :, 0] - c) & (pts[:, None, :] <= boxes[None, :, 1] + c), axis=2)
            for j, outline in hulls.items():  # catalog models: their hull grown by the clearance, not the box
                inside[:, j] &= shapely.contains_xy(outline, pts[:, 0], pts[:, 1])
            ok &= ~inside.any(axis=1)
        for i in np.flatnonzero(ok):
            if len(centres) >= want:
                break
            p = pts[i]
            if centres and np.min(np.linalg.norm(np.asarray(centres) - p, axis=1)) < config.min_spacing:
                continue
            if clearance.nearest(p, c) < c:
                continue
            centres.append(p)
            yaws.append(float(yaw[i]))
    if len(centres) < config.min_count:
        raise UserError(
            f"poses: only {len(centres)} of at least {config.min_count} poses fit in the free space "
            f"(clearance {c} m, spacing {config.min_spacing} m)"
        )
    out = np.zeros((len(centres), 4, 4), dtype=np.float64)
    for k, (p, y) in enumerate(zip(centres, yaws)):
        out[k, :3, :3] = yaw_rotation(y)
        out[k, :3, 3] = p
        out[k, 3, 3] = 1.0
    return out


def pose_rooms(spec: SceneSpec, c2w: np.ndarray) -> list[int]:
    """The id of the room whose polygon holds each pose's optical centre (-1 if none)."""
    rooms = spec.rooms
    out = []
    for t in np.asarray(c2w)[:, :3, 3]:
        rid = -1
        for r in rooms:
            x0, y0, x1, y1 = r.rect
            if x0 <= t[0] <= x1 and y0 <= t[1] <= y1 and r.floor_z <= t[2] <= r.floor_z + r.height \
                    and (r.is_rectangle or r.contains(float(t[0]), float(t[1]))):
                rid = int(r.id)
                break
        out.append(rid)
    return out


def pose_records(spec: SceneSpec, c2w: np.ndarray) -> list[PoseRecord]:
    """The poses.json records of ``c2w`` (K, 4, 4): index, room (:func:`pose_rooms`) and matrix."""
    rooms = pose_rooms(spec, c2w)
    return [PoseRecord(k, rooms[k], np.asarray(m, dtype=np.float64)) for k, m in enumerate(c2w)]
