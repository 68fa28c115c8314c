"""Fitted rooms: the pieces a room is built around rather than furnished with at random.

World frame, metres, yaw in degrees about +Z (an object's local +Y is its front). All draws use the
room's furniture stream (the furnisher's ``rng``). Every piece is checked like any other
(``footprints.fits``: room interior, keep-outs, every placed object whose height range overlaps).

- ``fit_kitchen``: one run of base cabinets along the longest free wall (worktop, sink, hob over an
  oven, a dishwasher front), a second run on the wall at its corner where there is room (L-shape),
  the fridge at the far end, wall cabinets above (split around windows and the hood), an extractor
  hood over the hob, a splashback between worktop and wall cabinets (its ``parent`` is the counter
  it stands on) and sometimes a microwave on the worktop;
- ``fit_desk_rows``: open offices get rows of desks back to back, each with an office chair;
- ``dress_windows``: radiators under windows, curtains or blinds at them;
- ``mirror_over``: a mirror on the wall above a washbasin.

Over 500 lines on purpose: the L runs, galleys, islands and bathroom fittings share one counter-run
arithmetic (depths, gaps, appliance slots) and its keep-out rules.
"""

from __future__ import annotations

import numpy as np

from .footprints import GAP, Placed, fits, local_to_world_xy, wall_yaw
from .furniture.base import r4
from .furniture_groups import place_group
from .layout import opening_side, room_walls
from .meshes import furniture_size
from .polygons import subtract_intervals
from .records import Opening, Wall

MIN_RUN = 0.9  #: shortest kitchen run, metres (two modules)
MAX_RUN = 4.2  #: longest single kitchen run, metres
#: room types whose windows get curtains (others: blinds); both where listed twice
CURTAIN_ROOMS = ("living_room", "bedroom", "lobby", "meeting_room", "office")
BLIND_ROOMS = ("kitchen", "bathroom", "wc", "open_office", "office", "meeting_room", "bedroom")


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------
def _along(wall: Wall, xy) -> float:
    return float(xy[0] if wall.axis == "y" else xy[1])


def _wall_xy(wall: Wall, along: float, depth_from_face: float) -> tuple[float, float]:
    d = wall.coord + wall.inward * depth_from_face
    return (along, d) if wall.axis == "y" else (d, along)


def _procedural(f, cat: str):
    """The procedural type of ``cat`` (a catalog registry wraps it as ``base``)."""
    t = f.reg[cat]
    return getattr(t, "base", None) or t


def _put(f, cat: str, params: dict, xy, z: float, yaw: float, *, parent: int | None = None, hung: bool = False,
         ignore_windows: bool = False) -> Placed | None:
    """Place a procedural piece at a given pose if its measured footprint fits (None otherwise)."""
    size = furniture_size(f.reg, cat, params)
    region = f.s.hung if hung else f.s.inner
    flat = size[2] < 0.03
    poly = f._poly(cat, params, size, xy, yaw)
    if not fits(f.s, poly, z, z + size[2], region=region, parent=parent, flat=flat, ignore_windows=ignore_windows):
        return None
    return f._add(cat, params, size, xy, z, yaw, parent)


def wall_windows(f, wall: Wall) -> list[Opening]:
    """The room's windows in ``wall`` (its interior face), in id order."""
    t = f.b.wall_thickness
    out = []
    for o in f.s.windows:
        face = o.coord + opening_side(o, f.s.room) * t / 2
        if o.axis == wall.axis and abs(face - wall.coord) < 1e-3:
            out.append(o)
    return out


# ------------------------------------------------------------------------------------------------
# kitchens
# ------------------------------------------------------------------------------------------------
def _counter_params(f, base: dict, width: float, *, sink: bool, hob: bool) -> dict:
    n = max(2, int(round(width / 0.6)))
    p = dict(base, width=r4(width - 1e-3), modules=n, drawer_modules=min(int(base["drawer_modules"]), n),
             sink=sink, hob=hob, oven=hob, sink_module=int(f.rng.integers(0, n)), hob_module=int(f.rng.integers(0, n)))
    p["dishwasher"] = bool(sink and n >= 3 and f.rng.uniform() < 0.7)
    return p


