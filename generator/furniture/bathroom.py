"""Bathroom: toilet, sink (vanity unit or pedestal basin), bathtub, shower."""

from __future__ import annotations

from . import _geometry as g
from .base import METAL, WOOD, FurnitureType, Part, Surface, centre_parts, choice, register, uniform
from .storage import FRONT, HANDLES, fronts

SANITARY = ("ceramic",)
TAPS = ("metal_chrome", "metal_brushed")


def _bowl_shell(r_top: float, r_bottom: float, depth: float, z0: float, t: float, sections: int = 16):
    """Open basin: a revolved wall with a floor, rim at z0 + depth, wound outwards."""
    outer = [(0.0, z0), (r_bottom, z0), (r_top * 0.92, z0 + depth * 0.6), (r_top, z0 + depth)]
    inner = [(r_top - t, z0 + depth), (r_top * 0.92 - t, z0 + depth * 0.6), (r_bottom - t, z0 + t), (0.0, z0 + t)]
    m = g.lathe(outer + inner, sections=sections)
    if m.volume < 0:
        m.invert()
    return m


@register
class Toilet(FurnitureType):
    name = "toilet"
    semantic = "toilet"
    placement = "wall"
    rooms = ("bathroom", "wc")
    slots = {"body": SANITARY, "seat": ("plastic", "wood_painted", "ceramic"), "flush": TAPS + ("plastic",),
             "boxing": ("tiles", "painted_plaster", "wood_painted")}
    max_triangles = 1000

    def _sample(self, rng, room_type):
        return {"variant": choice(rng, ["close_coupled", "close_coupled", "wall_hung"]), "bowl_width": uniform(rng, 0.34, 0.4),
                "bowl_length": uniform(rng, 0.48, 0.56), "seat_height": uniform(rng, 0.39, 0.43),
                "cistern_height": uniform(rng, 0.35, 0.45), "cistern_depth": uniform(rng, 0.14, 0.2),
                "lid_up": bool(rng.uniform() < 0.3)}

    def _build(self, p):
        bw, bl, sh = p["bowl_width"], p["bowl_length"], p["seat_height"]
        cd = p["cistern_depth"]
        z_rim = sh - 0.03
        parts = []
        # bowl: revolved round profile stretched to an ellipse in plan
        if p["variant"] == "wall_hung":
            prof = [(0.0, z_rim - 0.3), (0.12, z_rim - 0.3), (0.5, z_rim - 0.12), (0.5, z_rim), (0.0, z_rim)]
        else:
            prof = [(0.0, 0.0), (0.28, 0.0), (0.3, 0.15), (0.5, z_rim - 0.05), (0.5, z_rim), (0.0, z_rim)]
        bowl = g.lathe(prof, sections=16)
        bowl.vertices[:, 0] *= bw
        bowl.vertices[:, 1] *= bl
        bowl.apply_translation([0, cd + bl / 2 - 0.05, 0])
        if p["variant"] == "close_coupled":
            top = sh + p["cistern_height"]
            cistern = g.rounded_box(-bw / 2 - 0.02, bw / 2 + 0.02, 0.0, cd, z_rim - 0.05, top, 0.02, axis="z")
            parts.append(Part("body", g.merge([bowl, cistern]), "body"))
        else:
            # concealed cistern: a boxed-in frame from the floor, the bowl hangs on its front
            top = sh + 0.6 + p["cistern_height"] * 0.5
            parts.append(Part("body", bowl, "body"))
            parts.append(Part("boxing", g.box(-bw / 2 - 0.1, bw / 2 + 0.1, 0.0, cd, 0.0, top), "boxing"))
        seat = g.cylinder(0, 0, z_rim, sh, 0.5, sections=16)
        seat.vertices[:, 0] *= bw * 0.98
        seat.vertices[:, 1] *= bl * 0.9
        seat.apply_translation([0, cd + bl / 2 - 0.05, 0])
        pieces = [seat]
        if p["lid_up"]:
            pieces.append(g.box(-bw * 0.45, bw * 0.45, cd + 0.005, cd + 0.025, sh, sh + bl * 0.85))
        parts.append(Part("seat", g.merge(pieces), "seat"))
        button = g.cylinder(0, cd / 2, top, top + 0.01, 0.025, sections=12) if p["variant"] == "close_coupled" \
            else g.box(-0.1, 0.1, cd, cd + 0.01, top - 0.25, top - 0.1)
        parts.append(Part("flush", button, "flush"))
        return centre_parts(parts)[0]


