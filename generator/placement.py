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

import numpy as np

from .config import SceneConfig
from .footprints import FLAT
from .furnisher import Furnisher
from .furnishing_rules import ESSENTIALS, HOME_ONLY, MULTIPLE, OFFICE_ESSENTIALS, first_existing
from .furniture_groups import place_group
from .keepouts import room_state
from .records import Building, FloorPlan, Opening, Room, SceneObject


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
    f = Furnisher(state, rng, registry, config, building, next_id, assets)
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
        cands = [c for c in alts if first_existing((c,), registry, rtype) is not None]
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
            place_group(f, p)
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
            place_group(f, p)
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