def fit_kitchen(f) -> Placed | None:
    """A fitted kitchen in the furnisher's room (see the module doc); returns the main counter run
    or None where no wall has a free stretch of ``MIN_RUN``."""
    if "kitchen_counter" not in f.reg:
        return None
    room = f.s.room
    inset = f.b.skirting_depth + f.cfg.wall_gap + 1e-4
    base = f.reg["kitchen_counter"].sample_params(f.rng, room_type=room.type)
    probe = (MIN_RUN, float(base["depth"]), float(base["height"]) + 0.35)
    cands = f._free_intervals(probe, inset, f._floor_z(), ignore_windows=True)
    if not cands:
        return None
    wall, a, b = max(cands, key=lambda c: c[2] - c[1])
    lo_corner = abs(a - (wall.lo + inset)) < 0.05
    hi_corner = abs(b - (wall.hi - inset)) < 0.05
    from_lo = lo_corner if lo_corner != hi_corner else bool(f.rng.uniform() < 0.5)
    fridge = None
    fp = fsize = None
    if "fridge" in f.reg:
        fp, fsize = f._sample("fridge")
    room_for_fridge = fsize is not None and (b - a) >= 1.2 + fsize[0] + 0.05
    run = min(b - a - (fsize[0] + 0.05 if room_for_fridge else 0.0), MAX_RUN)
    params = _counter_params(f, base, run, sink=True, hob=True)
    along = a + run / 2 + 1e-4 if from_lo else b - run / 2 - 1e-4
    size = furniture_size(f.reg, "kitchen_counter", params)
    yaw = wall_yaw(wall.axis, wall.inward)
    counter = _put(f, "kitchen_counter", params, _wall_xy(wall, along, inset + size[1] / 2), f._floor_z(), yaw,
                   ignore_windows=True)
    if counter is None:
        return None
    if room_for_fridge:
        fa = b - fsize[0] / 2 - 1e-4 if from_lo else a + fsize[0] / 2 + 1e-4
        cand = f._cand_wall("fridge", fp, fsize, wall=wall, along=fa)
        if cand is not None:
            fridge = f._try_at("fridge", fp, fsize, cand[0], cand[1], cand[2])
    _dress_run(f, counter, wall)
    if f.rng.uniform() < 0.75:
        if _second_run(f, counter, wall, base, from_lo, inset) is None and f.cfg.density == "dense":
            _galley_run(f, counter, wall, base, inset)
    if fridge is None and "fridge" in f.reg:
        f.place("fridge")
    if f.cfg.density == "dense":
        _island(f, counter, wall, base, inset)
    for _draw in range(6 if "kitchen_wall_cabinet" in f.reg else 0):  # windows over every run: another wall
        if f.counts.get("kitchen_wall_cabinet") or f.place("kitchen_wall_cabinet") is not None:
            break
    if "microwave" in f.reg and f.rng.uniform() < 0.6:
        from .clutter import place_on_host

        place_on_host(f, f.rng, "microwave", counter)
    return counter


def _second_run(f, counter: Placed, wall: Wall, base: dict, from_lo: bool, inset: float) -> Placed | None:
    """The other leg of an L: a run on the wall meeting ``wall`` at the corner the first run starts in."""
    corner = wall.lo if from_lo else wall.hi
    walls = [w for w in room_walls(f.s.room) if w.axis != wall.axis and abs(w.coord - corner) < 1e-6]
    if not walls:
        return None
    w2 = walls[0]
    depth = float(base["depth"])
    probe = (MIN_RUN, depth, float(base["height"]) + 0.35)
    near = wall.coord + wall.inward * (inset + counter.size[1])
    best = None
    for w, a, b in f._free_intervals(probe, inset, f._floor_z(), ignore_windows=True):
        if w.axis != w2.axis or abs(w.coord - w2.coord) > 1e-6:
            continue
        end = a if wall.inward > 0 else b
        if abs(end - near) < GAP + 0.08:
            best = (a, b)
    if best is None:
        return None
    a, b = best
    run = min(b - a, 3.0)
    if run < MIN_RUN + 0.3:
        return None
    return _plain_run(f, base, run, w2, a + run / 2 + 1e-4 if wall.inward > 0 else b - run / 2 - 1e-4, inset)


