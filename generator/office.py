"""Office floors: a corridor spine with rooms on both sides whose doors open onto it.

World frame: Z up, metres, the floor at z = 0. The footprint (wall centre lines) is ``length`` along x
and three bands deep along y: a south band of rooms, the corridor band, a north band of rooms. The
lobby takes the west end of the south and corridor bands (the front door is there); a WC closes the
corridor's east end; the south band east of the lobby and the whole north band are cut along x into
offices, open offices, meeting rooms and at most one kitchenette. Neighbouring band rooms may be
notched into each other (:func:`layout._reshape`) as in homes. Every band room has a door (an open
office: sometimes a portal) onto the corridor, or onto the lobby where it borders only the lobby; the
corridor opens onto the lobby through a wide portal.
"""

from __future__ import annotations

import numpy as np

from lenscope.errors import UserError

from . import layout as L
from . import polygons as pg
from .config import SceneConfig
from .records import Building, FloorPlan, Opening, Room
from .structures import add_structures, cut_corners, slope_ceilings

#: band room types of office floors and their relative frequency
BAND_WEIGHTS = {"office": 1.0, "open_office": 0.8, "meeting_room": 0.6, "kitchen": 0.35}
BAND_DEPTH = (4.5, 5.5)  #: depth of the room bands (wall centre lines), metres
CORRIDOR_WIDTH = (1.6, 2.4)  #: corridor band width (wall centre lines), metres


def _band(rng: np.random.Generator, x0: float, x1: float, depth: float, t: float, config: SceneConfig,
          kitchen_used: bool) -> list[tuple[str, float, float]] | None:
    """Cut the band [x0, x1] (centre lines) of ``depth`` into rooms: (type, xa, xb) or None."""
    out: list[tuple[str, float, float]] = []
    x = x0
    d = depth - t
    while x1 - x > 1e-6:
        types = [ty for ty in BAND_WEIGHTS if not (ty == "kitchen" and (kitchen_used or any(o[0] == "kitchen" for o in out)))]
        ranges = {}
        for ty in types:
            lo, hi, amin, amax = map(float, config.room_sizes[ty])
            wlo, whi = max(lo, amin / d, d / 2.6), min(hi, amax / d, d * 2.6)
            if d >= lo - 1e-6 and d <= hi + 1e-6 and whi > wlo:
                ranges[ty] = (wlo + t, whi + t)
        if not ranges:
            return None
        names = sorted(ranges)
        w = np.array([BAND_WEIGHTS[n] for n in names])
        ty = names[int(rng.choice(len(names), p=w / w.sum()))]
        wlo, whi = ranges[ty]
        rest = x1 - x
        if rest <= whi:  # the last room takes what is left, if it may
            if rest < wlo:
                if not out:
                    return None
                # give the leftover to the previous room when it can take it
                pty, pa, _pb = out[-1]
                if x1 - pa <= ranges.get(pty, (0.0, 0.0))[1] + 1e-6:
                    out[-1] = (pty, pa, x1)
                    return out
                return None
            out.append((ty, x, x1))
            return out
        width = L._snap(float(rng.uniform(wlo, min(whi, rest - wlo))) if rest - wlo > wlo else wlo)
        out.append((ty, x, round(x + width, 6)))
        x = round(x + width, 6)
    return out


def plan_office(rng: np.random.Generator, config: SceneConfig) -> FloorPlan:
    """Draw an office floor (world frame, metres) as a :class:`FloorPlan` (see the module docstring);
    UserError naming ``room_sizes`` when the office room sizes cannot fill the bands."""
    t = round(L._uniform(rng, config.wall_thickness), 3)
    height = round(L._uniform(rng, config.ceiling_height), 3)
    for _attempt in range(config.max_attempts):
        length = L._snap(L._uniform(rng, config.office_length))
        ds = L._snap(L._uniform(rng, BAND_DEPTH))
        dn = L._snap(L._uniform(rng, BAND_DEPTH))
        cw = L._snap(L._uniform(rng, CORRIDOR_WIDTH))
        yc0, yc1, depth = ds, round(ds + cw, 6), round(ds + cw + dn, 6)
        lobby_len = L._snap(float(rng.uniform(3.5, 6.5)))
        wc_len = L._snap(float(rng.uniform(1.8, 2.4)))
        if length - lobby_len - wc_len < 4.0:
            continue
        south = _band(rng, lobby_len, length, ds, t, config, False)
        if south is None:
            continue
        north = _band(rng, 0.0, length, dn, t, config, any(s[0] == "kitchen" for s in south))
        if north is None:
            continue
        types = ["lobby", "corridor", "wc"]
        cells = [[(0.0, 0.0, lobby_len, yc1)], [(lobby_len, yc0, round(length - wc_len, 6), yc1)],
                 [(round(length - wc_len, 6), yc0, length, yc1)]]
        for ty, xa, xb in south:
            types.append(ty)
            cells.append([(xa, 0.0, xb, yc0)])
        for ty, xa, xb in north:
            types.append(ty)
            cells.append([(xa, yc1, xb, depth)])
        base = [list(c) for c in cells]
        polys = [L.room_polygon(c, t) for c in base]
        if any(p is None for p in polys):
            continue
        if not all(L._room_ok(p, ty, config) for p, ty in zip(polys, types) if ty != "corridor"):
            continue
        if min(pg.bounds(polys[1])[3] - pg.bounds(polys[1])[1], 9.0) < float(config.room_sizes["corridor"][0]):
            continue
        band = [i for i in range(3, len(types))]
        shaped = _reshape_band(rng, base, types, band, t, config)
        plan = None
        for cs in (shaped, base):
            plan = _connect(rng, cs, types, t, height, config, (0.0, 0.0, length, depth))
            if plan is not None:
                break
        if plan is None:
            continue
        return plan
    raise UserError(f"room_sizes: no office floor fits the office room sizes after {config.max_attempts} attempts "
                    "(widen room_sizes of office, open_office, meeting_room, lobby, wc or change office_length)")


