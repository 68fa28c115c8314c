"""Keep-out zones of a room: where no furniture may stand.

World frame, metres; zone heights are above the room's floor. A clearance box in front of every door
and portal on both sides (deep enough for the door leaf's swing), L-shaped walkable paths
(``path_width``) joining the room's doors (a rectangular corridor: one spine down its middle), a
stretch of floor in front of a single door, the space in front of windows between sill and top, and
the room's columns and beams.
"""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import LineString, Polygon, box

from .config import SceneConfig
from .footprints import RoomState
from .layout import opening_side
from .records import Building, Opening, Room
from .room_geometry import path_line as _path_line
from .room_geometry import shrink as _shrink

SINGLE_DOOR_STRETCH = 1.2  #: longest free stretch kept in front of a polygon room's only door, metres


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
