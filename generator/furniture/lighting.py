"""Lamps: floor_lamp, table_lamp (on a surface), ceiling_lamp (hangs from the ceiling).

Each lamp has one emitting part (``emitter=True, solid=False``: a lit shade or a diffuser) and
``light(params)`` returns where its light is: {"kind", "position" (local centre of the emitter, m),
"direction", "size" (m), "power_w", "temperature_k"}. A ceiling lamp's local z = 0 is its lowest point;
its top (z = footprint z) touches the ceiling.
"""

from __future__ import annotations

import math

from . import _geometry as g
from .base import METAL, FurnitureType, Part, bounds_of, centre_parts, choice, register, uniform


def _shell(r0: float, r1: float, z0: float, z1: float, t: float, sections: int = 24):
    """Thin conical lampshade shell, open at both ends, wound outwards."""
    m = g.frustum_shell(r0, r1, z0, z1, t, sections)
    if m.volume < 0:
        m.invert()
    return m


class _Lamp(FurnitureType):
    """Common light(): the emitter part's bounding-box centre, power and colour temperature."""

    light_kind = "point"

    def light(self, p):
        parts = self.build(p)
        em = [q for q in parts if q.emitter]
        lo, hi = bounds_of(em)
        c = (lo + hi) / 2
        size = hi - lo
        return {"kind": self.light_kind, "position": [round(float(v), 6) for v in c],
                "direction": [0.0, 0.0, -1.0], "size": [round(float(size[0]), 6), round(float(size[1]), 6)],
                "power_w": p["power_w"], "temperature_k": p["temperature_k"]}


@register
class TableLamp(_Lamp):
    name = "table_lamp"
    semantic = "lamp"
    placement = "on_surface"
    rooms = ("living_room", "bedroom", "office", "lobby")
    slots = {"base": ("ceramic", "metal_brushed", "metal_chrome", "wood_oak", "glass", "plastic"),
             "stem": METAL + ("wood_oak",), "shade": ("emission",)}
    max_triangles = 800

    def _sample(self, rng, room_type):
        return {"base_style": choice(rng, ["disc", "vase", "cylinder", "sphere"]),
                "base_radius": uniform(rng, 0.06, 0.12), "base_height": uniform(rng, 0.03, 0.25),
                "stem_height": uniform(rng, 0.08, 0.3), "shade_bottom_radius": uniform(rng, 0.12, 0.22),
                "shade_taper": uniform(rng, 0.55, 1.0), "shade_height": uniform(rng, 0.14, 0.28),
                "power_w": uniform(rng, 15.0, 40.0), "temperature_k": uniform(rng, 2700.0, 3500.0)}

    def _build(self, p):
        rb, hb = p["base_radius"], p["base_height"]
        style = p["base_style"]
        if style == "disc":
            hb = min(hb, 0.04)
            base = g.cylinder(0, 0, 0.0, hb, rb, sections=24)
        elif style == "vase":
            base = g.lathe([(0, 0), (rb * 0.6, 0), (rb, hb * 0.45), (rb * 0.45, hb), (0, hb)], sections=16)
        elif style == "sphere":
            hb = 2 * rb
            arc = [(rb * math.sin(math.pi * k / 8), rb - rb * math.cos(math.pi * k / 8)) for k in range(1, 8)]
            prof = [(0.0, 0.0)] + arc + [(0.0, hb)]
            base = g.lathe(prof, sections=16)
        else:
            base = g.cylinder(0, 0, 0.0, hb, rb * 0.7, sections=16)
        z = hb
        stem = g.cylinder(0, 0, z, z + p["stem_height"] + 0.03, 0.008, sections=8)
        z += p["stem_height"]
        r0 = p["shade_bottom_radius"]
        r1 = r0 * p["shade_taper"]
        shade = _shell(r0, r1, z, z + p["shade_height"], 0.004)
        return [Part("base", base, "base"), Part("stem", stem, "stem"),
                Part("shade", shade, "shade", solid=False, emitter=True)]


@register
class FloorLamp(_Lamp):
    name = "floor_lamp"
    semantic = "lamp"
    placement = "corner"
    rooms = ("living_room", "bedroom", "office", "lobby")
    slots = {"base": METAL + ("wood_oak", "marble"), "pole": METAL + ("wood_oak", "wood_walnut"),
             "shade": ("emission",)}
    max_triangles = 1200

    def _sample(self, rng, room_type):
        return {"style": choice(rng, ["drum", "tripod", "uplighter"]), "height": uniform(rng, 1.4, 1.85),
                "base_radius": uniform(rng, 0.12, 0.18), "shade_radius": uniform(rng, 0.16, 0.26),
                "shade_height": uniform(rng, 0.2, 0.35), "shade_taper": uniform(rng, 0.6, 1.0),
                "leg_spread": uniform(rng, 0.2, 0.3),
                "power_w": uniform(rng, 30.0, 80.0), "temperature_k": uniform(rng, 2700.0, 4000.0)}

    def _build(self, p):
        h = p["height"]
        style = p["style"]
        rs, hs = p["shade_radius"], p["shade_height"]
        if style == "uplighter":
            base = g.cylinder(0, 0, 0.0, 0.025, p["base_radius"], sections=24)
            pole = g.cylinder(0, 0, 0.025, h - 0.1, 0.012, sections=8)
            bowl = _shell(0.05, rs, h - 0.12, h, 0.004)
            emit = g.cylinder(0, 0, h - 0.05, h - 0.045, rs * 0.6, sections=16)
            parts = [Part("base", base, "base"), Part("pole", g.merge([pole, bowl]), "pole"),
                     Part("shade", emit, "shade", solid=False, emitter=True)]
        elif style == "tripod":
            spread = p["leg_spread"]
            z_top = h - hs
            legs = []
            for k in range(3):
                a = math.pi / 2 + 2 * math.pi * k / 3
                legs.append(g.rod((spread * math.cos(a), spread * math.sin(a), 0.0), (0.0, 0.0, z_top), 0.012, sections=6))
            hub = g.cylinder(0, 0, z_top - 0.05, z_top + 0.06, 0.015, sections=8)
            shade = _shell(rs, rs * p["shade_taper"], z_top, h, 0.004)
            parts = [Part("base", g.merge(legs), "base"), Part("pole", hub, "pole"),
                     Part("shade", shade, "shade", solid=False, emitter=True)]
        else:
            base = g.cylinder(0, 0, 0.0, 0.03, p["base_radius"], sections=24)
            pole = g.cylinder(0, 0, 0.03, h - hs * 0.5, 0.012, sections=8)
            shade = _shell(rs, rs * p["shade_taper"], h - hs, h, 0.004)
            parts = [Part("base", base, "base"), Part("pole", pole, "pole"),
                     Part("shade", shade, "shade", solid=False, emitter=True)]
        return centre_parts(parts)[0]