def _reshape_band(rng: np.random.Generator, cells: list, types: list[str], band: list[int], t: float,
                  config: SceneConfig) -> list:
    """Notch neighbouring band rooms into each other (``layout._reshape`` on the band rooms only)."""
    sub = [list(cells[i]) for i in band]
    sub = L._reshape(np.random.Generator(np.random.PCG64(rng.integers(2**63))), sub, [types[i] for i in band], t,
                     config)
    out = [list(c) for c in cells]
    for k, i in enumerate(band):
        out[i] = sub[k]
    return out


def _connect(rng: np.random.Generator, cells: list, types: list[str], t: float, height: float,
             config: SceneConfig, footprint) -> FloorPlan | None:
    """Rooms, doors onto the corridor (or lobby), the front door and windows; None when a band room
    has no wall on the corridor or lobby long enough for a door."""
    polys = [L.room_polygon(c, t) for c in cells]
    if any(p is None for p in polys):
        return None
    rooms = [Room(id=i, type=types[i], rect=pg.bounds(polys[i]), floor_z=0.0, height=height,
                  polygon=tuple(polys[i])) for i in range(len(types))]
    adj = L.adjacencies(rooms, t)
    need = config.door_width[0] + 2 * L.DOOR_MARGIN
    openings: list[Opening] = []
    lobby_corridor = [e for e in adj if {e.a, e.b} == {0, 1} and e.hi - e.lo >= need]
    if not lobby_corridor:
        return None
    e = max(lobby_corridor, key=lambda e: e.hi - e.lo)
    openings.append(Opening(kind="portal", rooms=(e.a, e.b), axis=e.axis, coord=e.coord,
                            lo=round(e.lo + L.DOOR_MARGIN, 6), hi=round(e.hi - L.DOOR_MARGIN, 6), sill=0.0,
                            top=round(L._uniform(rng, config.door_height), 3), leaf=None))
    for i in range(2, len(types)):
        onto = [e for e in adj if i in (e.a, e.b) and ({e.a, e.b} - {i}) <= {0, 1} and e.hi - e.lo >= need]
        if not onto:
            return None
        onto.sort(key=lambda e: (({e.a, e.b} - {i}).pop() != 1, -(e.hi - e.lo)))  # the corridor first
        e = onto[0]
        openings.append(L._make_opening(rng, e, types, config, height))
    ent_rng = np.random.Generator(np.random.PCG64(rng.integers(2**63)))
    entrance = L._entrance(ent_rng, rooms, footprint, t, config)
    if entrance is None:
        return None
    openings.append(entrance)
    sill = round(L._uniform(rng, config.window_sill), 3)
    top = round(min(L._uniform(rng, config.window_top), height - 0.15), 3)
    openings += L._windows(rng, rooms, footprint, t, sill, top, config, [o for o in openings if -1 in o.rooms])
    for k, o in enumerate(openings):
        o.id = k
    building = Building(footprint=tuple(float(v) for v in footprint), wall_thickness=t,
                        skirting_height=round(L._uniform(rng, config.skirting_height), 3),
                        skirting_depth=float(config.skirting_depth), kind="office")
    L.vary_heights(np.random.Generator(np.random.PCG64(rng.integers(2**63))), rooms, openings, config)
    cut_corners(np.random.Generator(np.random.PCG64(rng.integers(2**63))), rooms, openings, t, config)
    add_structures(np.random.Generator(np.random.PCG64(rng.integers(2**63))), rooms, openings, t, config)
    slope_ceilings(np.random.Generator(np.random.PCG64(rng.integers(2**63))), rooms, config)
    return FloorPlan(building=building, rooms=rooms, openings=openings)
