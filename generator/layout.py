"""Floor plans of homes: a rectangular footprint sliced into 1-6 rooms of rectilinear polygon shape,
with doors, portals, a front door and windows (office floors: ``office.py``).

World frame: Z up, metres, the floor at z = 0. The wall *centre lines* form a slicing of the footprint
into cells, one per room; neighbouring rooms are then notched into each other, so a room is a union
of cells (walls only between cells of different rooms). Its ``polygon`` is the clear interior (the
union shrunk by half a wall thickness, counter-clockwise) and ``rect`` that polygon's bounding box.
An opening lies in the wall line ``x = coord`` (axis "x") or ``y = coord`` (axis "y") and spans
``[from, to]`` along it, from ``sill`` to ``top`` above the floor.

Connections: a random spanning tree over the adjacency graph of rooms (shared wall segments of the
polygons; bathrooms last, so they are leaves where possible; an open-plan living room and kitchen
first) guarantees that every room is reachable; extra doors are added with
``extra_door_probability``. Windows and the front door sit on exterior walls only.

Over 500 lines on purpose: slicing the footprint, the doors, portals and windows all read and write
one floor plan's partition state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon as ShpPolygon
from shapely.geometry import box as shp_box
from shapely.ops import unary_union

from lenscope.errors import UserError

from . import polygons as pg
from .config import HOME_ROOM_TYPES, SceneConfig
from .records import Building, FloorPlan, Leaf, Opening, Room, Wall
from .structures import add_structures, cut_corners, slope_ceilings

GRID = 0.05  #: wall centre lines snap to this grid, metres
DOOR_MARGIN = 0.12  #: minimum distance of an opening from an interior corner, metres
EPS = 1e-6
MIN_WIDTH = 1.0  #: narrowest part of a non-rectangular room (clear interior), metres
#: room types that share one open space (no wall between them: a full-height portal)
OPEN_PLAN_TYPES = frozenset({"living_room", "kitchen"})
#: room types that never make a building on their own
LONE_NEVER = frozenset({"bathroom", "wc", "corridor"})
#: where the front door goes (lower first)
ENTRANCE_PREFERENCE = {"lobby": 0, "corridor": 1, "living_room": 2, "open_office": 3, "kitchen": 4}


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
    if all(t in LONE_NEVER for t in out):  # bathrooms, WCs and corridors alone are never a whole building
        whole = [t for t in types if t not in LONE_NEVER]
        if whole:
            ww = np.array([float(config.room_weights.get(t, 0.0)) for t in whole])
            out[0] = whole[int(rng.choice(len(whole), p=ww / ww.sum()))]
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


def room_polygon(cells: list, t: float) -> list[tuple[float, float]] | None:
    """Clear interior of a room made of ``cells`` (wall centre-line rectangles, world metres): their
    union shrunk by half a wall thickness (mitred, so it stays rectilinear), canonical CCW order.
    None when the cells do not form one simply connected polygon."""
    union = unary_union([shp_box(*c) for c in cells])
    if not isinstance(union, ShpPolygon) or len(union.interiors):
        return None
    inner = union.buffer(-t / 2, join_style="mitre")
    if not isinstance(inner, ShpPolygon) or inner.is_empty or len(inner.interiors):
        return None
    poly = pg.canonical(list(inner.exterior.coords))
    if not pg.is_rectilinear(poly) or not pg.is_simple(poly):
        return None
    return poly


def _room_ok(poly, room_type: str, config: SceneConfig) -> bool:
    """The room's bounding box and area within ``room_sizes`` and every part of it at least
    ``MIN_WIDTH`` wide (no slivers or narrow necks)."""
    lo, hi, amin, amax = map(float, config.room_sizes[room_type])
    x0, y0, x1, y1 = pg.bounds(poly)
    w, h = x1 - x0, y1 - y0
    s, l = min(w, h), max(w, h)
    area = abs(pg.signed_area(poly))
    if s < lo - EPS or l > hi + EPS or area < amin * 0.85 or area > amax * 1.15:
        return False
    if room_type != "corridor" and l / s > 2.6:
        return False
    if room_type == "corridor" and len(poly) == 4 and s > 2.6:
        return False
    if len(poly) > 4:
        r = min(MIN_WIDTH, lo) / 2
        shp = ShpPolygon(poly)
        opened = shp.buffer(-r, join_style="mitre").buffer(r, join_style="mitre")
        if not isinstance(opened, ShpPolygon) or opened.area < area - 1e-3:
            return False
    return True


def adjacencies(rooms: list[Room], t: float) -> list[Adjacency]:
    """Pairs of rooms whose wall faces lie either side of one wall (``t`` apart, facing away from
    each other), with the shared interval along it; one record per shared wall segment."""
    out: list[Adjacency] = []
    walls = [r.walls() for r in rooms]
    for i in range(len(rooms)):
        for j in range(i + 1, len(rooms)):
            for wi in walls[i]:
                for wj in walls[j]:
                    if wi.axis != wj.axis or wi.inward == wj.inward:
                        continue
                    # the faces sit t apart with the wall between them: wi.coord - inward_i * t == wj.coord
                    if abs(wi.coord - wi.inward * t - wj.coord) > 1e-5:
                        continue
                    lo, hi = max(wi.lo, wj.lo), min(wi.hi, wj.hi)
                    if hi - lo > EPS:
                        coord = round((wi.coord + wj.coord) / 2, 6)
                        out.append(Adjacency(i, j, wi.axis, coord, round(lo, 6), round(hi, 6)))
    return out


def exterior_edges(room: Room, footprint, t: float) -> list[tuple[str, float, float, float]]:
    """(axis, centre-line coord, lo, hi) of the room's wall faces on the building's outer walls."""
    fx0, fy0, fx1, fy1 = footprint
    out = []
    for w in room.walls():
        centre = round(w.coord - w.inward * t / 2, 6)
        lines = (fx0, fx1) if w.axis == "x" else (fy0, fy1)
        if any(abs(centre - v) < 1e-5 for v in lines):
            out.append((w.axis, centre, w.lo, w.hi))
    return out


def _open_plan(types: list[str], e: Adjacency) -> bool:
    return {types[e.a], types[e.b]} <= OPEN_PLAN_TYPES and types[e.a] != types[e.b] \
        and e.hi - e.lo >= 1.5 + 2 * DOOR_MARGIN


def _spanning_connections(rng: np.random.Generator, n: int, types: list[str], adj: list[Adjacency],
                          min_len: float, config: SceneConfig, open_plan: bool = False) -> list[Adjacency] | None:
    usable = [e for e in adj if e.hi - e.lo >= min_len + 2 * DOOR_MARGIN]
    private = ("bathroom", "wc")
    keys = rng.uniform(size=len(usable)) + np.array(
        [1.0 * ((types[e.a] in private) + (types[e.b] in private)) - (2.0 if open_plan and _open_plan(types, e) else 0.0)
         for e in usable])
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
    pairs = {(e.a, e.b) for e in tree}
    extra = []
    for e in rest:
        if (e.a, e.b) in pairs or types[e.a] in private or types[e.b] in private:
            continue
        if rng.uniform() < config.extra_door_probability:
            extra.append(e)
            pairs.add((e.a, e.b))
    return tree + extra


def _make_opening(rng: np.random.Generator, e: Adjacency, types: list[str], config: SceneConfig,
                  height: float, open_plan: bool = False) -> Opening:
    if open_plan and _open_plan(types, e):  # open plan: the shared wall is gone but for two piers
        return Opening(kind="portal", rooms=(e.a, e.b), axis=e.axis, coord=e.coord, lo=round(e.lo + DOOR_MARGIN, 6),
                       hi=round(e.hi - DOOR_MARGIN, 6), sill=0.0, top=height, leaf=None)
    private = {"bathroom", "bedroom", "wc"} & {types[e.a], types[e.b]}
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


def _entrance(rng: np.random.Generator, rooms: list[Room], footprint, t: float,
              config: SceneConfig) -> Opening | None:
    """The building's front door: an exterior door (rooms ``(i, -1)``) in the lobby, corridor or
    living room (else any room but a bathroom or WC), its leaf closed and swinging into the room."""
    width = _uniform(rng, config.door_width)
    need = width + 2 * DOOR_MARGIN + 0.1
    ranked = sorted(rooms, key=lambda r: (r.type in ("bathroom", "wc"), ENTRANCE_PREFERENCE.get(r.type, 5), r.id))
    for room in ranked:
        edges = [e for e in exterior_edges(room, footprint, t) if e[3] - e[2] >= need]
        if not edges:
            continue
        axis, coord, lo, hi = edges[int(rng.integers(len(edges)))]
        start = lo + DOOR_MARGIN + float(rng.uniform(0.0, hi - lo - 2 * DOOR_MARGIN - width))
        o = Opening(kind="door", rooms=(room.id, -1), axis=axis, coord=coord, lo=round(start, 6),
                    hi=round(start + width, 6), sill=0.0, top=round(_uniform(rng, config.door_height), 3),
                    leaf=None)
        side = o.side_of(room)
        o.leaf = Leaf(open_deg=0.0, hinge="start" if rng.uniform() < 0.5 else "end", swing=side)
        return o
    return None


def _windows(rng: np.random.Generator, rooms: list[Room], footprint, t: float, sill: float, top: float,
             config: SceneConfig, taken: list[Opening] = ()) -> list[Opening]:
    out = []
    prob = {"bathroom": 0.5, "corridor": 0.35, "wc": 0.4}
    for i, room in enumerate(rooms):
        for axis, coord, e_lo, e_hi in exterior_edges(room, footprint, t):
            cuts = [(o.lo - 0.3, o.hi + 0.3) for o in taken if o.axis == axis and abs(o.coord - coord) < 1e-5
                    and o.lo < e_hi and o.hi > e_lo]
            for lo, hi in pg.subtract_intervals(e_lo, e_hi, cuts):
                if rng.uniform() >= config.window_probability * prob.get(room.type, 1.0):
                    continue
                length = hi - lo
                count = 1 + int(rng.integers(0, max(1, int(length // 2.8))))
                slot = length / count
                high = {"bathroom": 1.2, "kitchen": 1.05, "wc": 1.3}.get(room.type)  # above washbasin / worktop
                room_sill = max(sill, high) if high is not None and top - high >= 0.4 else sill
                for k in range(count):
                    width = min(_uniform(rng, config.window_width), slot - 2 * 0.25)
                    if width < config.window_width[0] * 0.999 or width < 0.3:
                        continue
                    c = lo + slot * (k + 0.5) + float(rng.uniform(-1, 1)) * (slot - width - 0.5) / 2 * 0.5
                    out.append(Opening(kind="window", rooms=(i, -1), axis=axis, coord=round(float(coord), 6),
                                       lo=c - width / 2, hi=c + width / 2, sill=room_sill, top=top, leaf=None))
    return out


def _notch(rng: np.random.Generator, cells_a: list, cells_b: list, t: float) -> tuple[list, list] | None:
    """Move a rectangle of room B next to a wall it shares with room A over to A (cells: wall
    centre-line rectangles, world metres): A becomes an L or T, B an L, U or notched room. None when
    the shared walls leave no room for a notch at least ``MIN_WIDTH`` wide on every side."""
    need = MIN_WIDTH + t
    cands = []
    for ca in cells_a:
        for ib, cb in enumerate(cells_b):
            for axis, sign, line in (("x", 1, ca[2]), ("x", -1, ca[0]), ("y", 1, ca[3]), ("y", -1, ca[1])):
                near = cb[0] if (axis, sign) == ("x", 1) else cb[2] if axis == "x" else cb[1] if sign == 1 else cb[3]
                if abs(near - line) > EPS:
                    continue
                lo = max(ca[1], cb[1]) if axis == "x" else max(ca[0], cb[0])
                hi = min(ca[3], cb[3]) if axis == "x" else min(ca[2], cb[2])
                if hi - lo >= need:
                    cands.append((ib, axis, sign, line, lo, hi))
    if not cands:
        return None
    ib, axis, sign, line, lo, hi = cands[int(rng.integers(len(cands)))]
    cb = cells_b[ib]
    depth = (cb[2] - cb[0]) if axis == "x" else (cb[3] - cb[1])
    blo, bhi = (cb[1], cb[3]) if axis == "x" else (cb[0], cb[2])
    d = _snap(float(rng.uniform(0.3, 0.65)) * depth)
    if d < need or depth - d < need:
        return None
    length = _snap(float(rng.uniform(0.35, 0.85)) * (hi - lo))
    length = max(length, _snap(need + GRID))
    if length > hi - lo:
        return None
    u = rng.uniform()
    start = lo if u < 0.35 else hi - length if u < 0.7 else _snap(float(rng.uniform(lo, hi - length)))
    end = round(start + length, 6)
    for gap in (start - blo, bhi - end):  # what is left of B beside the notch: nothing or a real room part
        if EPS < gap < need:
            return None
    c0, c1 = sorted((line, round(line + sign * d, 6)))
    if axis == "x":
        notch = (c0, start, c1, end)
        rest = [(cb[0], cb[1], cb[2], start), (cb[0], end, cb[2], cb[3]),
                (c1, start, cb[2], end) if sign == 1 else (cb[0], start, c0, end)]
    else:
        notch = (start, c0, end, c1)
        rest = [(cb[0], cb[1], start, cb[3]), (end, cb[1], cb[2], cb[3]),
                (start, c1, end, cb[3]) if sign == 1 else (start, cb[1], end, c0)]
    rest = [r for r in rest if r[2] - r[0] > EPS and r[3] - r[1] > EPS]
    return cells_a + [notch], cells_b[:ib] + rest + cells_b[ib + 1:]


def _reshape(rng: np.random.Generator, cells: list[list], types: list[str], t: float,
             config: SceneConfig) -> list[list]:
    """Notch rooms into each other along their shared walls (each pair with ``shape_probability``),
    keeping only notches after which both rooms still satisfy ``room_sizes``."""
    n = len(cells)
    pairs = [(i, j) for i in range(n) for j in range(n) if i != j]
    order = rng.permutation(len(pairs))
    done: set[frozenset] = set()
    notches = [0] * n
    for k in order:
        i, j = pairs[int(k)]
        if frozenset((i, j)) in done or notches[i] >= 2 or notches[j] >= 2:
            continue
        if rng.uniform() >= config.shape_probability:
            continue
        out = _notch(rng, cells[i], cells[j], t)
        if out is None:
            continue
        pa, pb = room_polygon(out[0], t), room_polygon(out[1], t)
        if pa is None or pb is None or not _room_ok(pa, types[i], config) or not _room_ok(pb, types[j], config):
            continue
        cells[i], cells[j] = out
        done.add(frozenset((i, j)))
        notches[i] += 1
        notches[j] += 1
    return cells


def plan_floor(rng: np.random.Generator, config: SceneConfig) -> FloorPlan:
    """Draw a floor plan (world frame, metres): a :class:`FloorPlan` of a :class:`Building`, its
    :class:`Room` records and their :class:`Opening` records (``to_dict()``: the spec's ``building``,
    ``rooms`` and ``openings``; ``materials`` are not yet assigned).

    The footprint is sliced into one cell per room; then neighbouring rooms are notched into each
    other along shared walls (:func:`_reshape`), so a room is a union of cells and its clear interior
    (``polygon``) a rectangle or an L, T, U, step or notched shape. Rooms carry
    ``id, type, rect, polygon, floor_z, height``; openings ``id, kind, rooms, axis, coord, from, to,
    sill, top, leaf``. Raises UserError when no valid plan is found in ``config.max_attempts`` draws
    (the room sizes cannot be satisfied by a building of that many rooms).

    ``config.building`` picks a home (this planner) or an office floor (:func:`office.plan_office`);
    "mix" draws an office with ``office_share`` unless the config narrows ``rooms`` or ``room_types``
    (the fields of homes), which asks for homes.
    """
    kind = config.building
    if kind == "mix":  # a config that narrows the home fields (rooms, room_types) asks for homes
        narrowed = tuple(config.rooms) != (1, 6) or tuple(config.room_types) != HOME_ROOM_TYPES
        kind = "office" if rng.uniform() < config.office_share and not narrowed else "home"
    if kind == "office":
        from .office import plan_office

        return plan_office(rng, config)
    n = int(rng.integers(config.rooms[0], config.rooms[1] + 1))
    t = round(_uniform(rng, config.wall_thickness), 3)
    height = round(_uniform(rng, config.ceiling_height), 3)
    open_plan = rng.uniform() < config.open_plan_probability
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
        base = [[cells_by[i]] for i in range(n)]
        if not all(_room_ok(pg.rect_polygon(_interior(c[0], t)), ty, config) for c, ty in zip(base, types)):
            continue
        shaped = _reshape(np.random.Generator(np.random.PCG64(rng.integers(2**63))), [list(c) for c in base],
                          types, t, config)
        conns = None
        for cells in (shaped, base):  # the notched plan, else the rectangles if its doors do not fit
            polys = [room_polygon(c, t) for c in cells]
            rooms = [Room(id=i, type=types[i], rect=pg.bounds(polys[i]), floor_z=0.0, height=height,
                          polygon=tuple(polys[i])) for i in range(n)]
            adj = adjacencies(rooms, t)
            conns = _spanning_connections(rng, n, types, adj, config.door_width[0], config, open_plan)
            if conns is not None:
                break
        if conns is None:
            continue
        break
    else:
        raise UserError(f"room_sizes: no floor plan of {n} rooms fits the given room_sizes after "
                        f"{config.max_attempts} attempts (widen room_sizes or change rooms)")
    openings = [_make_opening(rng, e, types, config, height, open_plan) for e in conns]
    ent_rng = np.random.Generator(np.random.PCG64(rng.integers(2**63)))  # its own stream: windows unchanged
    entrance = _entrance(ent_rng, rooms, footprint, t, config)
    if entrance is not None:
        openings.append(entrance)
    sill = round(_uniform(rng, config.window_sill), 3)
    top = round(min(_uniform(rng, config.window_top), height - 0.15), 3)
    openings += _windows(rng, rooms, footprint, t, sill, top, config, [o for o in openings if -1 in o.rooms])
    for k, o in enumerate(openings):
        o.id = k
    building = Building(footprint=tuple(float(v) for v in footprint), wall_thickness=t,
                        skirting_height=round(_uniform(rng, config.skirting_height), 3),
                        skirting_depth=float(config.skirting_depth), kind="home")
    vary_heights(np.random.Generator(np.random.PCG64(rng.integers(2**63))), rooms, openings, config)
    cut_corners(np.random.Generator(np.random.PCG64(rng.integers(2**63))), rooms, openings, t, config)
    add_structures(np.random.Generator(np.random.PCG64(rng.integers(2**63))), rooms, openings, t, config)
    slope_ceilings(np.random.Generator(np.random.PCG64(rng.integers(2**63))), rooms, config)
    return FloorPlan(building=building, rooms=rooms, openings=openings)


def vary_heights(rng: np.random.Generator, rooms: list[Room], openings: list[Opening], config: SceneConfig) -> None:
    """Give some rooms a ceiling height of their own (``ceiling_vary_probability``, in place, metres).
    Every door, portal and window already fits under the lowest ceiling ``config.ceiling_height``
    allows (validated); rooms joined by a full-height open-plan portal keep the building's height."""
    open_rooms = {r for o in openings if o.kind == "portal" and o.top >= rooms[o.rooms[0]].height - 1e-9
                  for r in o.rooms}
    for room in rooms:
        draw = rng.uniform(size=2)
        if room.id in open_rooms or draw[0] >= config.ceiling_vary_probability:
            continue
        lo, hi = config.ceiling_height
        room.height = round(float(lo + draw[1] * (hi - lo)), 3)


# ------------------------------------------------------------------------------------------------
# queries on a plan (used by placement, meshes, tests)
# ------------------------------------------------------------------------------------------------
def room_walls(room: Room) -> list[Wall]:
    """The interior wall faces of a room, one per axis-aligned polygon
    edge, as :class:`Wall` records (world metres; ``inward`` = +1/-1, the sign of the room side along
    the wall's normal axis; ``convex_lo``/``convex_hi``: whether its end corners are convex).

    Order: the polygon's (for a rectangle: south (y = y0), east (x = x1), north (y = y1), west (x = x0)).
    """
    return room.walls()


def opening_side(opening: Opening, room: Room) -> int:
    """+1 if ``room`` lies on the increasing-coordinate side of the opening's wall line, else -1."""
    return opening.side_of(room)