@register
class Sink(FurnitureType):
    """Bathroom washbasin: a vanity cabinet with a countertop basin, or a pedestal basin."""

    name = "sink"
    semantic = "sink"
    placement = "wall"
    rooms = ("bathroom", "wc")
    slots = {"basin": SANITARY, "cabinet": WOOD + ("plastic",), "fronts": WOOD + ("plastic",),
             "handles": METAL, "legs": METAL, "counter": ("marble", "wood_oak", "ceramic", "concrete"), "tap": TAPS}
    max_triangles = 1200

    def _sample(self, rng, room_type):
        variant = choice(rng, ["vanity", "vanity", "pedestal"])
        w = uniform(rng, 0.6, 1.2) if variant == "vanity" else uniform(rng, 0.5, 0.65)
        if room_type == "wc":  # a small hand basin
            w = uniform(rng, 0.4, 0.55)
        return {"variant": variant, "width": w, "depth": uniform(rng, 0.42, 0.52), "height": uniform(rng, 0.82, 0.9),
                "basin_style": choice(rng, ["vessel", "inset"]), "basin_radius": uniform(rng, 0.17, 0.22),
                "drawers": int(rng.integers(1, 3)), "handle": choice(rng, HANDLES), "on_legs": bool(rng.uniform() < 0.4),
                "tap_height": uniform(rng, 0.15, 0.3)}

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"] + p["tap_height"])

    def _build(self, p):
        w, d, h = p["width"], p["depth"], p["height"]
        rb = min(p["basin_radius"], d / 2 - 0.05, w / 2 - 0.03)
        th = p["tap_height"]
        parts = []
        by = 0.03
        if p["variant"] == "vanity":
            ct = 0.03
            z0 = 0.25 if p["on_legs"] else 0.0
            cab = [g.box(-w / 2, w / 2, -d / 2, d / 2 - FRONT, z0, h - ct)]
            if z0 > 0:
                parts.append(Part("legs", g.merge([g.cylinder(sx * (w / 2 - 0.04), sy, 0.0, z0, 0.015, sections=8)
                        for sx in (-1, 1) for sy in (-d / 2 + 0.04, d / 2 - FRONT - 0.04)]), "legs"))
            pa, kn = fronts(-w / 2, w / 2, z0, h - ct, d / 2, p["drawers"], True, p["handle"])
            parts.append(Part("cabinet", g.merge(cab), "cabinet"))
            parts.append(Part("fronts", g.merge(pa), "fronts"))
            if kn:
                parts.append(Part("handles", g.merge(kn), "handles"))
            if p["basin_style"] == "vessel":
                parts.append(Part("counter", g.box(-w / 2, w / 2, -d / 2, d / 2, h - ct, h), "counter"))
                basin = _bowl_shell(rb, rb * 0.5, min(th * 0.6, 0.14), h, 0.01).apply_translation([0, by, 0])
            else:
                # counter in strips around the basin opening; the basin hangs below the counter top
                x0, x1, y0, y1 = -rb, rb, by - rb, by + rb
                strips = [g.box(-w / 2, x0, -d / 2, d / 2, h - ct, h), g.box(x1, w / 2, -d / 2, d / 2, h - ct, h),
                          g.box(x0, x1, -d / 2, y0, h - ct, h), g.box(x0, x1, y1, d / 2, h - ct, h)]
                parts.append(Part("counter", g.merge(strips), "counter"))
                basin = _bowl_shell(rb, rb * 0.5, 0.14, h - 0.14, 0.01).apply_translation([0, by, 0])
            parts.append(Part("basin", basin, "basin"))
            tz = h
        else:
            ped = g.lathe([(0, 0), (0.09, 0), (0.07, 0.2), (0.07, h - 0.18), (0, h - 0.18)], sections=16)
            ped.vertices[:, 1] *= 0.8
            top = g.rounded_box(-w / 2, w / 2, -d / 2, d / 2, h - 0.18, h, 0.06, axis="z")
            parts.append(Part("basin", g.merge([ped, top]), "basin"))
            tz = h
        ty = -d / 2 + 0.04
        tap = [g.cylinder(0, ty, tz, tz + th, 0.013, sections=8), g.box(-0.01, 0.01, ty, ty + 0.12, tz + th - 0.02, tz + th)]
        parts.append(Part("tap", g.merge(tap), "tap"))
        return parts

    def surfaces(self, p):
        if p["variant"] != "vanity" or p["width"] < 0.85:
            return []
        w, d, h = p["width"], p["depth"], p["height"]
        rb = min(p["basin_radius"], d / 2 - 0.05, w / 2 - 0.03)
        out = [Surface(z=h, rect=(-w / 2 + 0.02, -d / 2 + 0.02, -rb - 0.03, d / 2 - 0.02)),
               Surface(z=h, rect=(rb + 0.03, -d / 2 + 0.02, w / 2 - 0.02, d / 2 - 0.02))]
        return [s for s in out if s.rect[2] - s.rect[0] >= 0.12]