def _galley_run(f, counter: Placed, wall: Wall, base: dict, inset: float) -> Placed | None:
    """Where no L fits: a second run on the wall facing ``wall`` (a galley), when the aisle between
    the two runs stays at least 1.1 m wide."""
    depth = float(base["depth"])
    facing = [w for w in room_walls(f.s.room) if w.axis == wall.axis and w.inward == -wall.inward]
    probe = (MIN_RUN + 0.3, depth, float(base["height"]) + 0.35)
    best = None
    for w, a, b in f._free_intervals(probe, inset, f._floor_z(), ignore_windows=True):
        if w not in facing or abs(w.coord - wall.coord) - 2 * (inset + depth) < 1.1:
            continue
        if best is None or b - a > best[2] - best[1]:
            best = (w, a, b)
    if best is None:
        return None
    w2, a, b = best
    run = min(b - a, 3.0)
    return _plain_run(f, base, run, w2, (a + b) / 2, inset)


def _plain_run(f, base: dict, run: float, wall: Wall, along: float, inset: float) -> Placed | None:
    """A counter run of length ``run`` without sink or hob backed against ``wall``, centred at
    ``along``, dressed (:func:`_dress_run`) when it fits."""
    params = _counter_params(f, base, run, sink=False, hob=False)
    size = furniture_size(f.reg, "kitchen_counter", params)
    placed = _put(f, "kitchen_counter", params, _wall_xy(wall, along, inset + size[1] / 2), f._floor_z(),
                  wall_yaw(wall.axis, wall.inward), ignore_windows=True)
    if placed is not None:
        _dress_run(f, placed, wall)
    return placed


def _island(f, counter: Placed, wall: Wall, base: dict, inset: float) -> Placed | None:
    """A free-standing island facing the main run across a 1.1 m aisle, with bar stools on its far
    side, where the room leaves space for both (dense kitchens)."""
    depth = float(base["depth"]) + 0.1  # an overhang on the stools' side
    x0, y0, x1, y1 = f.s.room.rect
    lo, hi = (x0, x1) if wall.axis == "y" else (y0, y1)
    width = min(2.4, (hi - lo) * 0.5)
    if width < MIN_RUN:
        return None
    params = _counter_params(f, dict(base, depth=r4(depth)), width, sink=False, hob=False)
    size = furniture_size(f.reg, "kitchen_counter", params)
    off = inset + counter.size[1] + 1.1 + size[1] / 2
    yaw = wall_yaw(wall.axis, wall.inward) + 180.0  # its front (doors) faces the main run
    mid = _along(wall, counter.obj.position)
    island = None
    for along in (mid, (lo + hi) / 2):
        island = _put(f, "kitchen_counter", params, _wall_xy(wall, along, off), f._floor_z(), yaw)
        if island is not None:
            break
    if island is None or "stool" not in f.reg:
        return island
    n = int(f.rng.integers(2, 4))
    for k in range(n):
        sp, ss = f._sample("stool")
        lx = (k + 0.5) / n * size[0] - size[0] / 2
        xy = local_to_world_xy(island.obj.position, yaw, (lx, -(size[1] / 2 + GAP + ss[1] / 2)))
        f._try_at("stool", sp, ss, xy, f._floor_z(), yaw)
    return island


