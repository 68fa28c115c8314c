"""Plan footprints of furniture pieces and the test whether one fits in a room.

World frame, metres, yaw in degrees about +Z (an object's local +Y is its front). A candidate is
checked as its plan polygon (the oriented footprint box of a procedural piece, the convex footprint
hull of a catalog model) and height range against the room's interior, its keep-outs and every placed
object whose height range overlaps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from shapely import affinity
from shapely.geometry import Polygon, box

from .records import Opening, Room, SceneObject

FLAT = 0.03  #: objects lower than this (rugs) may lie on walkable paths
GAP = 0.02  #: minimum free gap between neighbouring pieces, metres


@dataclass
class Placed:
    """A placed object and its world footprint."""

    obj: SceneObject  #: the object record (id, category, room, position, yaw_deg, params, parent)
    poly: Polygon  #: oriented footprint box, world XY
    z0: float  #: bottom, world metres
    z1: float  #: top, world metres
    size: tuple[float, float, float]  #: footprint (sx, sy, sz)
    grown: Polygon | None = None  #: ``poly`` grown by the neighbour gap (cached)

    def grown_poly(self) -> Polygon:
        if self.grown is None:
            self.grown = self.poly.buffer(GAP, join_style="mitre")
        return self.grown


@dataclass
class RoomState:
    """What is known about one room while it is being furnished."""

    room: Room  #: the room being furnished
    inner: Polygon  #: where floor pieces may stand (interior minus skirting and wall gap)
    hung: Polygon  #: where wall-hung pieces may be (interior minus wall gap)
    keepout: list  #: (polygon, z0, z1, kind) zones no piece may enter ("door", "path", "window")
    windows: list[Opening]  #: window openings of this room
    placed: list = field(default_factory=list)


def footprint_polygon(center_xy, size_xy, yaw_deg: float) -> Polygon:
    """Oriented footprint rectangle of an object (size in its local x, y) in world XY."""
    sx, sy = size_xy
    p = box(-sx / 2, -sy / 2, sx / 2, sy / 2)
    p = affinity.rotate(p, yaw_deg, origin=(0, 0), use_radians=False)
    return affinity.translate(p, float(center_xy[0]), float(center_xy[1]))


def local_to_world_xy(center_xy, yaw_deg: float, local_xy) -> tuple[float, float]:
    """A point in an object's local XY -> world XY."""
    th = math.radians(yaw_deg)
    c, s = math.cos(th), math.sin(th)
    x, y = local_xy
    return (center_xy[0] + c * x - s * y, center_xy[1] + s * x + c * y)


def front_dir(yaw_deg: float) -> tuple[float, float]:
    """World direction of an object's local +Y (its front)."""
    th = math.radians(yaw_deg)
    return (-math.sin(th), math.cos(th))


def wall_yaw(axis: str, inward: int) -> float:
    """Yaw that turns an object's front away from a wall into the room."""
    if axis == "y":
        return 0.0 if inward > 0 else 180.0
    return 270.0 if inward > 0 else 90.0


def norm_yaw(y: float) -> float:
    y = float(y) % 360.0
    return 0.0 if abs(y - 360.0) < 1e-9 else y


def fits(state: RoomState, poly: Polygon, z0: float, z1: float, *, region: Polygon, parent: int | None = None,
          flat: bool = False, ignore_windows: bool = False) -> bool:
    """Whether a piece of plan polygon ``poly`` (world XY) spanning heights ``z0``-``z1`` (world metres)
    lies in ``region`` under the ceiling, clear of the keep-outs (paths excepted when ``flat``, windows
    when ``ignore_windows``) and of every placed piece but ``parent`` (by the neighbour gap)."""
    if z1 > state.room.floor_z + state.room.height - 0.02:
        return False
    if not region.buffer(1e-9).contains(poly):
        return False
    for zone, kz0, kz1, kind in state.keepout:
        if (flat and kind == "path") or (ignore_windows and kind == "window"):
            continue
        if z0 < kz1 and z1 > kz0 and zone.intersects(poly) and zone.intersection(poly).area > 1e-9:
            return False
    for p in state.placed:
        if parent is not None and p.obj.id == parent:
            continue
        if z0 < p.z1 + 1e-9 and z1 > p.z0 - 1e-9 and p.grown_poly().intersects(poly) \
                and p.grown_poly().intersection(poly).area > 1e-12:
            return False
    return True
