"""Lived-in clutter: small objects on the support surfaces of placed furniture and boxes beside it.

World frame, metres, yaw in degrees about +Z. Runs after a room is furnished, on the room's own
clutter stream (``stage_rng(seed, "clutter", room_id)``), so more or less clutter never moves the
furniture. Supports:

- the ``surfaces`` of placed pieces (shelves, tables, desks, worktops, vanities, nightstands,
  sideboards; catalog hosts too), under the next surface above;
- soft tops: sofa and armchair seats, beds (the top of the built parts under the object's
  footprint, accepted only at seat / mattress level, so nothing lands on an arm or a pillow);
- the floor against a wall (storage boxes, toys).

Each object is a :class:`SceneObject` like any other (``parent`` = the supporting object, None on
the floor) and is checked with ``footprints.fits`` against the room, the keep-outs and every placed
object except its parent, so clutter never interpenetrates.
"""

from __future__ import annotations

import functools
import json

import numpy as np

from .footprints import Placed, fits, footprint_polygon, local_to_world_xy, wall_yaw
from .meshes import furniture_parts, furniture_size

#: what stands on which host (by host category); other hosts with surfaces get ``DEFAULT_CLUTTER``
HOST_CLUTTER: dict[str, tuple[str, ...]] = {
    "wall_shelf": ("book_row", "bottle", "cup", "vase", "storage_box", "book_stack"),
    "sideboard": ("book_stack", "bowl", "vase", "bottle", "storage_box", "book_row"),
    "office_cabinet": ("book_row", "storage_box", "cup", "book_stack"),
    "bookshelf": ("book_stack", "storage_box", "vase"),
    "nightstand": ("book_stack", "cup", "clothes", "bottle"),
    "desk": ("cup", "book_stack", "storage_box", "bottle", "book_row"),
    "dining_table": ("dish_stack", "cup", "bowl", "bottle", "vase"),
    "coffee_table": ("book_stack", "cup", "bowl", "vase", "toy"),
    "meeting_table": ("cup", "bottle", "book_stack"),
    "kitchen_counter": ("bottle", "cup", "dish_stack", "bowl", "storage_box"),
    "sink": ("bottle", "cup"),
    "reception_desk": ("cup", "book_stack", "storage_box"),
    "fridge": ("storage_box", "bottle"),
    "sofa": ("cushion", "cushion", "throw", "toy"),
    "armchair": ("cushion", "throw"),
    "bed": ("cushion", "throw", "clothes", "toy"),
}
DEFAULT_CLUTTER: tuple[str, ...] = ("cup", "bottle", "book_stack", "vase", "storage_box")
FLOOR_CLUTTER: tuple[str, ...] = ("storage_box", "toy")
#: hosts whose seat or mattress top carries clutter (found on the built parts)
SOFT_HOSTS = ("sofa", "armchair", "bed")
VARIANTS = 3  #: parameter sets per clutter category and room
#: most pieces of one category per room (others: ``CAP``); floor clutter at most ``FLOOR_CAP`` pieces
CAPS: dict[str, int] = {"cup": 6, "bottle": 6, "book_row": 8, "cushion": 6, "book_stack": 5, "dish_stack": 4}
CAP = 3
FLOOR_CAP = 2
FLOOR_ROOMS = ("bedroom", "living_room", "office", "open_office", "corridor", "meeting_room")


