"""Furniture placement: the rules a person furnishing a room would follow.

World frame, metres, yaw in degrees about +Z (an object's local +Y is its front). Per room:

1. keep-out zones: a clearance box in front of every door and portal on both sides (deep enough for
   the door leaf's swing), L-shaped walkable paths (``path_width``) joining the room's doors, and the
   space in front of windows between sill and top;
2. the room type's essential pieces first (bed, toilet, desk, ...), each followed by its group
   (nightstands beside a bed, chairs around a table, a chair at a desk, a coffee table before a sofa);
3. more floor pieces drawn from the room's categories until the density preset's floor fill is met:
   "wall" pieces stand with their back to a wall facing the room, "corner" pieces in a corner,
   "free" pieces in the open floor;
4. wall-hung pieces (pictures, TV, cabinets, curtains at windows), ceiling pieces, and small objects
   on the furniture's surfaces (books, plants, lamps).

Every candidate is checked as its plan polygon (the oriented footprint box of a procedural piece,
which bounds its parts; the convex footprint hull of a catalog model) against the room's interior,
the keep-outs and every placed object whose height range overlaps, so objects never interpenetrate;
an on-surface object may touch its parent only.

With an asset library (``lenscope.generator.asset_furniture``) each room also gets an AssetPicker on a
stream of its own: wherever a piece of a category with catalog models is drawn, the picker may
replace it by a catalog model (with probability ``SceneConfig.asset_share``); without one, every
draw is the procedural one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from shapely import affinity
from shapely.geometry import LineString, Polygon, box

from lenscope.errors import UserError

from .asset_furniture import is_catalog, world_hull
from .config import SceneConfig
from .layout import opening_side, room_walls
from .meshes import furniture_size
from .polygons import subtract_intervals
from .records import Building, FloorPlan, Opening, Room, SceneObject, Wall
from .room_geometry import path_line as _path_line
from .room_geometry import shrink as _shrink

TRIES = 24  #: position draws per piece before giving up on it
FLAT = 0.03  #: objects lower than this (rugs) may lie on walkable paths
GAP = 0.02  #: minimum free gap between neighbouring pieces, metres
SINGLE_DOOR_STRETCH = 1.2  #: longest free stretch kept in front of a polygon room's only door, metres

#: Essential pieces per room type (the first existing name of each alternative list), in order.
ESSENTIALS: dict[str, list[tuple[str, ...]]] = {
    "living_room": [("sofa",), ("coffee_table",), ("tv_stand", "tv_cabinet"), ("armchair",), ("bookshelf", "shelf")],
    "kitchen": [("kitchen_counter", "counter"), ("fridge", "refrigerator"), ("dining_table",), ("sideboard",)],
    "bedroom": [("bed",), ("wardrobe",), ("dresser",)],
    "bathroom": [("bathtub", "shower"), ("toilet",), ("sink", "washbasin", "vanity"), ("towel_rail",)],
    "office": [("office_desk", "desk"), ("bookshelf", "shelf"), ("office_cabinet", "filing_cabinet", "cabinet"),
               ("armchair",)],
    "corridor": [("shoe_cabinet", "sideboard", "cabinet"), ("coat_rack",), ("wardrobe",), ("bookshelf", "office_cabinet"),
                 ("plant",), ("whiteboard", "picture_frame")],
    "meeting_room": [("meeting_table",), ("whiteboard",), ("sideboard", "cabinet"), ("office_cabinet",)],
    "open_office": [("desk",), ("office_cabinet",), ("whiteboard",), ("bookshelf",), ("plant",)],
    "lobby": [("reception_desk",), ("sofa",), ("armchair",), ("coffee_table",), ("plant",), ("office_cabinet",),
              ("sideboard",)],
    "wc": [("toilet",), ("sink", "washbasin"), ("towel_rail",)],
}
#: categories of homes only: an office floor's rooms never draw them
HOME_ONLY = frozenset({"shoe_cabinet"})
#: the essentials of an office floor's rooms, where they differ from a home's
OFFICE_ESSENTIALS: dict[str, list[tuple[str, ...]]] = {
    "corridor": [("office_cabinet", "sideboard"), ("locker",), ("bookshelf",), ("plant",),
                 ("whiteboard", "picture_frame")],
}

#: Companion pieces placed with an anchor: anchor -> [(companion alternatives, arrangement)].
GROUPS: dict[str, list[tuple[tuple[str, ...], str]]] = {
    "bed": [(("nightstand",), "beside")],
    "dining_table": [(("dining_chair", "chair"), "around")],
    "meeting_table": [(("office_chair", "chair"), "around")],
    "desk": [(("office_chair", "chair"), "front")],
    "office_desk": [(("office_chair", "chair"), "front")],
    "reception_desk": [(("office_chair", "chair"), "front")],
    "sofa": [(("coffee_table",), "front"), (("tv",), "facing")],
}


#: Categories that may stand in front of a window (kitchen windows sit above the worktop).
UNDER_WINDOWS = frozenset({"kitchen_counter"})

#: On-surface categories that keep their host's orientation (a TV faces the room like its stand).
FRONT_FACING = frozenset({"tv"})
#: Pieces a screen may stand on.
SCREEN_HOSTS = frozenset({"tv_stand", "sideboard", "office_cabinet"})

#: Categories a room may hold more than one of (beyond groups); others appear at most once.
MULTIPLE = frozenset({"chair", "stool", "plant", "bookshelf", "office_cabinet", "floor_lamp", "armchair",
                      "sideboard", "wall_shelf", "picture_frame", "vase", "book_stack", "rug", "desk", "wardrobe", "locker"})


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


# ------------------------------------------------------------------------------------------------
# geometry helpers
# ------------------------------------------------------------------------------------------------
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


def _norm_yaw(y: float) -> float:
    y = float(y) % 360.0
    return 0.0 if abs(y - 360.0) < 1e-9 else y


# ------------------------------------------------------------------------------------------------
# room state
# ------------------------------------------------------------------------------------------------
def room_state(room: Room, openings: list[Opening], building: Building, config: SceneConfig,
               rng: np.random.Generator) -> RoomState:
    """Interior polygons and keep-out zones of ``room`` (world XY, metres; zone heights above the floor)."""
    x0, y0, x1, y1 = room.rect
    inset = building.skirting_depth + config.wall_gap
    interior = Polygon(room.polygon)
    inner = _shrink(interior, inset)
    hung = _shrink(interior, config.wall_gap)
    t = building.wall_thickness
    keepout = []
    for st in room.structures:  # columns (floor to ceiling) and beams (under the ceiling)
        bx0, by0, bz0, bx1, by1, _bz1 = st["box"]
        keepout.append((box(bx0, by0, bx1, by1).intersection(interior), bz0 - room.floor_z - 0.02, 99.0,
                        "structure"))
    doors = []
    windows = []
    for o in openings:
        if room.id not in o.rooms:
            continue
        side = opening_side(o, room)
        face = o.coord + side * t / 2  # the wall face on this room's side
        if o.kind == "window":
            depth = 0.35
            zone = _zone(o.axis, face, side, o.lo - 0.05, o.hi + 0.05, depth)
            keepout.append((zone.intersection(interior), o.sill - 0.05, o.top + 0.1, "window"))
            windows.append(o)
            continue
        depth = config.door_clearance
        leaf = o.leaf
        pad0 = pad1 = 0.1
        if leaf and leaf.swing == side:
            w = o.hi - o.lo
            depth = max(depth, w + 0.1)
            # a leaf opened past 90 degrees reaches behind its hinge
            back = max(0.0, -w * math.cos(math.radians(leaf.open_deg))) + 0.1
            if leaf.hinge == "start":
                pad0 = max(pad0, back)
            else:
                pad1 = max(pad1, back)
        zone = _zone(o.axis, face, side, o.lo - pad0, o.hi + pad1, depth)
        keepout.append((zone.intersection(interior), -1.0, 99.0, "door"))
        mid = (o.lo + o.hi) / 2
        inside = face + side * min(depth, 0.5)
        doors.append((o.axis, mid, inside))
    # walkable paths: join every door to the first one with an L-shaped corridor (a corridor: one
    # spine down its middle and a straight stub to each door, so the walls between doors stay free)
    half = config.path_width / 2
    spine = room.type == "corridor" and room.is_rectangle and len(doors) > 1
    if spine:
        keepout += _spine_paths(room, doors, interior, half)
    for k in range(1, len(doors) if not spine else 0):
        a, b = _door_point(doors[0]), _door_point(doors[k])
        line = _path_line(a, b, rng.uniform() < 0.5, interior, half)
        zone = line.buffer(half, cap_style="square", join_style="mitre").intersection(interior)
        keepout.append((zone, -1.0, 99.0, "path"))
    if len(doors) == 1:  # a single door: keep a stretch of floor in front of it free as well
        a = _door_point(doors[0])
        cx, cy = interior.representative_point().coords[0] if not room.is_rectangle else ((x0 + x1) / 2, (y0 + y1) / 2)
        line = LineString([a, (cx, a[1]) if doors[0][0] == "y" else (a[0], cy)])
        if not room.is_rectangle and line.length > SINGLE_DOOR_STRETCH:
            # in an L or U the point inside may lie a whole wing away: keep the stretch a stretch
            line = LineString([a, line.interpolate(SINGLE_DOOR_STRETCH)])
        if line.length > 1e-6:
            zone = line.buffer(half, cap_style="square").intersection(interior)
            keepout.append((zone, -1.0, 99.0, "path"))
    return RoomState(room=room, inner=inner, hung=hung, keepout=keepout, windows=windows)


def _spine_paths(room: Room, doors: list, interior: Polygon, half: float) -> list:
    """Keep-out paths of a rectangular corridor: its centre line between the outermost doors and a
    straight stub from each door's point in front of it to that line (world XY, metres)."""
    x0, y0, x1, y1 = room.rect
    long_x = (x1 - x0) >= (y1 - y0)
    mid = (y0 + y1) / 2 if long_x else (x0 + x1) / 2
    pts = [_door_point(d) for d in doors]
    along = [p[0] if long_x else p[1] for p in pts]
    lo, hi = min(along), max(along)
    lines = [LineString([(lo, mid), (hi, mid)] if long_x else [(mid, lo), (mid, hi)])] if hi - lo > 1e-6 else []
    for p in pts:
        foot = (p[0], mid) if long_x else (mid, p[1])
        if abs((p[1] if long_x else p[0]) - mid) > 1e-6:
            lines.append(LineString([p, foot]))
    return [(ln.buffer(half, cap_style="square", join_style="mitre").intersection(interior), -1.0, 99.0, "path")
            for ln in lines]


