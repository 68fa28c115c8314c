"""The furnisher of one room: draws a piece's parameters, proposes positions by its placement kind
and adds it where it fits.

World frame, metres, yaw in degrees about +Z (an object's local +Y is its front). Placement kinds:
"wall" pieces stand with their back to a wall facing the room (in the free intervals along the walls),
"corner" pieces in a convex corner, "free" pieces in the open floor, "wall_hung" pieces on a wall
(curtains at a window), "ceiling" pieces under the ceiling (over a table when there is one),
"on_surface" pieces on a placed piece's support surfaces. Every draw uses the room's furniture stream
(``rng``); a piece's quick size is checked first and its measured size (built parts) on commit.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import Polygon, box

from .asset_furniture import is_catalog, world_hull
from .config import SceneConfig
from .footprints import (
    FLAT,
    Placed,
    RoomState,
    fits,
    footprint_polygon,
    local_to_world_xy,
    norm_yaw,
    wall_yaw,
)
from .furnishing_rules import FRONT_FACING, SCREEN_HOSTS, UNDER_WINDOWS, placement_of
from .layout import opening_side, room_walls
from .meshes import furniture_size
from .polygons import subtract_intervals
from .records import Building, SceneObject

TRIES = 24  #: position draws per piece before giving up on it


class Furnisher:
    """Places single pieces in one room: ``place`` draws candidates by the piece's placement kind;
    ``s`` is the room's state (interior, keep-outs, placed pieces), ``rng`` its furniture stream."""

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
        yaw = norm_yaw(yaw)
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
            if not fits(self.s, poly, z, z + measured[2], region=region, parent=parent, flat=flat,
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
            if fits(self.s, poly, z, z + size[2], region=region, parent=parent, flat=flat,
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

    def _try_at(self, cat, params, size, xy, z, yaw, parent=None) -> Placed | None:
        poly = self._poly(cat, params, size, xy, yaw)
        if fits(self.s, poly, z, z + size[2], region=self.s.inner, parent=parent, flat=size[2] < FLAT):
            return self._commit(cat, params, size, xy, z, yaw, parent, region=self.s.inner, flat=size[2] < FLAT)
        return None