# ------------------------------------------------------------------------------------------------
# supports
# ------------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=256)
def _triangle_boxes(registry_id: int, category: str, key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from .meshes import _REGISTRIES

    parts = furniture_parts(_REGISTRIES[registry_id], category, json.loads(key))
    tri = np.concatenate([v[f] for _s, _so, _e, v, f, _sem in parts])  # (T, 3, 3) local
    return tri[:, :, :2].min(axis=1), tri[:, :, :2].max(axis=1), tri[:, :, 2].max(axis=1)


def top_under(registry: dict, category: str, params: dict, rect: tuple[float, float, float, float]) -> float:
    """Highest point (local z, metres) of a procedural piece's triangles whose plan boxes overlap
    ``rect`` (x0, y0, x1, y1, local metres): where something put there comes to rest."""
    furniture_parts(registry, category, params)  # registers the registry
    lo, hi, zmax = _triangle_boxes(id(registry), category, json.dumps(params, sort_keys=True, separators=(",", ":")))
    x0, y0, x1, y1 = rect
    m = (lo[:, 0] < x1) & (hi[:, 0] > x0) & (lo[:, 1] < y1) & (hi[:, 1] > y0)
    return float(zmax[m].max()) if m.any() else 0.0


def _soft_region(host: Placed) -> tuple[tuple[float, float, float, float], float] | None:
    """Local plan rect and the highest acceptable resting height on a sofa / armchair seat or a bed."""
    p = host.obj.params
    sx, sy, _sz = host.size
    cat = host.obj.category
    if cat in ("sofa", "armchair"):
        aw = 0.0 if p.get("arm_style") == "none" else float(p.get("arm_width", 0.15))
        back = float(p.get("back_thickness", 0.2))
        return (-sx / 2 + aw + 0.03, -sy / 2 + back + 0.02, sx / 2 - aw - 0.03, sy / 2 - 0.05), \
            float(p.get("seat_height", 0.45)) + 0.08
    if cat == "bed":
        level = float(p.get("frame_height", 0.3)) + float(p.get("mattress_thickness", 0.2)) + 0.12
        return (-sx / 2 + 0.06, -sy / 2 + 0.75, sx / 2 - 0.06, sy / 2 - 0.08), level
    return None


def _supports(f, host: Placed) -> list[tuple[tuple, float, float, bool]]:
    """(local rect, local z or None for soft tops, free height above, soft) of one host."""
    out = []
    if host.obj.category in SOFT_HOSTS and not host.obj.is_catalog:
        soft = _soft_region(host)
        if soft is not None and soft[0][2] - soft[0][0] > 0.2 and soft[0][3] - soft[0][1] > 0.2:
            out.append((soft[0], soft[1], 0.6, True))
        return out
    t = f.reg[host.obj.category]
    surfs = t.surfaces(host.obj.params)
    for s in surfs:
        x0, y0, x1, y1 = s.rect
        above = [s2.z for s2 in surfs if s2.z > s.z + 1e-6
                 and s2.rect[0] < x1 and s2.rect[2] > x0 and s2.rect[1] < y1 and s2.rect[3] > y0]
        clear = (min(above) - s.z - 0.04) if above else 0.6
        if hasattr(s, "clear"):
            clear = min(clear, s.clear - 0.04)
        out.append((s.rect, s.z, clear, False))
    return out


# ------------------------------------------------------------------------------------------------
# placing one object
# ------------------------------------------------------------------------------------------------
def place_on_host(f, rng: np.random.Generator, cat: str, host: Placed, params: dict | None = None,
                  tries: int = 6) -> Placed | None:
    """Put one piece of ``cat`` on a support of ``host`` (a random support, position and turn from
    ``rng``); None when it does not fit after ``tries`` draws."""
    supports = _supports(f, host)
    if not supports or cat not in f.reg:
        return None
    t = f.reg[cat]
    if params is None:
        params = t.sample_params(rng, room_type=f.s.room.type)
    size = furniture_size(f.reg, cat, params)
    ob = host.obj
    for _ in range(tries):
        rect, z, clear, soft = supports[int(rng.integers(len(supports)))]
        if size[2] > clear:
            continue
        yaw_local = 90.0 * int(rng.integers(4)) + float(rng.uniform(-25, 25))
        if cat in ("book_row", "microwave"):  # rows and appliances keep their back to the host's back
            yaw_local = float(rng.uniform(-3, 3))
        bx0, by0, bx1, by1 = footprint_polygon((0, 0), size[:2], yaw_local).bounds
        x0, y0, x1, y1 = rect
        if (x1 - x0) < (bx1 - bx0) or (y1 - y0) < (by1 - by0):
            continue
        lx = float(rng.uniform(x0 - bx0, x1 - bx1))
        ly = float(rng.uniform(y0 - by0, y1 - by1))
        if cat in ("book_row", "microwave"):
            ly = y0 - by0 + 0.005
        if soft:
            rest = top_under(f.reg, ob.category, ob.params, (lx + bx0, ly + by0, lx + bx1, ly + by1))
            if rest > z:
                continue
            z_local = rest
        else:
            z_local = z
        xy = local_to_world_xy(ob.position, ob.yaw_deg, (lx, ly))
        wz = ob.position[2] + z_local
        yaw = ob.yaw_deg + yaw_local
        poly = f._poly(cat, params, size, xy, yaw)
        if fits(f.s, poly, wz, wz + size[2], region=f.s.hung, parent=ob.id):
            return f._add(cat, params, size, xy, wz, yaw, ob.id)
    return None


def _place_on_floor(f, rng: np.random.Generator, cat: str, params: dict) -> Placed | None:
    """A box or toy on the floor, back to a wall, where nothing else stands."""
    from .layout import room_walls

    size = furniture_size(f.reg, cat, params)
    walls = room_walls(f.s.room)
    inset = f.b.skirting_depth + f.cfg.wall_gap + 1e-4
    for _ in range(6):
        w = walls[int(rng.integers(4))]
        if w.hi - w.lo < size[0] + 2 * inset:
            continue
        s = float(rng.uniform(w.lo + inset + size[0] / 2, w.hi - inset - size[0] / 2))
        d = w.coord + w.inward * (inset + size[1] / 2)
        xy = (s, d) if w.axis == "y" else (d, s)
        yaw = wall_yaw(w.axis, w.inward)
        z = f._floor_z()
        poly = f._poly(cat, params, size, xy, yaw)
        if fits(f.s, poly, z, z + size[2], region=f.s.inner):
            return f._add(cat, params, size, xy, z, yaw, None)
    return None


# ------------------------------------------------------------------------------------------------
# the pass
# ------------------------------------------------------------------------------------------------
def _allowed(f, cat: str) -> bool:
    t = f.reg.get(cat)
    return t is not None and f.s.room.type in t.rooms


def place_clutter(f, rng: np.random.Generator, count: int) -> list[Placed]:
    """Up to ``count`` clutter objects in the furnisher's room (see the module doc); returns them.

    Each category draws at most ``VARIANTS`` parameter sets per room and reuses them, so a room's
    cups are a few shapes built once (the mesh cache in ``meshes.furniture_parts``)."""
    hosts = [p for p in f.s.placed if p.obj.parent is None and _supports(f, p)]
    palette: dict[str, list[dict]] = {}

    def params_of(cat: str) -> dict:
        ps = palette.setdefault(cat, [])
        if len(ps) < VARIANTS and (not ps or rng.uniform() < 0.5):
            ps.append(f.reg[cat].sample_params(rng, room_type=f.s.room.type))
            return ps[-1]
        return ps[int(rng.integers(len(ps)))]

    out: list[Placed] = []
    failures = 0
    placed: dict[str, int] = {}
    on_floor = 0

    def capped(cat: str) -> bool:
        return placed.get(cat, 0) >= CAPS.get(cat, CAP)

    while len(out) < count and failures < max(8, count):
        if not hosts or rng.uniform() < 0.08:
            cats = [c for c in FLOOR_CLUTTER if _allowed(f, c) and not capped(c)]
            if on_floor >= FLOOR_CAP or f.s.room.type not in FLOOR_ROOMS:
                cats = []
            if not cats:
                failures += 1
                continue
            cat = cats[int(rng.integers(len(cats)))]
            p = _place_on_floor(f, rng, cat, params_of(cat))
        else:
            host = hosts[int(rng.integers(len(hosts)))]
            cats = [c for c in HOST_CLUTTER.get(host.obj.category, DEFAULT_CLUTTER) if _allowed(f, c) and not capped(c)]
            if not cats:
                failures += 1
                continue
            cat = cats[int(rng.integers(len(cats)))]
            p = place_on_host(f, rng, cat, host, params_of(cat))
        if p is None:
            failures += 1
        else:
            out.append(p)
            placed[p.obj.category] = placed.get(p.obj.category, 0) + 1
            on_floor += p.obj.parent is None
    return out
