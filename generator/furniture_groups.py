"""Companion pieces placed with an anchor: nightstands beside a bed, chairs around a table (at its
``chair_slots`` where it has them), a chair in front of a desk, a coffee table before a sofa and a
screen on the wall it faces (or on a stand against that wall).

World frame, metres, yaw in degrees about +Z (an object's local +Y is its front).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .footprints import GAP, Placed, fits, front_dir, local_to_world_xy, wall_yaw
from .furnishing_rules import GROUPS, first_existing, placement_of
from .layout import room_walls
from .records import Wall

if TYPE_CHECKING:
    from .furnisher import Furnisher


def place_group(f: Furnisher, anchor: Placed) -> None:
    """Place the companion pieces of ``anchor`` (``GROUPS``: beside, around, in front, facing)."""
    for alts, arrangement in GROUPS.get(anchor.obj.category, []):
        cat = first_existing(alts, f.reg, f.s.room.type, any_room=True)
        if cat is None:
            continue
        if arrangement == "beside":
            _beside(f, anchor, cat)
        elif arrangement == "around":
            _around(f, anchor, cat)
        elif arrangement == "front":
            _front(f, anchor, cat)
        elif arrangement == "facing":
            _facing(f, anchor, cat)


def _facing(f: Furnisher, anchor: Placed, cat: str) -> None:
    """A screen on the wall the anchor faces (wall-hung) or on a sideboard against that wall."""
    a = anchor.obj
    fx, fy = front_dir(a.yaw_deg)
    walls = room_walls(f.s.room)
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
        params, size = f._sample(cat)
        kind = placement_of(f.reg[cat], params)
        if kind == "wall_hung":
            inset = f.cfg.wall_gap + 1e-4
            d = coord + inward * (inset + size[1] / 2)
            z = params.get("mount_z", 1.0)
            z = float(min(max(z, f.b.skirting_height + 0.05), f.s.room.height - 0.05 - size[2]))
            xy = (along, d) if axis == "y" else (d, along)
            poly = f._poly(cat, params, size, xy, wall_yaw(axis, inward))
            if fits(f.s, poly, z, z + size[2], region=f.s.hung):
                f._commit(cat, params, size, xy, z, wall_yaw(axis, inward), None, region=f.s.hung, flat=False)
                return
        else:
            stand = first_existing(("tv_stand", "sideboard"), f.reg, f.s.room.type, any_room=True)
            if stand is None:
                return
            sp, ss = f._sample(stand)
            cand = f._cand_wall(stand, sp, ss, wall=target, along=along)
            if cand is None:
                continue
            host = f._try_at(stand, sp, ss, cand[0], cand[1], cand[2])
            if host is None:
                continue
            surfs = f.reg[stand].surfaces(host.obj.params)
            if not surfs:
                return
            top = max(surfs, key=lambda s_: s_.z)
            x0, y0, x1, y1 = top.rect
            if size[0] <= x1 - x0 and size[1] <= y1 - y0:
                lx, ly = (x0 + x1) / 2, (y0 + y1) / 2
                xy = local_to_world_xy(host.obj.position, host.obj.yaw_deg, (lx, ly))
                z = host.obj.position[2] + top.z
                poly = f._poly(cat, params, size, xy, host.obj.yaw_deg)
                if fits(f.s, poly, z, z + size[2], region=f.s.hung, parent=host.obj.id):
                    f._commit(cat, params, size, xy, z, host.obj.yaw_deg, host.obj.id,
                                 region=f.s.hung, flat=False)
            return


def _beside(f: Furnisher, anchor: Placed, cat: str) -> None:
    params, size = f._sample(cat)
    a = anchor.obj
    c, yaw = a.position, a.yaw_deg
    for sign in (-1, 1):
        lx = sign * (anchor.size[0] / 2 + GAP + 0.01 + size[0] / 2)
        ly = -anchor.size[1] / 2 + size[1] / 2  # backs aligned
        xy = local_to_world_xy(c, yaw, (lx, ly))
        f._try_at(cat, params, size, xy, c[2], yaw)


def _around(f: Furnisher, anchor: Placed, cat: str) -> None:
    params, size = f._sample(cat)
    a = anchor.obj
    c, yaw = a.position, a.yaw_deg
    slots_fn = getattr(f.reg[a.category], "chair_slots", None)
    slots = slots_fn(a.params, offset=size[1] / 2 + 0.06) if slots_fn is not None else []
    if slots:
        for lx, ly, lyaw in slots:
            f._try_at(cat, params, size, local_to_world_xy(c, yaw, (lx, ly)), c[2], yaw + lyaw)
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
        f._try_at(cat, params, size, local_to_world_xy(c, yaw, local), c[2], cyaw)


def _front(f: Furnisher, anchor: Placed, cat: str) -> None:
    params, size = f._sample(cat)
    a = anchor.obj
    c, yaw = a.position, a.yaw_deg
    if cat == "coffee_table":
        ly = anchor.size[1] / 2 + 0.4 + size[1] / 2
        f._try_at(cat, params, size, local_to_world_xy(c, yaw, (0.0, ly)), c[2], yaw)
        return
    slots_fn = getattr(f.reg[a.category], "chair_slots", None)
    slots = slots_fn(a.params, offset=size[1] / 2 + 0.06) if slots_fn is not None else []
    cands = [(lx, ly, yaw + lyaw) for lx, ly, lyaw in slots] or [
        (0.0, anchor.size[1] / 2 + GAP + 0.05 + size[1] / 2, yaw + 180.0)]
    for lx, ly, cyaw in cands:
        for extra in (0.0, 0.2):
            ly2 = ly + (extra if ly >= 0 else -extra)
            if f._try_at(cat, params, size, local_to_world_xy(c, yaw, (lx, ly2)), c[2], cyaw):
                return