def _dress_run(f, counter: Placed, wall: Wall) -> None:
    """Wall cabinets, an extractor hood over the hob and a splashback above one counter run."""
    room, reg = f.s.room, f.reg
    p = counter.obj.params
    top = float(p["height"])
    s = _along(wall, counter.obj.position)
    half = float(p["width"]) / 2
    span = (s - half, s + half)
    yaw = counter.obj.yaw_deg
    hung_inset = f.cfg.wall_gap + 1e-4
    cab = reg["kitchen_wall_cabinet"].sample_params(f.rng, room_type=room.type) if "kitchen_wall_cabinet" in reg else None
    mount = max(float(cab["mount_z"]) if cab else 1.45, top + 0.5)
    cab_h = min(float(cab["height"]) if cab else 0.0, room.height - 0.05 - mount)
    windows = [(o.lo - 0.05, o.hi + 0.05) for o in wall_windows(f, wall) if o.sill < mount + cab_h and o.top > top]
    hood = None
    kc = _procedural(f, "kitchen_counter")
    _s, hob_i = kc._layout(p)
    if hob_i is not None and "extractor_hood" in reg:
        a, b = kc._module_x(p, hob_i)
        hx, hy = local_to_world_xy(counter.obj.position, yaw, ((a + b) / 2, 0.0))
        hc = hx if wall.axis == "y" else hy
        hp = reg["extractor_hood"].sample_params(f.rng, room_type=room.type)
        hz = max(mount, top + 0.6)
        hp["height"] = r4(max(min(float(hp["height"]), room.height - 0.04 - hz), float(hp["canopy"]) + 0.05))
        hs = furniture_size(reg, "extractor_hood", hp)
        if not any(c0 < hc + hs[0] / 2 and c1 > hc - hs[0] / 2 for c0, c1 in windows):
            hood = _put(f, "extractor_hood", hp, _wall_xy(wall, hc, hung_inset + hs[1] / 2), f._floor_z() + hz, yaw,
                        hung=True)
            if hood is not None:
                windows.append((hc - hs[0] / 2 - GAP - 0.005, hc + hs[0] / 2 + GAP + 0.005))
    if cab is not None and cab_h >= 0.3:
        for a, b in subtract_intervals(*span, windows):
            if b - a < 0.3:
                continue
            cp = dict(cab, width=r4(b - a - 2e-3), height=r4(cab_h), doors=max(1, int(round((b - a) / 0.5))),
                      mount_z=r4(mount))
            cs = furniture_size(reg, "kitchen_wall_cabinet", cp)
            _put(f, "kitchen_wall_cabinet", cp, _wall_xy(wall, (a + b) / 2, hung_inset + cs[1] / 2),
                 f._floor_z() + mount, yaw, hung=True)
    if "splashback" in reg:
        sp = reg["splashback"].sample_params(f.rng, room_type=room.type)
        tiles = [(o.lo - 0.02, o.hi + 0.02) for o in wall_windows(f, wall) if o.sill < mount and o.top > top]
        for a, b in subtract_intervals(*span, tiles):
            if b - a < 0.2:
                continue
            spp = _procedural(f, "splashback").fit(sp, width=b - a - 2e-3, height=mount - top - 0.003, mount_z=top)
            ss = furniture_size(reg, "splashback", spp)
            _put(f, "splashback", spp, _wall_xy(wall, (a + b) / 2, hung_inset + ss[1] / 2),
                 counter.obj.position[2] + top, yaw, parent=counter.obj.id, hung=True)


# ------------------------------------------------------------------------------------------------
# fuller walls
# ------------------------------------------------------------------------------------------------
#: tall or long pieces that line a room's free walls in dense rooms (drawn in turn, best first)
WALL_FILL: dict[str, tuple[str, ...]] = {
    "bedroom": ("wardrobe", "bookshelf", "sideboard", "wardrobe", "plant"),
    "living_room": ("bookshelf", "sideboard", "bookshelf", "plant", "bookshelf", "floor_lamp"),
    "office": ("bookshelf", "office_cabinet", "bookshelf", "plant", "coat_rack"),
    "open_office": ("office_cabinet", "bookshelf", "locker", "office_cabinet", "plant"),
    "meeting_room": ("office_cabinet", "sideboard", "bookshelf", "plant", "office_cabinet", "bookshelf"),
    "corridor": ("shoe_cabinet", "wardrobe", "bench", "sideboard", "bookshelf", "coat_rack"),
    "lobby": ("sideboard", "plant", "bench", "bookshelf", "sideboard", "plant", "coat_rack"),
    "kitchen": ("sideboard",),
}
#: the same for the rooms of office floors, where they differ from a home's
OFFICE_WALL_FILL: dict[str, tuple[str, ...]] = {
    "corridor": ("locker", "office_cabinet", "bench", "bookshelf", "locker", "plant", "office_cabinet"),
    "lobby": ("bench", "sideboard", "plant", "bookshelf", "locker", "plant", "coat_rack"),
}


