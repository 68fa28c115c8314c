"""Kitchen: kitchen_counter (cabinet run with worktop, sink, hob, oven and dishwasher), kitchen_wall_cabinet, fridge.

The counter's parts carry their own classes: carcass and fronts ``cabinet``, worktop ``counter``,
basin and tap ``sink``, hob, oven and dishwasher ``appliance``.
"""

from __future__ import annotations

from . import _geometry as g
from .base import METAL, WOOD, FurnitureType, Part, Surface, choice, register, uniform
from .storage import FRONT, HANDLES, case_parts, fronts

CASE = WOOD + ("metal_painted", "plastic")
WORKTOP = ("wood_oak", "wood_walnut", "marble", "concrete", "tiles", "metal_brushed", "plastic")


@register
class KitchenCounter(FurnitureType):
    """A run of base cabinets with a worktop; optional sink (basin let into the top, tap) and hob."""

    name = "kitchen_counter"
    semantic = "counter"
    placement = "wall"
    rooms = ("kitchen",)
    slots = {"body": CASE, "fronts": CASE, "handles": METAL + ("wood_oak",), "worktop": WORKTOP,
             "plinth": CASE + ("metal_brushed",), "sink": ("metal_brushed", "metal_chrome", "ceramic"),
             "tap": ("metal_chrome", "metal_brushed"), "hob": ("ceramic", "metal_brushed", "metal_painted"),
             "oven": ("metal_brushed", "metal_painted"), "oven_glass": ("glass",)}
    max_triangles = 2500

    def _sample(self, rng, room_type):
        w = uniform(rng, 1.2, 3.6)
        n = max(2, int(round(w / 0.6)))
        sink = bool(rng.uniform() < 0.7)
        hob = bool(rng.uniform() < 0.6) and (n >= 3 or not sink)
        return {
            "width": w, "depth": uniform(rng, 0.6, 0.66), "height": uniform(rng, 0.88, 0.94),
            "worktop_thickness": uniform(rng, 0.02, 0.05), "plinth_height": uniform(rng, 0.08, 0.15),
            "modules": n, "drawer_modules": int(rng.integers(0, n + 1)), "handle": choice(rng, HANDLES),
            "sink": sink, "sink_module": int(rng.integers(0, n)), "sink_double": bool(rng.uniform() < 0.3),
            "hob": hob, "hob_module": int(rng.integers(0, n)), "tap_height": uniform(rng, 0.2, 0.35),
            "oven": bool(hob and rng.uniform() < 0.7),
            "dishwasher": bool(n >= 3 and rng.uniform() < 0.6),
        }

    def _layout(self, p):
        """Module index of the sink and of the hob (distinct when both exist)."""
        n = p["modules"]
        s = p["sink_module"] % n if p["sink"] else None
        h = p["hob_module"] % n if p["hob"] else None
        if s is not None and h is not None and h == s:
            h = (s + 2) % n if n > 2 else None if n == 1 else (s + 1) % n
        return s, h

    def _dishwasher(self, p):
        """Module of the dishwasher front (beside the sink, never the sink or hob module), or None."""
        if not p.get("dishwasher", False):
            return None
        s, h = self._layout(p)
        n = p["modules"]
        for i in ((s + 1) % n if s is not None else 0, (s - 1) % n if s is not None else n - 1):
            if i not in (s, h):
                return i
        return None

    def _module_x(self, p, i):
        w, n = p["width"], p["modules"]
        return -w / 2 + w * i / n, -w / 2 + w * (i + 1) / n

    def _sink_rect(self, p, i):
        a, b = self._module_x(p, i)
        d = p["depth"]
        margin = 0.05
        return a + margin, -d / 2 + 0.1, b - margin, d / 2 - 0.08

    @staticmethod
    def _oven(a: float, b: float, z0: float, z1: float, y_front: float) -> list:
        """Built-in oven front for the module [a, b]: control strip, door, bar handle; glass window last."""
        yb, yp = y_front - FRONT, y_front - 0.025
        g_ = 0.004
        zc = z1 - 0.1
        door_top = zc - g_
        return [g.box(a + g_, b - g_, yb, yp, zc, z1 - g_),
                g.box(a + g_, b - g_, yb, yp - 0.004, z0 + g_, door_top),
                g.box(a + 0.08, b - 0.08, yp, y_front, door_top - 0.05, door_top - 0.03),
                g.box(a + 0.07, b - 0.07, yp - 0.004, yp, z0 + 0.12, door_top - 0.1)]

    def footprint(self, p):
        s, _ = self._layout(p)
        h = p["height"] + (p["tap_height"] if s is not None else 0.0)
        return (p["width"], p["depth"], h)

    def _build(self, p):
        w, d, h = p["width"], p["depth"], p["height"]
        tt, ph = p["worktop_thickness"], p["plinth_height"]
        zt = h - tt
        n = p["modules"]
        s, hob = self._layout(p)
        body = g.box(-w / 2, w / 2, -d / 2, d / 2 - FRONT - 0.02, ph, zt)
        plinth = g.box(-w / 2, w / 2, -d / 2, d / 2 - FRONT - 0.07, 0.0, ph)
        panels, knobs, oven, dish = [], [], [], []
        dw = self._dishwasher(p)
        for i in range(n):
            a, b = self._module_x(p, i)
            if i == hob and p.get("oven", False):
                oven += self._oven(a, b, ph, zt, d / 2 - 0.02)
                continue
            if i == dw:  # integrated dishwasher: one flush front with a control strip and a bar handle
                yb, yp = d / 2 - 0.02 - FRONT, d / 2 - 0.02 - 0.025
                dish += [g.box(a + 0.004, b - 0.004, yb, yp, ph + 0.004, zt - 0.004),
                         g.box(a + 0.08, b - 0.08, yp, d / 2 - 0.02, zt - 0.07, zt - 0.05)]
                continue
            drawers = i < p["drawer_modules"] and i != s
            nd = 3 if drawers else (2 if b - a > 0.7 else 1)
            pa, kn = fronts(a, b, ph, zt, d / 2 - 0.02, nd, drawers, p["handle"])
            panels += pa
            knobs += kn
        parts = [Part("body", body, "body", semantic="cabinet"), Part("plinth", plinth, "plinth", semantic="cabinet"),
                 Part("fronts", g.merge(panels), "fronts", semantic="cabinet")]
        if knobs:
            parts.append(Part("handles", g.merge(knobs), "handles", semantic="cabinet"))
        if oven:
            parts.append(Part("oven", g.merge(oven[:-1]), "oven", semantic="appliance"))
            parts.append(Part("oven_glass", oven[-1], "oven_glass", solid=False, semantic="appliance"))
        if dish:
            parts.append(Part("dishwasher", g.merge(dish), "oven", semantic="appliance"))
        # worktop: full slab, or four strips around the sink opening
        if s is None:
            top = [g.box(-w / 2, w / 2, -d / 2, d / 2, zt, h)]
        else:
            x0, y0, x1, y1 = self._sink_rect(p, s)
            top = [g.box(-w / 2, x0, -d / 2, d / 2, zt, h), g.box(x1, w / 2, -d / 2, d / 2, zt, h),
                   g.box(x0, x1, -d / 2, y0, zt, h), g.box(x0, x1, y1, d / 2, zt, h)]
            depth = 0.18
            wall = 0.01
            basin = [g.box(x0, x1, y0, y1, zt - depth, zt - depth + wall),
                     g.box(x0, x0 + wall, y0, y1, zt - depth + wall, h),
                     g.box(x1 - wall, x1, y0, y1, zt - depth + wall, h),
                     g.box(x0 + wall, x1 - wall, y0, y0 + wall, zt - depth + wall, h),
                     g.box(x0 + wall, x1 - wall, y1 - wall, y1, zt - depth + wall, h)]
            if p["sink_double"] and x1 - x0 > 0.5:
                xm = (x0 + x1) / 2
                basin.append(g.box(xm - wall / 2, xm + wall / 2, y0 + wall, y1 - wall, zt - depth + wall, h))
            parts.append(Part("sink", g.merge(basin), "sink", semantic="sink"))
            cx = (x0 + x1) / 2
            th = p["tap_height"]
            tap = [g.cylinder(cx, -d / 2 + 0.05, h, h + th, 0.015, sections=8),
                   g.box(cx - 0.012, cx + 0.012, -d / 2 + 0.05, -d / 2 + 0.05 + 0.18, h + th - 0.03, h + th)]
            parts.append(Part("tap", g.merge(tap), "tap", semantic="sink"))
        parts.append(Part("worktop", g.merge(top), "worktop"))
        if hob is not None:
            a, b = self._module_x(p, hob)
            cx = (a + b) / 2
            hw = min(0.58, b - a - 0.04)
            parts.append(Part("hob", g.box(cx - hw / 2, cx + hw / 2, -0.25, 0.25, h - 0.004, h), "hob",
                              semantic="appliance"))
        return parts

    def surfaces(self, p):
        d, h = p["depth"], p["height"]
        s, hob = self._layout(p)
        out = []
        for i in range(p["modules"]):
            if i in (s, hob):
                continue
            a, b = self._module_x(p, i)
            out.append(Surface(z=h, rect=(a + 0.02, -d / 2 + 0.03, b - 0.02, d / 2 - 0.03)))
        return out