def _zone(axis: str, face: float, side: int, lo: float, hi: float, depth: float) -> Polygon:
    a, b = sorted((face, face + side * depth))
    return box(a, lo, b, hi) if axis == "x" else box(lo, a, hi, b)


def _door_point(door) -> tuple[float, float]:
    axis, mid, inside = door
    return (inside, mid) if axis == "x" else (mid, inside)


def _fits(state: RoomState, poly: Polygon, z0: float, z1: float, *, region: Polygon, parent: int | None = None,
          flat: bool = False, ignore_windows: bool = False) -> bool:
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


# ------------------------------------------------------------------------------------------------
# placing single pieces
# ------------------------------------------------------------------------------------------------
class _Furnisher:
    def __init__(self, state: RoomState, rng: np.random.Generator, registry: dict, config: SceneConfig,
                 building: Building, next_id: int, assets=None):
        self.s, self.rng, self.reg, self.cfg, self.b = state, rng, registry, config, building
        self.assets = assets  #: AssetPicker of the room, None for procedural furniture only
        self.next_id = next_id
        self.counts: dict[str, int] = {}
        self._curtain_window: int | None = None
        self._curtain_z: float | None = None

    # -- bookkeeping --------------------------------------------------------------------------
    def _add(self, cat: str, params: dict, size, xy, z: float, yaw: float, parent: int | None = None) -> Placed:
        yaw = _norm_yaw(yaw)
        extra = self.reg[cat].record(params) if is_catalog(params) else {}
        obj = SceneObject(id=self.next_id, category=cat, room=self.s.room.id,
                          position=(float(xy[0]), float(xy[1]), float(z)), yaw_deg=yaw, params=params,
                          materials={}, parent=parent, asset=extra.get("asset"),
                          asset_sha256=extra.get("asset_sha256"), scale=extra.get("scale"))
        self.next_id += 1
        p = Placed(obj=obj, poly=self._poly(cat, params, size, xy, yaw), z0=z, z1=z + size[2], size=tuple(size))
        self.s.placed.append(p)
        self.counts[cat] = self.counts.get(cat, 0) + 1
        return p

    def _commit(self, cat, params, size, xy, z, yaw, parent, *, region, flat, ignore_windows=False) -> Placed | None:
        """Add a piece that fits with its quick size once its measured size (built parts) fits too."""
        measured = furniture_size(self.reg, cat, params)
        if any(m > q + 1e-6 for m, q in zip(measured, size)):
            poly = self._poly(cat, params, measured, xy, yaw)
            if not _fits(self.s, poly, z, z + measured[2], region=region, parent=parent, flat=flat,
                         ignore_windows=ignore_windows):
                return None
        return self._add(cat, params, measured, xy, z, yaw, parent)

    def _poly(self, cat: str, params: dict, size, xy, yaw: float) -> Polygon:
        """World plan polygon of a piece: a catalog model's footprint hull, else its oriented box."""
        if is_catalog(params):
            return Polygon(world_hull(self.reg[cat].hull(params), xy, yaw))
        return footprint_polygon(xy, size[:2], yaw)

    def _sample(self, cat: str) -> tuple[dict, tuple[float, float, float]]:
        """Params and the category's quick ``footprint`` (checked against the built parts on commit);
        a catalog model's params and size when the room's AssetPicker draws one."""
        if self.assets is not None:
            picked = self.assets.pick(cat, self.s.room)
            if picked is not None:
                return picked
        t = self.reg[cat]
        params = t.sample_params(self.rng, room_type=self.s.room.type)
        return params, tuple(float(v) for v in t.footprint(params))

    # -- single pieces by placement kind --------------------------------------------------------
    def place(self, cat: str, params=None, size=None) -> Placed | None:
        t = self.reg[cat]
        if params is None:
            params, size = self._sample(cat)
        kind = placement_of(t, params)
        if "curtain" in cat and self.s.windows and hasattr(t, "fit"):
            params, size = self._fit_curtain(cat, params)
            if params is None:
                return None
            self._curtain_window = params.pop("_window")
            self._curtain_z = float(params["mount_z"])
        for _ in range(6 if kind == "wall" else TRIES):
            cand = {"wall": self._cand_wall, "corner": self._cand_corner, "free": self._cand_free,
                    "wall_hung": self._cand_hung, "ceiling": self._cand_ceiling,
                    "on_surface": self._cand_surface}[kind](cat, params, size)
            if cand is None:
                continue
            xy, z, yaw, parent = cand
            poly = self._poly(cat, params, size, xy, yaw)
            region = self.s.hung if kind in ("wall_hung", "ceiling") else self.s.inner
            if kind == "on_surface":
                region = self.s.hung
            flat = size[2] < FLAT
            if _fits(self.s, poly, z, z + size[2], region=region, parent=parent, flat=flat,
                     ignore_windows=(cat in UNDER_WINDOWS or "curtain" in cat)):
                return self._commit(cat, params, size, xy, z, yaw, parent, region=region, flat=flat,
                                    ignore_windows=(cat in UNDER_WINDOWS or "curtain" in cat))
        return None

    def _floor_z(self) -> float:
        return float(self.s.room.floor_z)

    def _free_intervals(self, size, inset: float, z0: float, ignore_windows: bool = False) -> list[tuple[tuple, float, float]]:
        """Per wall, the along-wall intervals where a piece of ``size`` backed against it is unblocked."""
        sx, sy, sz = size
        out = []
        for wall in room_walls(self.s.room):
            axis, coord, lo, hi, inward = wall.axis, wall.coord, wall.lo, wall.hi, wall.inward
            c0, c1 = sorted((coord + inward * inset, coord + inward * (inset + sy)))
            band = box(c0, lo, c1, hi) if axis == "x" else box(lo, c0, hi, c1)
            blocked = []
            if not self.s.room.is_rectangle:  # a band along one wing may run into another wall of the room
                outside = band.difference(self.s.hung)
                for g in getattr(outside, "geoms", [outside]):
                    if g.area > 1e-9:
                        bx0, by0, bx1, by1 = g.bounds
                        blocked.append((by0, by1) if axis == "x" else (bx0, bx1))
            shapes = [(zone, kz0, kz1, kind) for zone, kz0, kz1, kind in self.s.keepout]
            shapes += [(p.grown_poly(), p.z0, p.z1, "obj") for p in self.s.placed]
            for shape, kz0, kz1, kind in shapes:
                if ignore_windows and kind == "window":
                    continue
                if not (z0 < kz1 and z0 + sz > kz0) or shape.is_empty or not shape.intersects(band):
                    continue
                inter = shape.intersection(band)
                if inter.area <= 1e-9:
                    continue
                bx0, by0, bx1, by1 = inter.bounds
                blocked.append((by0, by1) if axis == "x" else (bx0, bx1))
            for a, b in subtract_intervals(lo + inset, hi - inset, blocked):
                if b - a >= sx + 1e-6:
                    out.append((wall, a, b))
        return out

    def _cand_wall(self, cat, params, size, wall=None, along=None):
        sx, sy, _ = size
        inset = self.b.skirting_depth + self.cfg.wall_gap + 1e-4
        if wall is None:
            cands = self._free_intervals(size, inset, self._floor_z(), ignore_windows=cat in UNDER_WINDOWS)
            if not cands:
                return None
            lengths = np.array([b - a - sx + 0.05 for _w, a, b in cands])
            wall, a, b = cands[int(self.rng.choice(len(cands), p=lengths / lengths.sum()))]
            u = self.rng.uniform()
            if u < 0.25:
                along = a + sx / 2 + 1e-4
            elif u < 0.5:
                along = b - sx / 2 - 1e-4
            else:
                along = float(self.rng.uniform(a + sx / 2, b - sx / 2))
        axis, coord, lo, hi, inward = wall.axis, wall.coord, wall.lo, wall.hi, wall.inward
        if hi - lo < sx + 2 * inset:
            return None
        s = float(self.rng.uniform(lo + inset + sx / 2, hi - inset - sx / 2)) if along is None else along
        d = coord + inward * (inset + sy / 2)
        xy = (s, d) if axis == "y" else (d, s)
        return xy, self._floor_z(), wall_yaw(axis, inward), None

    def _cand_corner(self, cat, params, size):
        sx, sy, _ = size
        walls = room_walls(self.s.room)
        w = walls[int(self.rng.integers(len(walls)))]
        axis, coord, lo, hi, inward = w.axis, w.coord, w.lo, w.hi, w.inward
        inset = self.b.skirting_depth + self.cfg.wall_gap + 1e-4
        at_lo = self.rng.uniform() < 0.5
        if not (w.convex_lo if at_lo else w.convex_hi):  # a reflex corner is no corner to stand in
            at_lo = not at_lo
            if not (w.convex_lo if at_lo else w.convex_hi):
                return None
        s = lo + inset + sx / 2 if at_lo else hi - inset - sx / 2
        d = coord + inward * (inset + sy / 2)
        xy = (s, d) if axis == "y" else (d, s)
        return xy, self._floor_z(), wall_yaw(axis, inward), None

    def _cand_free(self, cat, params, size):
        x0, y0, x1, y1 = self.s.room.rect
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        if not self.s.room.is_rectangle:  # around a point of the room (the box centre may lie outside)
            cx, cy = self.s.inner.representative_point().coords[0] if self.rng.uniform() < 0.5 else (cx, cy)
        spread = 0.3 if size[0] * size[1] > 0.8 else 0.45
        x = cx + float(self.rng.normal(0, spread * (x1 - x0) / 2))
        y = cy + float(self.rng.normal(0, spread * (y1 - y0) / 2))
        yaw = 90.0 * int(self.rng.integers(4))
        if size[0] * size[1] < 0.8 and self.rng.uniform() < 0.4:
            yaw += float(self.rng.uniform(-30, 30))
        return (x, y), self._floor_z(), yaw, None

    def _cand_hung(self, cat, params, size):
        sx, sy, sz = size
        room = self.s.room
        walls = room_walls(room)
        if "curtain" in cat and self.s.windows:
            return self._cand_curtain(size)
        w = walls[int(self.rng.integers(len(walls)))]
        axis, coord, lo, hi, inward = w.axis, w.coord, w.lo, w.hi, w.inward
        inset = self.cfg.wall_gap + 1e-4
        if hi - lo < sx + 2 * inset:
            return None
        s = float(self.rng.uniform(lo + inset + sx / 2, hi - inset - sx / 2))
        d = coord + inward * (inset + sy / 2)
        z = params.get("mount_z")
        if z is None:
            z = 1.5 - sz / 2 if sz < 1.2 else 0.9
        z = float(min(max(z, self.b.skirting_height + 0.05), room.height - 0.05 - sz))
        xy = (s, d) if axis == "y" else (d, s)
        return xy, self._floor_z() + z, wall_yaw(axis, inward), None

    def _fit_curtain(self, cat, params):
        """Size a curtain pair to one of the room's windows (wider than the glass, rod above the top)."""
        w = self.s.windows[int(self.rng.integers(len(self.s.windows)))]
        room = self.s.room
        top = min(w.top + 0.2, room.height - 0.04)
        to_floor = self.rng.uniform() < 0.6
        bottom = 0.02 if to_floor else max(w.sill - 0.1, self.b.skirting_height + 0.02)
        width = (w.hi - w.lo) + float(self.rng.uniform(0.2, 0.6))
        params = self.reg[cat].fit(params, width=width, height=top - bottom, mount_z=bottom)
        params["_window"] = w.id
        size = furniture_size(self.reg, cat, {k: v for k, v in params.items() if k != "_window"})
        return params, size

    def _cand_curtain(self, size):
        sx, sy, sz = size
        room = self.s.room
        w = self.s.windows[int(self.rng.integers(len(self.s.windows)))]
        if self._curtain_window is not None:
            w = next(o for o in self.s.windows if o.id == self._curtain_window)
        t = self.b.wall_thickness
        side = opening_side(w, room)
        face = w.coord + side * t / 2
        inset = self.cfg.wall_gap + 0.04 + 1e-4  # clear of the window sill board
        s = (w.lo + w.hi) / 2
        d = face + side * (inset + sy / 2)
        z = self._curtain_z if self._curtain_z is not None else max(min(w.top + 0.25, room.height - 0.03) - sz, 0.01)
        inward = side
        xy = (s, d) if w.axis == "y" else (d, s)
        return xy, self._floor_z() + z, wall_yaw(w.axis, inward), None

    def _cand_ceiling(self, cat, params, size):
        room = self.s.room
        x0, y0, x1, y1 = room.rect
        anchors = [p for p in self.s.placed if p.obj.category in ("dining_table", "meeting_table", "coffee_table")]
        if anchors and self.rng.uniform() < 0.7:
            c = anchors[int(self.rng.integers(len(anchors)))].obj.position
            x, y = c[0], c[1]
        else:
            x = (x0 + x1) / 2 + float(self.rng.uniform(-0.15, 0.15)) * (x1 - x0)
            y = (y0 + y1) / 2 + float(self.rng.uniform(-0.15, 0.15)) * (y1 - y0)
        z = room.floor_z + room.height - size[2] - 0.021
        return (x, y), z, 90.0 * int(self.rng.integers(4)), None

    def _cand_surface(self, cat, params, size):
        hosts = []
        for p in self.s.placed:
            if p.obj.parent is not None:
                continue
            if cat in FRONT_FACING and p.obj.category not in SCREEN_HOSTS:
                continue
            t = self.reg[p.obj.category]
            for surf in t.surfaces(p.obj.params):
                hosts.append((p, surf, t))
        if not hosts:
            return None
        p, surf, t = hosts[int(self.rng.integers(len(hosts)))]
        x0, y0, x1, y1 = surf.rect
        # clearance below the next surface of the same host above this one
        above = [s2.z for s2 in t.surfaces(p.obj.params) if s2.z > surf.z + 1e-6
                 and s2.rect[0] < x1 and s2.rect[2] > x0 and s2.rect[1] < y1 and s2.rect[3] > y0]
        clear = (min(above) - surf.z - 0.04) if above else 9.0
        if hasattr(surf, "clear"):  # a catalog model's top knows the free height above it
            clear = min(clear, surf.clear - 0.04)
        if size[2] > clear:
            return None
        if cat in FRONT_FACING:  # screens face the same way as the piece they stand on
            yaw_local = float(self.rng.uniform(-5, 5))
        else:
            yaw_local = 90.0 * int(self.rng.integers(4)) + float(self.rng.uniform(-20, 20))
        local = footprint_polygon((0, 0), size[:2], yaw_local)
        bx0, by0, bx1, by1 = local.bounds
        if (x1 - x0) < (bx1 - bx0) or (y1 - y0) < (by1 - by0):
            return None
        lx = float(self.rng.uniform(x0 - bx0, x1 - bx1))
        ly = float(self.rng.uniform(y0 - by0, y1 - by1))
        pos = p.obj.position
        wx, wy = local_to_world_xy(pos, p.obj.yaw_deg, (lx, ly))
        return (wx, wy), pos[2] + surf.z, p.obj.yaw_deg + yaw_local, p.obj.id

    # -- groups -----------------------------------------------------------------------------------
    def place_group(self, anchor: Placed) -> None:
        for alts, arrangement in GROUPS.get(anchor.obj.category, []):
            cat = _first(alts, self.reg, self.s.room.type, any_room=True)
            if cat is None:
                continue
            if arrangement == "beside":
                self._beside(anchor, cat)
            elif arrangement == "around":
                self._around(anchor, cat)
            elif arrangement == "front":
                self._front(anchor, cat)
            elif arrangement == "facing":
                self._facing(anchor, cat)

    def _facing(self, anchor: Placed, cat: str) -> None:
        """A screen on the wall the anchor faces (wall-hung) or on a sideboard against that wall."""
        a = anchor.obj
        fx, fy = front_dir(a.yaw_deg)
        walls = room_walls(self.s.room)
        # the wall whose inward normal points back at the anchor's front
        target: Wall | None = None
        for w in walls:
            n = (0.0, float(w.inward)) if w.axis == "y" else (float(w.inward), 0.0)
            if n[0] * fx + n[1] * fy < -0.99:
                target = w
        if target is None:
            return
        axis, coord, inward = target.axis, target.coord, target.inward
        along = a.position[0] if axis == "y" else a.position[1]
        for _draw in range(3):
            params, size = self._sample(cat)
            kind = placement_of(self.reg[cat], params)
            if kind == "wall_hung":
                inset = self.cfg.wall_gap + 1e-4
                d = coord + inward * (inset + size[1] / 2)
                z = params.get("mount_z", 1.0)
                z = float(min(max(z, self.b.skirting_height + 0.05), self.s.room.height - 0.05 - size[2]))
                xy = (along, d) if axis == "y" else (d, along)
                poly = self._poly(cat, params, size, xy, wall_yaw(axis, inward))
                if _fits(self.s, poly, z, z + size[2], region=self.s.hung):
                    self._commit(cat, params, size, xy, z, wall_yaw(axis, inward), None, region=self.s.hung, flat=False)
                    return
            else:
                stand = _first(("tv_stand", "sideboard"), self.reg, self.s.room.type, any_room=True)
                if stand is None:
                    return
                sp, ss = self._sample(stand)
                cand = self._cand_wall(stand, sp, ss, wall=target, along=along)
                if cand is None:
                    continue
                host = self._try_at(stand, sp, ss, cand[0], cand[1], cand[2])
                if host is None:
                    continue
                surfs = self.reg[stand].surfaces(host.obj.params)
                if not surfs:
                    return
                top = max(surfs, key=lambda s_: s_.z)
                x0, y0, x1, y1 = top.rect
                if size[0] <= x1 - x0 and size[1] <= y1 - y0:
                    lx, ly = (x0 + x1) / 2, (y0 + y1) / 2
                    xy = local_to_world_xy(host.obj.position, host.obj.yaw_deg, (lx, ly))
                    z = host.obj.position[2] + top.z
                    poly = self._poly(cat, params, size, xy, host.obj.yaw_deg)
                    if _fits(self.s, poly, z, z + size[2], region=self.s.hung, parent=host.obj.id):
                        self._commit(cat, params, size, xy, z, host.obj.yaw_deg, host.obj.id,
                                     region=self.s.hung, flat=False)
                return

    def _try_at(self, cat, params, size, xy, z, yaw, parent=None) -> Placed | None:
        poly = self._poly(cat, params, size, xy, yaw)
        if _fits(self.s, poly, z, z + size[2], region=self.s.inner, parent=parent, flat=size[2] < FLAT):
            return self._commit(cat, params, size, xy, z, yaw, parent, region=self.s.inner, flat=size[2] < FLAT)
        return None

    def _beside(self, anchor: Placed, cat: str) -> None:
        params, size = self._sample(cat)
        a = anchor.obj
        c, yaw = a.position, a.yaw_deg
        for sign in (-1, 1):
            lx = sign * (anchor.size[0] / 2 + GAP + 0.01 + size[0] / 2)
            ly = -anchor.size[1] / 2 + size[1] / 2  # backs aligned
            xy = local_to_world_xy(c, yaw, (lx, ly))
            self._try_at(cat, params, size, xy, c[2], yaw)

    def _around(self, anchor: Placed, cat: str) -> None:
        params, size = self._sample(cat)
        a = anchor.obj
        c, yaw = a.position, a.yaw_deg
        slots_fn = getattr(self.reg[a.category], "chair_slots", None)
        slots = slots_fn(a.params, offset=size[1] / 2 + 0.06) if slots_fn is not None else []
        if slots:
            for lx, ly, lyaw in slots:
                self._try_at(cat, params, size, local_to_world_xy(c, yaw, (lx, ly)), c[2], yaw + lyaw)
            return
        w, d = anchor.size[0], anchor.size[1]
        off = GAP + 0.03
        n = max(1, int((w + 0.1) // max(size[0] + 0.12, 0.55)))
        slots = []
        for k in range(n):
            lx = -w / 2 + w * (k + 0.5) / n
            slots.append(((lx, d / 2 + off + size[1] / 2), yaw + 180.0))
            slots.append(((lx, -d / 2 - off - size[1] / 2), yaw))
        if d > size[0] + 0.1:
            slots.append(((w / 2 + off + size[1] / 2, 0.0), yaw + 90.0))
            slots.append(((-w / 2 - off - size[1] / 2, 0.0), yaw - 90.0))
        for local, cyaw in slots:
            self._try_at(cat, params, size, local_to_world_xy(c, yaw, local), c[2], cyaw)

    def _front(self, anchor: Placed, cat: str) -> None:
        params, size = self._sample(cat)
        a = anchor.obj
        c, yaw = a.position, a.yaw_deg
        if cat == "coffee_table":
            ly = anchor.size[1] / 2 + 0.4 + size[1] / 2
            self._try_at(cat, params, size, local_to_world_xy(c, yaw, (0.0, ly)), c[2], yaw)
            return
        slots_fn = getattr(self.reg[a.category], "chair_slots", None)
        slots = slots_fn(a.params, offset=size[1] / 2 + 0.06) if slots_fn is not None else []
        cands = [(lx, ly, yaw + lyaw) for lx, ly, lyaw in slots] or [
            (0.0, anchor.size[1] / 2 + GAP + 0.05 + size[1] / 2, yaw + 180.0)]
        for lx, ly, cyaw in cands:
            for extra in (0.0, 0.2):
                ly2 = ly + (extra if ly >= 0 else -extra)
                if self._try_at(cat, params, size, local_to_world_xy(c, yaw, (lx, ly2)), c[2], cyaw):
                    return


def placement_of(t, params: dict | None = None) -> str:
    """Placement of a furniture instance (``placement_for`` of the category when it has variants)."""
    if params is not None and hasattr(t, "placement_for"):
        return t.placement_for(params)
    return t.placement


def _first(alts: tuple[str, ...], registry: dict, room_type: str, *, any_room: bool = False) -> str | None:
    for name in alts:
        t = registry.get(name)
        if t is not None and (any_room or room_type in t.rooms):
            return name
    return None


# ------------------------------------------------------------------------------------------------
# rooms
# ------------------------------------------------------------------------------------------------
def furnish_room(rng: np.random.Generator, room: Room, openings: list[Opening], building: Building,
                 config: SceneConfig, registry: dict, next_id: int, assets=None,
                 clutter_rng: np.random.Generator | None = None) -> list[SceneObject]:
    """Place the furniture of one room; returns its :class:`SceneObject` records (world frame,
    metres, yaw in degrees; ids from ``next_id`` on, ``materials`` still empty).

    ``assets`` is the room's AssetPicker (catalog draws on their own stream) or None;
    ``clutter_rng`` the room's clutter stream (None: no clutter).
    """
    from . import fitted
    from .clutter import place_clutter
    from .furniture.clutter import CLUTTER
    from .furniture.fitted import FITTED_ONLY

    state = room_state(room, openings, building, config, rng)
    f = _Furnisher(state, rng, registry, config, building, next_id, assets)
    dens = config.furnishing
    rtype = room.type
    area = (room.rect[2] - room.rect[0]) * (room.rect[3] - room.rect[1])
    target = float(rng.uniform(*dens.floor_fill)) * area
    max_pieces = max(1, int(round(dens.max_pieces_per_m2 * area)))
    floor_kinds = ("wall", "corner", "free")

    def covered() -> float:
        return sum(p.poly.area for p in state.placed if p.obj.parent is None and p.z0 < 1.0 and p.size[2] >= FLAT)

    def n_floor() -> int:
        return sum(1 for p in state.placed if p.obj.parent is None and p.z0 < 1.0)

    random_ok = [name for name in registry if name not in FITTED_ONLY and name not in CLUTTER
                 and not (building.kind == "office" and name in HOME_ONLY)]
    if rtype == "kitchen":
        fitted.fit_kitchen(f)
    elif rtype == "open_office":
        fitted.fit_desk_rows(f)
    essentials = (OFFICE_ESSENTIALS.get(rtype) if building.kind == "office" else None) or ESSENTIALS.get(rtype, [])
    if config.density == "sparse":
        essentials = essentials[:2]
    for alts in essentials:
        cands = [c for c in alts if _first((c,), registry, rtype) is not None]
        if not cands or any(f.counts.get(c) for c in cands):
            continue
        if n_floor() >= max_pieces or (config.density == "sparse" and covered() >= target and n_floor() > 0):
            break
        p = None
        for cat in cands:  # the next alternative (a shower for a bathtub) where the first does not fit
            if registry[cat].placement not in floor_kinds + ("wall_hung",):
                continue
            for _draw in range(4):  # new params when a draw does not fit
                p = f.place(cat)
                if p is not None:
                    break
            if p is not None:
                break
        if p is not None and dens.groups:
            f.place_group(p)
        if p is not None and cat == "sink":
            fitted.mirror_over(f, p)
    if dens.groups:
        fitted.lay_rugs(f, 1)
    if config.density == "dense":
        for _round in range(3):
            fitted.line_walls(f, {"wardrobe": 2, "bookshelf": 4, "office_cabinet": 4, "sideboard": 3, "plant": 2,
                                  "floor_lamp": 1, "locker": 3})
    pool = [name for name in random_ok if rtype in registry[name].rooms and registry[name].placement in floor_kinds]
    failures = 0
    while covered() < target and n_floor() < max_pieces and pool and failures < dens.fill_attempts:
        cat = pool[int(rng.integers(len(pool)))]
        params, size = f._sample(cat)
        limit = 2 if cat in MULTIPLE else 1
        if f.counts.get(cat, 0) >= limit:
            failures += 1
            continue
        p = f.place(cat, params, size)
        if p is None:
            failures += 1
            continue
        if dens.groups:
            f.place_group(p)
    if dens.groups and area > 14.0:
        fitted.lay_rugs(f, 1)  # a second rug where the furniture left an open stretch of floor
    fitted.dress_windows(f, dens.window_dressing)
    if dens.groups:
        fitted.decorate_walls(f, 0.9)
        if rtype == "meeting_room":
            fitted.screen_wall(f)
    hung = [name for name in random_ok if rtype in registry[name].rooms and registry[name].placement == "wall_hung"
            and "curtain" not in name]
    for _ in range(int(rng.integers(dens.wall_hung[0], dens.wall_hung[1] + 1)) if hung else 0):
        cat = hung[int(rng.integers(len(hung)))]
        if f.counts.get(cat, 0) < ((10 if dens.groups else 2) if cat in MULTIPLE else 1):
            f.place(cat)
    ceil = [name for name, t in registry.items() if rtype in t.rooms and t.placement == "ceiling"]
    if ceil and config.density == "dense":
        for _lamp in range(1 + int(area // 12.0)):  # one, and one more per 12 m^2
            f.place(ceil[int(rng.integers(len(ceil)))])
    small = [name for name in random_ok if rtype in registry[name].rooms and registry[name].placement == "on_surface"]
    n_small = int(rng.integers(dens.small_objects[0], dens.small_objects[1] + 1)) if small else 0
    for _ in range(n_small):
        cat = small[int(rng.integers(len(small)))]
        if f.counts.get(cat, 0) < 3:
            f.place(cat)
    if clutter_rng is not None and dens.clutter[1] > 0:
        place_clutter(f, clutter_rng, int(clutter_rng.integers(dens.clutter[0], dens.clutter[1] + 1)))
    return [p.obj for p in state.placed]


def check_satisfiable(config: SceneConfig, registry: dict) -> None:
    """Raise UserError when a room type's largest allowed room cannot hold its essential furniture."""
    rng = np.random.Generator(np.random.PCG64(0))  # fixed: this is a check, not a draw of the scene
    for rtype in config.room_types:
        lo, hi, amin, amax = map(float, config.room_sizes[rtype])
        usable = hi - 0.1
        short = min(hi, amax / hi if hi > 0 else hi) - 0.1
        for alts in ESSENTIALS.get(rtype, [])[:1]:
            cat = _first(alts, registry, rtype)
            if cat is None:
                continue
            t = registry[cat]
            best = None
            for _ in range(8):
                sx, sy, _sz = furniture_size(registry, cat, t.sample_params(rng, room_type=rtype))
                a, b = sorted((sx, sy))
                best = (a, b) if best is None or b < best[1] else best
            a, b = best
            if b > usable or a > short or a * b > amax * 0.6:
                raise UserError(f"room_sizes.{rtype}: rooms of at most {hi} m x {short + 0.1:.2f} m are too small "
                                f"for a {cat} of {b:.2f} m x {a:.2f} m")


def furnish(seed_rngs, plan: FloorPlan, config: SceneConfig, registry: dict, *,
            asset_pickers=None, clutter_rngs=None) -> list[SceneObject]:
    """Furnish every room of ``plan``; ``seed_rngs(room_id)`` gives each room's Generator,
    ``asset_pickers(room_id)`` (None: procedural only) its AssetPicker and ``clutter_rngs(room_id)``
    (None: no clutter) its clutter stream. Returns the :class:`SceneObject` records of all rooms,
    ids in order."""
    objects: list[SceneObject] = []
    for room in plan.rooms:
        picker = asset_pickers(room.id) if asset_pickers is not None else None
        clutter = clutter_rngs(room.id) if clutter_rngs is not None else None
        objects += furnish_room(seed_rngs(room.id), room, plan.openings, plan.building, config,
                                registry, len(objects), picker, clutter)
    return objects
