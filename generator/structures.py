"""Columns and beams of a floor plan: boxes of the building's structure inside rooms.

World frame: Z up, metres. A room gets structure with ``structure_probability``: a pilaster (a column
against a wall, clear of its openings), in a large room sometimes a free-standing column, and in a
rectangular room sometimes a beam under the ceiling from wall to wall across the short side (its
underside above every opening top of the room), or instead a coffered ceiling (a grid of shallow
beams). Each is a record ``{"kind": "column"|"beam", "box":
[x0, y0, z0, x1, y1, z1]}`` in the room's ``structures``; meshes build them as boxes of semantic class
"otherstructure" in the room's wall material, placement keeps furniture out of them and ceiling
lights move off beams.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import Point, Polygon

from . import polygons as pg
from .config import SceneConfig
from .records import Opening, Room

#: room types that may get structure
STRUCTURE_ROOMS = frozenset({"living_room", "kitchen", "bedroom", "office", "meeting_room", "open_office",
                             "lobby", "corridor"})

#: room types that may get a coffered ceiling
COFFERED_ROOMS = frozenset({"living_room", "meeting_room", "lobby", "open_office", "office", "bedroom"})


def _r(v: float) -> float:
    return round(float(v), 6)


def _pilaster(rng: np.random.Generator, room: Room, openings: list[Opening], t: float) -> dict | None:
    """A column against one of the room's walls, at least 0.3 m clear of its openings and corners."""
    walls = [w for w in room.walls() if w.hi - w.lo >= 1.6]
    if not walls:
        return None
    w = walls[int(rng.integers(len(walls)))]
    width = float(rng.uniform(0.3, 0.5))
    depth = float(rng.uniform(0.15, 0.35))
    s0 = float(rng.uniform(w.lo + 0.4, w.hi - 0.4 - width))
    centre = w.coord - w.inward * t / 2
    for o in openings:
        if room.id in o.rooms and o.axis == w.axis and abs(o.coord - centre) < 1e-5 \
                and o.lo - 0.3 < s0 + width and o.hi + 0.3 > s0:
            return None
    c0, c1 = sorted((w.coord, w.coord + w.inward * depth))
    z0, z1 = room.floor_z, room.floor_z + room.height
    if w.axis == "x":
        return {"kind": "column", "box": [_r(c0), _r(s0), _r(z0), _r(c1), _r(s0 + width), _r(z1)]}
    return {"kind": "column", "box": [_r(s0), _r(c0), _r(z0), _r(s0 + width), _r(c1), _r(z1)]}


def _free_column(rng: np.random.Generator, room: Room) -> dict | None:
    """A free-standing column at least 1.5 m inside a large room."""
    core = Polygon(room.polygon).buffer(-1.5, join_style="mitre")
    if core.is_empty or core.area < 1.0:
        return None
    x0, y0, x1, y1 = core.bounds
    for _ in range(8):
        x, y = rng.uniform((x0, y0), (x1, y1))
        if core.contains(Point(x, y)):
            s = float(rng.uniform(0.3, 0.5)) / 2
            return {"kind": "column", "box": [_r(x - s), _r(y - s), _r(room.floor_z), _r(x + s), _r(y + s),
                                              _r(room.floor_z + room.height)]}
    return None


def _beam(rng: np.random.Generator, room: Room, openings: list[Opening]) -> dict | None:
    """A beam under the ceiling across the short side of a rectangular room, its underside above
    every opening top of the room."""
    if not room.is_rectangle:
        return None
    x0, y0, x1, y1 = room.rect
    drop = float(rng.uniform(0.2, 0.4))
    width = float(rng.uniform(0.25, 0.4))
    bottom = room.height - drop
    tops = [o.top for o in openings if room.id in o.rooms]
    if bottom < max(tops, default=0.0) + 0.05 or bottom < 2.1:
        return None
    z0, z1 = room.floor_z + bottom, room.floor_z + room.height
    f = float(rng.uniform(0.3, 0.7))
    if x1 - x0 >= y1 - y0:  # the beam spans y, sits somewhere along x
        c = x0 + f * (x1 - x0)
        return {"kind": "beam", "box": [_r(c - width / 2), _r(y0), _r(z0), _r(c + width / 2), _r(y1), _r(z1)]}
    c = y0 + f * (y1 - y0)
    return {"kind": "beam", "box": [_r(x0), _r(c - width / 2), _r(z0), _r(x1), _r(c + width / 2), _r(z1)]}