@register
class KitchenWallCabinet(FurnitureType):
    """Wall-hung kitchen cabinets (one run); ``mount_z`` is the suggested height of its underside."""

    name = "kitchen_wall_cabinet"
    semantic = "cabinet"
    placement = "wall_hung"
    rooms = ("kitchen",)
    slots = {"body": CASE, "fronts": CASE + ("glass",), "handles": METAL + ("wood_oak",)}
    max_triangles = 1500

    def _sample(self, rng, room_type):
        w = uniform(rng, 0.6, 2.4)
        return {
            "width": w, "depth": uniform(rng, 0.3, 0.37), "height": uniform(rng, 0.6, 0.9),
            "doors": int(rng.integers(max(1, int(w / 0.6)), max(2, int(w / 0.4)) + 1)),
            "handle": choice(rng, HANDLES), "lift_up": bool(rng.uniform() < 0.3),
            "mount_z": uniform(rng, 1.4, 1.55),
        }

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, d, h = p["width"], p["depth"], p["height"]
        body = g.box(-w / 2, w / 2, -d / 2, d / 2 - FRONT, 0.0, h)
        if p["lift_up"]:
            panels, knobs = fronts(-w / 2, w / 2, 0.0, h, d / 2, 2 if h > 0.7 else 1, True, p["handle"])
        else:
            panels, knobs = fronts(-w / 2, w / 2, 0.0, h, d / 2, p["doors"], False, p["handle"])
        return case_parts(body, panels, knobs)


