"""Floor plans: a rectangular building footprint sliced into 1-6 rooms, with doors, portals and windows.

World frame: Z up, metres, the floor at z = 0. Rooms are axis-aligned. The wall *centre lines* form a
slicing of the footprint into cells; a room's ``rect`` is its clear interior (the cell shrunk by half a
wall thickness on every side). An opening lies in the wall line ``x = coord`` (axis "x") or
``y = coord`` (axis "y") and spans ``[from, to]`` along it, from ``sill`` to ``top`` above the floor.

Connections: a random spanning tree over the adjacency graph of rooms (bathrooms last, so they are
leaves where possible) guarantees that every room is reachable; extra doors are added with
``extra_door_probability``. Windows sit on exterior walls only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lenscope.errors import UserError

from .config import SceneConfig
from .records import Building, FloorPlan, Leaf, Opening, Room, Wall, as_opening, as_room

GRID = 0.05  #: wall centre lines snap to this grid, metres
DOOR_MARGIN = 0.12  #: minimum distance of an opening from an interior corner, metres
EPS = 1e-6


@dataclass(frozen=True)
class Adjacency:
    """Two rooms sharing a wall line over an interval of their interiors."""

    a: int  #: room index (a < b)
    b: int  #: room index
    axis: str  #: "x": wall line x = coord; "y": wall line y = coord
    coord: float  #: wall centre line
    lo: float  #: start of the shared interior interval along the wall
    hi: float  #: end of the shared interior interval along the wall


def _snap(v: float) -> float:
    return round(round(v / GRID) * GRID, 6)


def _uniform(rng: np.random.Generator, rng_range) -> float:
    lo, hi = rng_range
    return float(rng.uniform(lo, hi)) if hi > lo else float(lo)


def draw_room_types(rng: np.random.Generator, n: int, config: SceneConfig) -> list[str]:
    """Room types of a building of ``n`` rooms, drawn by ``room_weights`` (at most one living room,
    kitchen and corridor, at most two of the others, corridors only in buildings of 3+ rooms)."""
    types = list(config.room_types)
    w = np.array([float(config.room_weights.get(t, 0.0)) for t in types])
    out: list[str] = []
    caps = {"living_room": 1, "kitchen": 1, "corridor": 1}
    for _ in range(n):
        ww = w.copy()
        for i, t in enumerate(types):
            if out.count(t) >= caps.get(t, 2) or (t == "corridor" and n < 3):
                ww[i] = 0.0
        if ww.sum() <= 0:  # caps exhausted: anything allowed but corridors
            ww = np.array([0.0 if t == "corridor" else 1.0 for t in types]) if any(t != "corridor" for t in types) else np.ones(len(types))
        out.append(types[int(rng.choice(len(types), p=ww / ww.sum()))])
    if all(t == "corridor" for t in out):
        non = [t for t in types if t != "corridor"]
        out[0] = non[0]
    return out


def _slice(rect: tuple[float, float, float, float], items: list[tuple[int, float]], rng: np.random.Generator,
           out: dict[int, tuple[float, float, float, float]]) -> None:
    """Recursive slicing: split ``rect`` between two groups of items in proportion to their areas."""
    if len(items) == 1:
        out[items[0][0]] = rect
        return
    x0, y0, x1, y1 = rect
    w, h = x1 - x0, y1 - y0
    total = sum(v for _, v in items)
    best = None
    for k in range(1, len(items)):
        f = sum(v for _, v in items[:k]) / total
        for vertical in (True, False):
            if vertical:
                dims = ((w * f, h), (w * (1 - f), h))
            else:
                dims = ((w, h * f), (w, h * (1 - f)))
            worst = max(max(a, b) / max(min(a, b), 1e-9) for a, b in dims)
            score = np.log(worst) + float(rng.uniform(0.0, 0.6))
            if best is None or score < best[0]:
                best = (score, k, vertical, f)
    _, k, vertical, f = best
    if vertical:
        xs = min(max(_snap(x0 + w * f), x0 + GRID), x1 - GRID)
        _slice((x0, y0, xs, y1), items[:k], rng, out)
        _slice((xs, y0, x1, y1), items[k:], rng, out)
    else:
        ys = min(max(_snap(y0 + h * f), y0 + GRID), y1 - GRID)
        _slice((x0, y0, x1, ys), items[:k], rng, out)
        _slice((x0, ys, x1, y1), items[k:], rng, out)


def _interior(cell, t: float) -> list[float]:
    x0, y0, x1, y1 = cell
    h = t / 2
    return [round(x0 + h, 6), round(y0 + h, 6), round(x1 - h, 6), round(y1 - h, 6)]


def _room_ok(rect, room_type: str, config: SceneConfig) -> bool:
    lo, hi, amin, amax = map(float, config.room_sizes[room_type])
    w, h = rect[2] - rect[0], rect[3] - rect[1]
    s, l = min(w, h), max(w, h)
    area = w * h
    if s < lo - EPS or l > hi + EPS or area < amin * 0.85 or area > amax * 1.15:
        return False
    if room_type == "corridor":
        return s <= 2.6
    return l / s <= 2.6


def adjacencies(cells: list, rects: list, t: float) -> list[Adjacency]:
    """Pairs of rooms whose cells share a wall line, with the shared interior interval."""
    out: list[Adjacency] = []
    for i in range(len(cells)):
        for j in range(i + 1, len(cells)):
            ci, cj, ri, rj = cells[i], cells[j], rects[i], rects[j]
            for axis, (ei, ej) in (("x", (2, 0)), ("x", (0, 2)), ("y", (3, 1)), ("y", (1, 3))):
                if abs(ci[ei] - cj[ej]) > EPS:
                    continue
                if axis == "x":
                    lo, hi = max(ri[1], rj[1]), min(ri[3], rj[3])
                else:
                    lo, hi = max(ri[0], rj[0]), min(ri[2], rj[2])
                if hi - lo > EPS:
                    out.append(Adjacency(i, j, axis, round(float(ci[ei]), 6), round(lo, 6), round(hi, 6)))
    return out


def _spanning_connections(rng: np.random.Generator, n: int, types: list[str], adj: list[Adjacency],
                          min_len: float, config: SceneConfig) -> list[Adjacency] | None:
    usable = [e for e in adj if e.hi - e.lo >= min_len + 2 * DOOR_MARGIN]
    keys = rng.uniform(size=len(usable)) + np.array(
        [1.0 * ((types[e.a] == "bathroom") + (types[e.b] == "bathroom")) for e in usable])
    order = np.argsort(keys, kind="stable")
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    tree, rest = [], []
    for idx in order:
        e = usable[int(idx)]
        ra, rb = find(e.a), find(e.b)
        if ra != rb:
            parent[ra] = rb
            tree.append(e)
        else:
            rest.append(e)
    if len(tree) != n - 1:
        return None
    extra = [e for e in rest if "bathroom" not in (types[e.a], types[e.b])
             and rng.uniform() < config.extra_door_probability]
    return tree + extra


def _make_opening(rng: np.random.Generator, e: Adjacency, types: list[str], config: SceneConfig) -> Opening:
    private = {"bathroom", "bedroom"} & {types[e.a], types[e.b]}
    portal = not private and rng.uniform() < config.portal_probability
    span = e.hi - e.lo - 2 * DOOR_MARGIN
    width = _uniform(rng, config.portal_width if portal else config.door_width)
    width = min(width, span)
    start = e.lo + DOOR_MARGIN + float(rng.uniform(0.0, max(span - width, 0.0)))
    top = _uniform(rng, config.door_height)
    leaf = None
    if not portal and rng.uniform() < config.leaf_probability:
        closed = rng.uniform() < config.closed_leaf_probability
        open_deg = 0.0 if closed else round(_uniform(rng, config.leaf_open_deg), 1)
        hinge = "start" if rng.uniform() < 0.5 else "end"
        leaf = Leaf(open_deg=open_deg, hinge=hinge, swing=1 if rng.uniform() < 0.5 else -1)
    return Opening(kind="portal" if portal else "door", rooms=(e.a, e.b), axis=e.axis, coord=e.coord,
                   lo=start, hi=start + width, sill=0.0, top=top, leaf=leaf)


def _windows(rng: np.random.Generator, rooms: list[Room], cells: list, footprint, sill: float, top: float,
             config: SceneConfig) -> list[Opening]:
    out = []
    fx0, fy0, fx1, fy1 = footprint
    prob = {"bathroom": 0.5, "corridor": 0.35}
    for i, (room, cell) in enumerate(zip(rooms, cells)):
        r = room.rect
        sides = []
        if abs(cell[0] - fx0) < EPS:
            sides.append(("x", cell[0], r[1], r[3]))
        if abs(cell[2] - fx1) < EPS:
            sides.append(("x", cell[2], r[1], r[3]))
        if abs(cell[1] - fy0) < EPS:
            sides.append(("y", cell[1], r[0], r[2]))
        if abs(cell[3] - fy1) < EPS:
            sides.append(("y", cell[3], r[0], r[2]))
        for axis, coord, lo, hi in sides:
            if rng.uniform() >= config.window_probability * prob.get(room.type, 1.0):
                continue
            length = hi - lo
            count = 1 + int(rng.integers(0, max(1, int(length // 2.8))))
            slot = length / count
            high = {"bathroom": 1.2, "kitchen": 1.05}.get(room.type)  # above the washbasin / worktop
            room_sill = max(sill, high) if high is not None and top - high >= 0.4 else sill
            for k in range(count):
                width = min(_uniform(rng, config.window_width), slot - 2 * 0.25)
                if width < config.window_width[0] * 0.999 or width < 0.3:
                    continue
                c = lo + slot * (k + 0.5) + float(rng.uniform(-1, 1)) * (slot - width - 0.5) / 2 * 0.5
                out.append(Opening(kind="window", rooms=(i, -1), axis=axis, coord=round(float(coord), 6),
                                   lo=c - width / 2, hi=c + width / 2, sill=room_sill, top=top, leaf=None))
    return out


def plan_floor(rng: np.random.Generator, config: SceneConfig) -> FloorPlan:
    """Draw a floor plan (world frame, metres): a :class:`FloorPlan` of a :class:`Building`, its
    :class:`Room` records and their :class:`Opening` records (``to_dict()``: the spec's ``building``,
    ``rooms`` and ``openings``; ``materials`` are not yet assigned).

    Rooms carry ``id, type, rect, floor_z, height``; openings ``id, kind, rooms, axis, coord, from, to,
    sill, top, leaf``. Raises UserError when no valid plan is found in ``config.max_attempts`` draws
    (the room sizes cannot be satisfied by a building of that many rooms).
    """
    n = int(rng.integers(config.rooms[0], config.rooms[1] + 1))
    t = round(_uniform(rng, config.wall_thickness), 3)
    height = round(_uniform(rng, config.ceiling_height), 3)
    for _attempt in range(config.max_attempts):
        types = draw_room_types(rng, n, config)
        areas = []
        for ty in types:
            lo, hi, amin, amax = map(float, config.room_sizes[ty])
            areas.append(float(rng.uniform(max(amin, lo * lo), min(amax, hi * hi))))
        order = rng.permutation(n)
        total = sum(areas) + t * sum(np.sqrt(areas)) * 2  # cell area includes half the walls
        aspect = float(rng.uniform(1.0, 1.8))
        w = np.sqrt(total * aspect)
        h = total / w
        if rng.uniform() < 0.5:
            w, h = h, w
        footprint = (0.0, 0.0, _snap(w), _snap(h))
        cells_by: dict[int, tuple] = {}
        scale = (footprint[2] * footprint[3]) / total
        _slice(footprint, [(int(i), areas[int(i)] * scale) for i in order], rng, cells_by)
        cells = [cells_by[i] for i in range(n)]
        rects = [_interior(c, t) for c in cells]
        if not all(_room_ok(r, ty, config) for r, ty in zip(rects, types)):
            continue
        adj = adjacencies(cells, rects, t)
        conns = _spanning_connections(rng, n, types, adj, config.door_width[0], config)
        if conns is None:
            continue
        break
    else:
        raise UserError(f"config: no floor plan of {n} rooms with the given room_sizes after "
                        f"{config.max_attempts} attempts (widen room_sizes or change rooms)")
    rooms = [Room(id=i, type=types[i], rect=tuple(rects[i]), floor_z=0.0, height=height) for i in range(n)]
    openings = [_make_opening(rng, e, types, config) for e in conns]
    sill = round(_uniform(rng, config.window_sill), 3)
    top = round(min(_uniform(rng, config.window_top), height - 0.15), 3)
    openings += _windows(rng, rooms, cells, footprint, sill, top, config)
    for k, o in enumerate(openings):
        o.id = k
    building = Building(footprint=tuple(float(v) for v in footprint), wall_thickness=t,
                        skirting_height=round(_uniform(rng, config.skirting_height), 3),
                        skirting_depth=float(config.skirting_depth))
    return FloorPlan(building=building, rooms=rooms, openings=openings)


# ------------------------------------------------------------------------------------------------
# queries on a plan (used by placement, meshes, tests)
# ------------------------------------------------------------------------------------------------
def room_walls(room: Room | dict) -> list[Wall]:
    """The four interior wall faces of a room (a Room or its spec record) as :class:`Wall` records
    (world metres; ``inward`` = +1/-1, the sign of the room side along the wall's normal axis).

    Order: south (y = y0), east (x = x1), north (y = y1), west (x = x0).
    """
    return as_room(room).walls()


def opening_side(opening: Opening | dict, room: Room | dict) -> int:
    """+1 if ``room`` lies on the increasing-coordinate side of the opening's wall line, else -1
    (records or their spec dicts)."""
    return as_opening(opening).side_of(as_room(room))