def line_walls(f, limit: dict[str, int]) -> list[Placed]:
    """Dense rooms: storage along the free walls (``WALL_FILL`` of the room type, each category up
    to ``limit[cat]`` pieces in the room); returns what was placed."""
    room = f.s.room
    out = []
    fill = OFFICE_WALL_FILL.get(room.type) if f.b.kind == "office" else None
    for cat in fill or WALL_FILL.get(room.type, ()):
        if cat not in f.reg or room.type not in f.reg[cat].rooms or f.counts.get(cat, 0) >= limit.get(cat, 2):
            continue
        for _draw in range(2):
            p = f.place(cat)
            if p is not None:
                out.append(p)
                break
    return out


# ------------------------------------------------------------------------------------------------
# open offices
# ------------------------------------------------------------------------------------------------
def fit_desk_rows(f) -> list[Placed]:
    """Rows of desks back to back across the room's long axis, an office chair at each; returns the desks."""
    if "desk" not in f.reg:
        return []
    room = f.s.room
    x0, y0, x1, y1 = room.rect
    long_x = (x1 - x0) >= (y1 - y0)
    L, S = (x1 - x0, y1 - y0) if long_x else (y1 - y0, x1 - x0)
    dp = f.reg["desk"].sample_params(f.rng, room_type=room.type)
    dp = dict(dp, width=r4(min(float(dp["width"]), 1.6)))
    dsize = furniture_size(f.reg, "desk", dp)
    dw, dd = dsize[0], dsize[1]
    pitch = 2 * dd + 2 * 0.85 + 1.0  # two desks, two chair zones, an aisle
    rows = max(1, int((S - 0.6) // pitch))
    per_row = int((L - 1.6) // (dw + 0.05))
    if per_row < 2:
        return []
    desks = []
    for r in range(rows):
        c = -S / 2 + S * (r + 0.5) / rows  # row centre line, across
        for k in range(per_row):
            u = -(per_row * (dw + 0.05)) / 2 + (k + 0.5) * (dw + 0.05)
            for side in (-1, 1):
                v = c + side * (dd / 2 + GAP / 2 + 0.01)
                cx, cy = ((x0 + x1) / 2 + u, (y0 + y1) / 2 + v) if long_x else ((x0 + x1) / 2 + v, (y0 + y1) / 2 + u)
                # front (+Y local) away from the row's centre line
                yaw = (0.0 if side > 0 else 180.0) if long_x else (270.0 if side > 0 else 90.0)
                p = _put(f, "desk", dp, (cx, cy), f._floor_z(), yaw)
                if p is not None:
                    desks.append(p)
                    place_group(f, p)
    return desks


# ------------------------------------------------------------------------------------------------
# windows and washbasins
# ------------------------------------------------------------------------------------------------
def dress_windows(f, probability: float) -> None:
    """Per window: a radiator under it (often), then curtains or blinds at it, each with ``probability``."""
    room, reg = f.s.room, f.reg
    t = f.b.wall_thickness
    for o in f.s.windows:
        side = opening_side(o, room)
        face = o.coord + side * t / 2
        wall = Wall(axis=o.axis, coord=face, lo=o.lo, hi=o.hi, inward=side)
        yaw = wall_yaw(o.axis, side)
        mid = (o.lo + o.hi) / 2
        rad_top = 0.0
        if "radiator" in reg and o.sill >= 0.45 and f.rng.uniform() < probability * 0.8:
            rp = reg["radiator"].sample_params(f.rng, room_type=room.type)
            rp = _procedural(f, "radiator").fit(rp, width=min(o.hi - o.lo, float(rp["width"]) + 0.4), height=min(float(rp["height"]),
                                     o.sill - 0.08))
            rs = furniture_size(reg, "radiator", rp)
            inset = f.b.skirting_depth + f.cfg.wall_gap + 1e-4
            if _put(f, "radiator", rp, _wall_xy(wall, mid, inset + rs[1] / 2), f._floor_z(), yaw) is not None:
                rad_top = rs[2]
        if f.rng.uniform() >= probability:
            continue
        curtains = "curtains" in reg and room.type in CURTAIN_ROOMS
        blinds = "blinds" in reg and room.type in BLIND_ROOMS
        if curtains and blinds:
            curtains = bool(f.rng.uniform() < 0.5)
        if curtains:
            _hang_curtains(f, o, wall, yaw, rad_top)
        elif blinds:
            _hang_blinds(f, o, wall, yaw)


def _hang_curtains(f, o: Opening, wall: Wall, yaw: float, rad_top: float) -> Placed | None:
    room, reg = f.s.room, f.reg
    cp = reg["curtains"].sample_params(f.rng, room_type=room.type)
    cp["closed"] = r4(f.rng.uniform(0.25, 0.5))  # half drawn: lived-in rooms rarely have them fully open
    top = min(o.top + 0.2, room.height - 0.04)
    width = (o.hi - o.lo) + float(f.rng.uniform(0.2, 0.6))
    bottoms = ([0.02] if f.rng.uniform() < 0.6 else []) + [max(o.sill - 0.1, f.b.skirting_height + 0.02, rad_top + 0.03)]
    inset = f.cfg.wall_gap + 0.04 + 1e-4  # clear of the window sill board
    for bottom in bottoms:
        p = _procedural(f, "curtains").fit(cp, width=width, height=top - bottom, mount_z=bottom)
        size = furniture_size(reg, "curtains", p)
        placed = _put(f, "curtains", p, _wall_xy(wall, (o.lo + o.hi) / 2, inset + size[1] / 2), f._floor_z() + bottom,
                      yaw, hung=True, ignore_windows=True)
        if placed is not None:
            return placed
    return None


def _hang_blinds(f, o: Opening, wall: Wall, yaw: float) -> Placed | None:
    room, reg = f.s.room, f.reg
    bp = reg["blinds"].sample_params(f.rng, room_type=room.type)
    top = min(o.top + 0.12, room.height - 0.04)
    height = (top - o.top) + 0.06 + float(bp["lowered"]) * (o.top - o.sill)
    p = _procedural(f, "blinds").fit(bp, width=(o.hi - o.lo) + 0.1, height=height, mount_z=top - height)
    size = furniture_size(reg, "blinds", p)
    inset = f.cfg.wall_gap + 0.04 + 1e-4
    return _put(f, "blinds", p, _wall_xy(wall, (o.lo + o.hi) / 2, inset + size[1] / 2), f._floor_z() + top - height,
                yaw, hung=True, ignore_windows=True)


def hang_above(f, host: Placed, cat: str, params: dict, gap: float, offset: float = 0.0) -> Placed | None:
    """A wall-hung piece on the wall behind a wall-backed ``host``, ``offset`` metres along it from
    the host's centre, its underside ``gap`` metres above the host's top (procedural hosts only)."""
    if host.obj.is_catalog or cat not in f.reg:
        return None
    room = f.s.room
    size = furniture_size(f.reg, cat, params)
    z = min(host.size[2] + gap, room.height - 0.05 - size[2])
    if z < host.size[2] + 0.02:
        return None
    yaw = host.obj.yaw_deg
    back = local_to_world_xy(host.obj.position, yaw, (offset, -host.size[1] / 2))
    th = np.radians(yaw)
    fx, fy = -np.sin(th), np.cos(th)
    off = size[1] / 2 - (f.b.skirting_depth + 1e-4) + 2e-4  # from the host's back (skirting inset) to the wall gap
    xy = (back[0] + fx * off, back[1] + fy * off)
    return _put(f, cat, params, xy, host.obj.position[2] + z, yaw, hung=True)


def mirror_over(f, basin: Placed) -> Placed | None:
    """A mirror on the wall above a washbasin, centred on it, its underside 0.2-0.35 m over the basin's top."""
    if "mirror" not in f.reg:
        return None
    mp = f.reg["mirror"].sample_params(f.rng, room_type=f.s.room.type)
    mp = dict(mp, width=r4(min(float(mp["width"]), basin.size[0])))
    return hang_above(f, basin, "mirror", mp, float(f.rng.uniform(0.2, 0.35)))


#: wall-backed pieces that get art (or a shelf) on the wall above them in dense rooms
ART_HOSTS: dict[str, tuple[str, ...]] = {
    "sofa": ("picture_frame",), "bed": ("picture_frame",), "sideboard": ("picture_frame", "wall_shelf", "tv"),
    "desk": ("wall_shelf", "picture_frame"), "nightstand": ("picture_frame",),
    "office_cabinet": ("picture_frame", "wall_shelf"), "armchair": ("picture_frame",),
}


def decorate_walls(f, probability: float) -> list[Placed]:
    """Art over sofas, beds and sideboards, shelves over desks: one or two pieces above each
    wall-backed host of ``ART_HOSTS``, each host with ``probability``."""
    out = []
    for host in [p for p in f.s.placed if p.obj.category in ART_HOSTS and p.obj.parent is None]:
        if f.rng.uniform() >= probability:
            continue
        opts = [c for c in ART_HOSTS[host.obj.category] if c in f.reg]
        if not opts:
            continue
        cat = opts[int(f.rng.integers(len(opts)))]
        params = f.reg[cat].sample_params(f.rng, room_type=f.s.room.type)
        if cat == "tv" and params.get("variant") != "wall":
            continue
        w = float(params.get("width", params.get("screen_width", 0.5)))
        pair = cat == "picture_frame" and host.size[0] > 2.2 * w + 0.2 and f.rng.uniform() < 0.6
        if cat == "picture_frame":  # one large canvas, or a pair, sized to the piece below
            new_w = min(1.6, host.size[0] * (float(f.rng.uniform(0.3, 0.45)) if pair else float(f.rng.uniform(0.5, 0.8))))
            h = float(params["height"]) * new_w / max(w, 1e-6)
            params = dict(params, width=r4(new_w), height=r4(min(max(h, 0.3), 1.2)))
        elif cat == "wall_shelf":
            params = dict(params, width=r4(min(w, host.size[0] * 0.8)))
        gap = float(f.rng.uniform(0.15, 0.35))
        for off in ((-0.25, 0.25) if pair else (0.0,)):
            p = hang_above(f, host, cat, params, gap, off * host.size[0])
            if p is not None:
                out.append(p)
    return out




def screen_wall(f) -> Placed | None:
    """A wall-mounted screen in a meeting room (a few draws of the TV's wall variant)."""
    if "tv" not in f.reg or f.counts.get("tv"):
        return None
    for _draw in range(4):
        params = f.reg["tv"].sample_params(f.rng, room_type=f.s.room.type)
        if params.get("variant") == "wall":
            return f.place("tv", params, furniture_size(f.reg, "tv", params))
    return None


def lay_rugs(f, count: int) -> list[Placed]:
    """Up to ``count`` rugs on the open floor (largest size that fits, shrunk in steps), where the
    furniture left room; rugs may lie on walkable paths."""
    if "rug" not in f.reg or f.s.room.type not in f.reg["rug"].rooms:
        return []
    x0, y0, x1, y1 = f.s.room.rect
    along = 0.0 if (x1 - x0) >= (y1 - y0) else 90.0  # a corridor's runner lies along it
    out = []
    for _k in range(count):
        params = f.reg["rug"].sample_params(f.rng, room_type=f.s.room.type)
        done = None
        for scale in (1.0, 0.8, 0.65, 0.5):
            p = dict(params, width=r4(float(params["width"]) * scale), depth=r4(float(params["depth"]) * scale))
            for _ in range(6):  # around the room centre, where people walk and stand
                xy = (float((x0 + x1) / 2 + f.rng.normal(0, 0.15 * (x1 - x0))),
                      float((y0 + y1) / 2 + f.rng.normal(0, 0.15 * (y1 - y0))))
                yaw = 90.0 * int(f.rng.integers(2))
                done = _put(f, "rug", p, xy, f._floor_z(), along if f.s.room.type == "corridor" else yaw)
                if done is not None:
                    break
            if done is not None:
                out.append(done)
                break
    return out