@register
class CeilingLamp(_Lamp):
    """Pendant (cord and shade), flush dome, or rectangular LED panel (an area light)."""

    name = "ceiling_lamp"
    semantic = "lamp"
    placement = "ceiling"
    rooms = ("living_room", "kitchen", "bedroom", "bathroom", "office", "corridor", "meeting_room", "open_office", "lobby", "wc")
    slots = {"canopy": METAL + ("plastic",), "shade": METAL + ("glass", "fabric", "paper", "plastic"),
             "diffuser": ("emission",)}
    max_triangles = 800

    def _sample(self, rng, room_type):
        styles = ["panel", "panel", "flush"] if room_type in ("office", "meeting_room", "open_office", "lobby") else ["pendant", "flush", "pendant"]
        if room_type in ("bathroom", "corridor", "wc"):
            styles = ["flush"]
        return {"style": choice(rng, styles), "drop": uniform(rng, 0.25, 0.8), "shade_radius": uniform(rng, 0.12, 0.3),
                "shade_height": uniform(rng, 0.12, 0.3), "shade_shape": choice(rng, ["cone", "dome", "cylinder"]),
                "panel_width": choice(rng, [0.6, 1.2]), "panel_depth": 0.6,
                "power_w": uniform(rng, 40.0, 120.0),
                "temperature_k": uniform(rng, 2700.0, 5500.0 if room_type in ("office", "meeting_room", "open_office") else 4000.0)}

    def light(self, p):
        out = super().light(p)
        if p["style"] == "panel":
            out["kind"] = "area"
        return out

    def _build(self, p):
        style = p["style"]
        if style == "panel":
            w, d = float(p["panel_width"]), float(p["panel_depth"])
            frame = g.box(-w / 2, w / 2, -d / 2, d / 2, 0.005, 0.04)
            diff = g.box(-w / 2 + 0.02, w / 2 - 0.02, -d / 2 + 0.02, d / 2 - 0.02, 0.0, 0.005)
            return [Part("canopy", frame, "canopy"), Part("diffuser", diff, "diffuser", solid=False, emitter=True)]
        rs, hs = p["shade_radius"], p["shade_height"]
        if style == "flush":
            hs = min(hs, 0.15)
            arc = [(rs * math.sin(math.pi / 2 * k / 6), hs - hs * math.cos(math.pi / 2 * k / 6)) for k in range(1, 7)]
            prof = [(0.0, 0.0)] + arc + [(0.0, hs)]
            dome = g.lathe(prof, sections=24)
            canopy = g.cylinder(0, 0, hs, hs + 0.02, rs * 0.5, sections=16)
            return [Part("canopy", canopy, "canopy"), Part("diffuser", dome, "diffuser", solid=False, emitter=True)]
        # pendant: shade at the bottom, cord up to a canopy on the ceiling
        top = hs + p["drop"]
        canopy = g.cylinder(0, 0, top - 0.03, top, 0.06, sections=16)
        cord = g.cylinder(0, 0, hs - 0.01, top - 0.03, 0.004, sections=6)
        shape = p["shade_shape"]
        if shape == "cone":
            shade = _shell(rs, 0.04, 0.0, hs, 0.004)
        elif shape == "cylinder":
            shade = _shell(rs, rs, 0.0, hs, 0.004)
        else:
            outer = [(rs * math.cos(math.radians(70) * k / 6), hs * math.sin(math.radians(70) * k / 6)) for k in range(7)]
            outer[-1] = (outer[-1][0], hs)
            inner = [(r - 0.004, z) for r, z in outer]
            shade = g.lathe(outer + inner[::-1] + [outer[0]], sections=16)
            if shade.volume < 0:
                shade.invert()
        bulb = g.lathe([(0, hs * 0.35), (0.03, hs * 0.35), (0.03, hs * 0.6), (0, hs * 0.6)], sections=12)
        return [Part("canopy", g.merge([canopy, cord]), "canopy"), Part("shade", shade, "shade"),
                Part("diffuser", bulb, "diffuser", solid=False, emitter=True)]