def _coffers(rng: np.random.Generator, room: Room, openings: list[Opening]) -> list[dict]:
    """A coffered ceiling: a grid of shallow beams (1.2-2 m bays) over a rectangular room. The beams
    across x hang 1 cm lower than those across y, so no two undersides are coplanar."""
    if not room.is_rectangle:
        return []
    x0, y0, x1, y1 = room.rect
    drop = float(rng.uniform(0.12, 0.2))
    width = float(rng.uniform(0.12, 0.2))
    bay = float(rng.uniform(1.2, 2.0))
    tops = [o.top for o in openings if room.id in o.rooms]
    if room.height - drop - 0.01 < max(tops, default=0.0) + 0.05:
        return []
    out = []
    z1 = room.floor_z + room.height
    for axis, lo, hi, a0, a1, d in (("x", x0, x1, y0, y1, drop), ("y", y0, y1, x0, x1, drop + 0.01)):
        k = int((hi - lo) // bay)
        for i in range(1, k + 1):
            c = lo + (hi - lo) * i / (k + 1)
            if axis == "x":  # a beam at x = c spanning y
                out.append({"kind": "beam", "box": [_r(c - width / 2), _r(a0), _r(z1 - d), _r(c + width / 2), _r(a1), _r(z1)]})
            else:
                out.append({"kind": "beam", "box": [_r(a0), _r(c - width / 2), _r(z1 - d), _r(a1), _r(c + width / 2), _r(z1)]})
    return out


def add_structures(rng: np.random.Generator, rooms: list[Room], openings: list[Opening], t: float,
                   config: SceneConfig) -> None:
    """Fill the ``structures`` of some rooms in place (see the module docstring)."""
    for room in rooms:
        draw = rng.uniform(size=5)
        if room.type not in STRUCTURE_ROOMS or draw[0] >= config.structure_probability:
            continue
        out = []
        if draw[4] < 0.25 and room.type in COFFERED_ROOMS:
            out = _coffers(rng, room, openings)
            if out:
                room.structures = tuple(out)
                continue
        if draw[1] < 0.6:
            p = _pilaster(rng, room, openings, t)
            if p is not None:
                out.append(p)
        if room.area >= 30.0 and draw[2] < 0.5:
            c = _free_column(rng, room)
            if c is not None:
                out.append(c)
        if draw[3] < 0.5:
            b = _beam(rng, room, openings)
            if b is not None:
                out.append(b)
        room.structures = tuple(out)


def cut_corners(rng: np.random.Generator, rooms: list[Room], openings: list[Opening], t: float,
                config: SceneConfig) -> None:
    """Give some rooms one angled wall (``angled_wall_probability``): a 45-degree cut of 0.6-1.2 m
    across one of its right-angled convex corners, in place. The two walls beside the cut keep their
    openings (each stays at least 0.3 m clear of it); the angled wall itself has none."""
    for room in rooms:
        draw = rng.uniform(size=3)
        if draw[0] >= config.angled_wall_probability or room.type in ("corridor", "wc", "bathroom"):
            continue
        poly = list(room.polygon)
        n = len(poly)
        cut = 0.6 + 0.6 * float(draw[1])
        convex = pg.convex_corners(poly)
        cands = []
        for i in range(n):
            if not convex[i]:
                continue
            p0, p1, p2 = np.array(poly[i - 1]), np.array(poly[i]), np.array(poly[(i + 1) % n])
            if min(np.abs(p1 - p0).max(), np.abs(p2 - p1).max()) < cut + 0.6:
                continue
            if abs(float(np.dot(p1 - p0, p2 - p1))) > 1e-9:  # right angles only
                continue
            if any(_near(o, room, p1, cut + 0.3, t) for o in openings):
                continue
            cands.append(i)
        if not cands:
            continue
        i = cands[int(draw[2] * len(cands)) % len(cands)]
        p0, p1, p2 = np.array(poly[i - 1]), np.array(poly[i]), np.array(poly[(i + 1) % n])
        a = p1 + (p0 - p1) / np.linalg.norm(p0 - p1) * cut
        b = p1 + (p2 - p1) / np.linalg.norm(p2 - p1) * cut
        new = poly[:i] + [(float(a[0]), float(a[1])), (float(b[0]), float(b[1]))] + poly[i + 1:]
        room.polygon = tuple(pg.canonical(new))


def _near(o: Opening, room: Room, corner: np.ndarray, reach: float, t: float) -> bool:
    """True when opening ``o`` of ``room`` lies on a wall through ``corner`` within ``reach`` of it."""
    if room.id not in o.rooms:
        return False
    k = 0 if o.axis == "x" else 1
    along = corner[1 - k]
    if abs(abs(o.coord - corner[k]) - t / 2) > 1e-5:
        return False
    return o.lo - reach < along < o.hi + reach


#: room types that may get a sloped ceiling
SLOPED_ROOMS = frozenset({"living_room", "bedroom", "office", "kitchen"})


def slope_ceilings(rng: np.random.Generator, rooms: list[Room], config: SceneConfig) -> None:
    """Give some rectangular rooms without structure a sloped ceiling (``sloped_ceiling_probability``;
    it rises 0.4-1.0 m above ``height`` towards one wall, staying within ``ceiling_height``), in place.
    ``height`` stays the lowest point, so every opening and piece fitted under it still fits."""
    for room in rooms:
        draw = rng.uniform(size=4)
        if draw[0] >= config.sloped_ceiling_probability or not room.is_rectangle or room.structures \
                or room.type not in SLOPED_ROOMS:
            continue
        rise = min(0.4 + 0.6 * float(draw[1]), config.ceiling_height[1] + 1.0 - room.height)
        if rise < 0.3:
            continue
        room.slope = {"axis": "x" if draw[2] < 0.5 else "y", "dir": 1 if draw[3] < 0.5 else -1, "rise": round(rise, 3)}