@register
class Bathtub(FurnitureType):
    name = "bathtub"
    semantic = "bathtub"
    placement = "wall"
    rooms = ("bathroom",)
    slots = {"tub": SANITARY, "apron": ("tiles", "ceramic", "wood_painted", "marble"), "feet": METAL, "tap": TAPS}
    max_triangles = 1200

    def _sample(self, rng, room_type):
        return {"style": choice(rng, ["built_in", "built_in", "freestanding"]), "length": uniform(rng, 1.5, 1.9),
                "width": uniform(rng, 0.7, 0.85), "height": uniform(rng, 0.5, 0.6), "wall": uniform(rng, 0.05, 0.1),
                "tap_height": uniform(rng, 0.1, 0.25)}

    def footprint(self, p):
        return (p["length"], p["width"], p["height"] + p["tap_height"])

    def _build(self, p):
        L, W, h, t = p["length"], p["width"], p["height"], p["wall"]
        x0, x1, y0, y1 = -L / 2, L / 2, -W / 2, W / 2
        parts = []
        if p["style"] == "built_in":
            tub = [g.box(x0 + t, x1 - t, y0 + t, y1 - t, 0.0, 0.12),
                   g.box(x0, x0 + t, y0, y1, 0.0, h), g.box(x1 - t, x1, y0, y1, 0.0, h),
                   g.box(x0 + t, x1 - t, y0, y0 + t, 0.0, h), g.box(x0 + t, x1 - t, y1 - t, y1, h - 0.04, h)]
            parts.append(Part("tub", g.merge(tub), "tub"))
            parts.append(Part("apron", g.box(x0 + t, x1 - t, y1 - t, y1, 0.0, h - 0.04), "apron"))
        else:
            zb = 0.1
            r = min(t, 0.08) * 0.9
            tub = [g.rounded_box(x0 + 0.02, x1 - 0.02, y0 + 0.02, y1 - 0.02, zb, zb + 0.08, 0.1, axis="z"),
                   g.rounded_box(x0, x0 + t, y0, y1, zb, h, r, axis="y"), g.rounded_box(x1 - t, x1, y0, y1, zb, h, r, axis="y"),
                   g.rounded_box(x0 + t, x1 - t, y0, y0 + t, zb, h, r, axis="x"),
                   g.rounded_box(x0 + t, x1 - t, y1 - t, y1, zb, h, r, axis="x")]
            parts.append(Part("tub", g.merge(tub), "tub"))
            foot = [(0, 0), (0.03, 0), (0.02, zb + 0.02), (0, zb + 0.02)]
            feet = [g.lathe(foot, sections=8).apply_translation([sx * (L / 2 - 0.2), sy * (W / 2 - 0.12), 0])
                    for sx in (-1, 1) for sy in (-1, 1)]
            parts.append(Part("feet", g.merge(feet), "feet"))
        th = p["tap_height"]
        tx = x1 - t / 2
        tap = [g.cylinder(tx, 0.0, h, h + th, 0.012, sections=8), g.box(tx - 0.12, tx, -0.01, 0.01, h + th - 0.02, h + th)]
        parts.append(Part("tap", g.merge(tap), "tap"))
        return parts


@register
class Shower(FurnitureType):
    """Corner shower: low tray, glass screens (non-solid) on the open sides, a riser with a head."""

    name = "shower"
    semantic = "shower"
    placement = "corner"
    rooms = ("bathroom",)
    slots = {"tray": ("ceramic", "tiles", "plastic"), "glass": ("glass",), "frame": METAL, "head": TAPS}
    max_triangles = 600

    def _sample(self, rng, room_type):
        return {"width": uniform(rng, 0.8, 1.2), "depth": uniform(rng, 0.8, 1.2), "height": uniform(rng, 1.95, 2.1),
                "tray_height": uniform(rng, 0.03, 0.12), "screens": int(rng.integers(1, 3)), "framed": bool(rng.uniform() < 0.5)}

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, d, h, th = p["width"], p["depth"], p["height"], p["tray_height"]
        x0, x1, y0, y1 = -w / 2, w / 2, -d / 2, d / 2
        parts = [Part("tray", g.box(x0, x1, y0, y1, 0.0, th), "tray")]
        g_t = 0.008
        screens = [g.box(x0 + 0.02, x1 - 0.02, y1 - g_t, y1, th, h - 0.02)]  # front screen (local +Y)
        if p["screens"] == 2:
            screens.append(g.box(x1 - g_t, x1, y0 + 0.02, y1 - 0.02, th, h - 0.02))
        parts.append(Part("glass", g.merge(screens), "glass", solid=False))
        frame = [g.box(x0, x0 + 0.02, y1 - 0.02, y1, th, h), g.box(x0, x1, y1 - 0.02, y1, h - 0.02, h)]
        if p["screens"] == 2 or p["framed"]:
            frame.append(g.box(x1 - 0.02, x1, y1 - 0.02, y1, th, h))
        if p["screens"] == 2:
            frame.append(g.box(x1 - 0.02, x1, y0, y1 - 0.02, h - 0.02, h))
        parts.append(Part("frame", g.merge(frame), "frame"))
        head = [g.box(x0 + 0.02, x0 + 0.04, -0.015, 0.015, 1.0, h - 0.1),
                g.box(x0 + 0.04, x0 + 0.3, -0.01, 0.01, h - 0.14, h - 0.12),
                g.cylinder(x0 + 0.3, 0.0, h - 0.16, h - 0.14, 0.1, sections=16)]
        parts.append(Part("head", g.merge(head), "head"))
        return parts