@register
class Fridge(FurnitureType):
    name = "fridge"
    semantic = "refrigerator"
    placement = "wall"
    rooms = ("kitchen",)
    slots = {"body": ("metal_brushed", "metal_painted", "plastic"), "doors": ("metal_brushed", "metal_painted", "plastic"),
             "handles": ("metal_chrome", "metal_brushed", "plastic")}
    max_triangles = 600

    def _sample(self, rng, room_type):
        variant = choice(rng, ["single", "top_freezer", "bottom_freezer", "side_by_side", "under_counter"])
        if variant == "under_counter":
            w, h = uniform(rng, 0.55, 0.6), uniform(rng, 0.82, 0.88)
        elif variant == "side_by_side":
            w, h = uniform(rng, 0.85, 0.95), uniform(rng, 1.75, 1.85)
        else:
            w, h = uniform(rng, 0.55, 0.75), uniform(rng, 1.5, 2.0)
        return {"variant": variant, "width": w, "depth": uniform(rng, 0.6, 0.72), "height": h,
                "freezer_fraction": uniform(rng, 0.28, 0.4), "plinth": uniform(rng, 0.0, 0.06)}

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, d, h = p["width"], p["depth"], p["height"]
        v = p["variant"]
        ph = p["plinth"]
        body = [g.rounded_box(-w / 2, w / 2, -d / 2, d / 2 - FRONT, ph, h, 0.015, axis="z")]
        if ph > 0.005:
            body.append(g.box(-w / 2 + 0.03, w / 2 - 0.03, -d / 2 + 0.05, d / 2 - FRONT - 0.03, 0.0, ph))
        f = p["freezer_fraction"]
        if v in ("single", "under_counter"):
            panels, knobs = fronts(-w / 2, w / 2, ph, h, d / 2, 1, False, "bar")
        elif v == "side_by_side":
            panels, knobs = fronts(-w / 2, w / 2, ph, h, d / 2, 2, False, "bar")
        else:
            split = ph + (h - ph) * (1 - f if v == "top_freezer" else f)
            pa, ka = fronts(-w / 2, w / 2, ph, split, d / 2, 1, False, "bar")
            pb, kb = fronts(-w / 2, w / 2, split, h, d / 2, 1, False, "bar")
            panels, knobs = pa + pb, ka + kb
        return [Part("body", g.merge(body), "body"), Part("doors", g.merge(panels), "doors"),
                Part("handles", g.merge(knobs), "handles")]

    def surfaces(self, p):
        if p["height"] > 1.0:
            return []
        w, d = p["width"], p["depth"]
        return [Surface(z=p["height"], rect=(-w / 2 + 0.03, -d / 2 + 0.03, w / 2 - 0.03, d / 2 - FRONT))]
