"""Wall items and screens: tv (on a stand or wall-hung), picture_frame, curtains, whiteboard, mirror, wall_shelf.

Wall-hung categories put their back on y = -depth/2 (the wall) and their underside on z = 0; the
params' ``mount_z`` is the suggested height of that underside above the floor.
"""

from __future__ import annotations

import math

import numpy as np

from . import _geometry as g
from .base import FurnitureType, Part, Surface, choice, r4, register, uniform


@register
class TV(FurnitureType):
    """Flat TV; variant "stand" stands on a surface (sideboard) on feet, "wall" hangs on the wall."""

    name = "tv"
    semantic = "television"
    placement = "on_surface"
    rooms = ("living_room", "bedroom", "meeting_room", "lobby")
    slots = {"frame": ("plastic", "metal_painted", "metal_brushed"), "screen": ("screen",),
             "stand": ("metal_brushed", "metal_painted", "plastic")}
    max_triangles = 300

    def _sample(self, rng, room_type):
        diag_in = choice(rng, [32, 40, 43, 50, 55, 65, 75] if room_type != "bedroom" else [32, 40, 43, 50])
        diag = diag_in * 0.0254
        w, h = diag * 16 / math.hypot(16, 9), diag * 9 / math.hypot(16, 9)
        return {"variant": choice(rng, ["stand", "wall"]), "diagonal_in": int(diag_in), "screen_width": r4(w),
                "screen_height": r4(h), "bezel": uniform(rng, 0.005, 0.02), "thickness": uniform(rng, 0.03, 0.07),
                "stand_style": choice(rng, ["feet", "pedestal"]), "mount_z": uniform(rng, 0.9, 1.2)}

    def placement_for(self, params: dict) -> str:
        """"wall_hung" for the wall variant, "on_surface" for a TV on its stand."""
        return "wall_hung" if params["variant"] == "wall" else "on_surface"

    def _dims(self, p):
        b = p["bezel"]
        return p["screen_width"] + 2 * b, p["screen_height"] + 2 * b

    def footprint(self, p):
        w, h = self._dims(p)
        if p["variant"] == "wall":
            return (w, p["thickness"] + 0.03, h)
        return (w, 0.25, h + 0.08)

    def _build(self, p):
        w, h = self._dims(p)
        t = p["thickness"]
        b = p["bezel"]
        if p["variant"] == "wall":
            y0 = -(t + 0.03) / 2
            z0 = 0.0
            stand = [g.box(-0.15, 0.15, y0, y0 + 0.03, h * 0.3, h * 0.7)]
            yf0 = y0 + 0.03
        else:
            z0 = 0.08
            yf0 = -t / 2
            if p["stand_style"] == "feet":
                stand = []
                for sx in (-1, 1):
                    x = sx * w * 0.38
                    stand.append(g.box(x - 0.02, x + 0.02, -0.125, 0.125, 0.0, 0.012))
                    stand.append(g.box(x - 0.012, x + 0.012, -0.01, 0.01, 0.012, z0 + 0.05))
            else:
                stand = [g.box(-0.2, 0.2, -0.125, 0.125, 0.0, 0.015), g.box(-0.03, 0.03, -0.02, 0.0, 0.015, z0 + 0.1)]
        if p["variant"] == "wall":
            # the screen film sits inside the depth budget: shave it from the frame front
            frame = g.box(-w / 2, w / 2, yf0, yf0 + t - 0.002, z0, z0 + h)
            screen = g.box(-w / 2 + b, w / 2 - b, yf0 + t - 0.002, yf0 + t, z0 + b, z0 + h - b)
        else:
            frame = g.box(-w / 2, w / 2, yf0, yf0 + t, z0, z0 + h)
            screen = g.box(-w / 2 + b, w / 2 - b, yf0 + t, min(yf0 + t + 0.002, 0.125), z0 + b, z0 + h - b)
        return [Part("frame", frame, "frame"), Part("screen", screen, "screen"), Part("stand", g.merge(stand), "stand")]


@register
class PictureFrame(FurnitureType):
    name = "picture_frame"
    semantic = "picture"
    placement = "wall_hung"
    rooms = ("living_room", "bedroom", "office", "corridor", "meeting_room", "kitchen", "bathroom", "lobby", "open_office", "wc")
    slots = {"frame": ("wood_oak", "wood_walnut", "wood_painted", "metal_brushed", "metal_painted"),
             "picture": ("paper",), "mat": ("paper",), "glass": ("glass",)}
    max_triangles = 200

    def _sample(self, rng, room_type):
        portrait = bool(rng.uniform() < 0.4)
        a, b = uniform(rng, 0.3, 1.2), uniform(rng, 0.25, 0.9)
        w, h = (min(a, b), max(a, b)) if portrait else (max(a, b), min(a, b))
        return {"width": w, "height": h, "frame_width": uniform(rng, 0.015, 0.06),
                "depth": uniform(rng, 0.015, 0.04), "mat": uniform(rng, 0.0, 0.08) if rng.uniform() < 0.5 else 0.0,
                "glazed": bool(rng.uniform() < 0.5), "mount_z": uniform(rng, 1.1, 1.5)}

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, h, fw, d, m = p["width"], p["height"], p["frame_width"], p["depth"], p["mat"]
        y0, y1 = -d / 2, d / 2
        frame = [g.box(-w / 2, w / 2, y0, y1, 0.0, fw), g.box(-w / 2, w / 2, y0, y1, h - fw, h),
                 g.box(-w / 2, -w / 2 + fw, y0, y1, fw, h - fw), g.box(w / 2 - fw, w / 2, y0, y1, fw, h - fw)]
        inner = (-w / 2 + fw, w / 2 - fw, fw, h - fw)
        parts = [Part("frame", g.merge(frame), "frame")]
        yp = y0 + d * 0.4
        if m > 0 and inner[1] - inner[0] > 2 * m + 0.05 and inner[3] - inner[2] > 2 * m + 0.05:
            parts.append(Part("mat", g.box(inner[0], inner[1], y0, yp, inner[2], inner[3]), "mat"))
            parts.append(Part("picture", g.box(inner[0] + m, inner[1] - m, yp, yp + 0.002, inner[2] + m, inner[3] - m), "picture"))
        else:
            parts.append(Part("picture", g.box(inner[0], inner[1], y0, yp + 0.002, inner[2], inner[3]), "picture"))
        if p["glazed"]:
            parts.append(Part("glass", g.box(inner[0], inner[1], y1 - 0.006, y1 - 0.003, inner[2], inner[3]),
                              "glass", solid=False))
        return parts


@register
class Curtains(FurnitureType):
    """A pair of pleated curtains on a rod; the layout sizes them to a window with ``fit``."""

    name = "curtains"
    semantic = "curtain"
    placement = "wall_hung"
    rooms = ("living_room", "bedroom", "office", "meeting_room", "kitchen", "lobby", "open_office")
    slots = {"fabric": ("fabric", "velvet"), "rod": ("metal_brushed", "metal_painted", "wood_oak", "wood_walnut")}
    max_triangles = 3000

    def _sample(self, rng, room_type):
        return {"width": uniform(rng, 1.2, 3.0), "height": uniform(rng, 1.4, 2.5), "depth": uniform(rng, 0.1, 0.16),
                "closed": uniform(rng, 0.15, 0.45), "pleats": int(rng.integers(6, 14)),
                "pleat_depth": uniform(rng, 0.025, 0.05), "single": bool(rng.uniform() < 0.15),
                "mount_z": uniform(rng, 0.0, 0.3)}

    @staticmethod
    def fit(params: dict, *, width: float, height: float, mount_z: float) -> dict:
        """Copy of ``params`` sized to cover a window: overall width/height (m) and underside height."""
        if not (width > 0 and height > 0):
            raise ValueError(f"curtains.fit: width and height must be > 0, got {width}, {height}")
        return dict(params, width=r4(width), height=r4(height), mount_z=r4(mount_z))

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _panel(self, x0, x1, y_back, y_front, z0, z1, n, amp):
        """Pleated panel: a zig-zag of n convex prisms (thin boxes) between x0 and x1."""
        out = []
        pw = (x1 - x0) / n
        t = 0.006
        for i in range(n):
            a = x0 + i * pw
            # each pleat is a thin slanted wedge; alternate the slant so the panel zig-zags
            ya, yb = (y_back, y_back + amp) if i % 2 == 0 else (y_back + amp, y_back)
            prof = [(a, ya), (a + pw, yb), (a + pw, yb + t), (a, ya + t)]
            prof = prof if _ccw(prof) else prof[::-1]
            out.append(g.prism(prof, z0, z1, "z"))
        return out

    def _build(self, p):
        w, h, d = p["width"], p["height"], p["depth"]
        y0 = -d / 2
        rod_r = 0.012
        rod_z = h - rod_r
        rod_y = y0 + d - rod_r
        rod = [g.rounded_box(-w / 2, w / 2, rod_y - rod_r, rod_y + rod_r, h - 2 * rod_r, h, rod_r * 0.9, axis="x"),
               g.box(-w / 2 + 0.05, -w / 2 + 0.07, y0, rod_y, rod_z - 0.01, rod_z + 0.01),
               g.box(w / 2 - 0.07, w / 2 - 0.05, y0, rod_y, rod_z - 0.01, rod_z + 0.01)]
        amp = min(p["pleat_depth"], d - 2 * rod_r - 0.02)
        yb = rod_y - rod_r - 0.01 - amp - 0.006
        z1 = rod_z - rod_r - 0.005
        frac = p["closed"]
        cloth = []
        if p["single"]:
            cloth += self._panel(-w / 2 + 0.01, -w / 2 + 0.01 + (w - 0.02) * max(frac * 2, 0.3), yb, rod_y, 0.0, z1,
                                 p["pleats"], amp)
        else:
            pw = (w / 2 - 0.01) * frac * 2
            pw = min(max(pw, 0.15), w / 2 - 0.01)
            cloth += self._panel(-w / 2 + 0.01, -w / 2 + 0.01 + pw, yb, rod_y, 0.0, z1, p["pleats"], amp)
            cloth += self._panel(w / 2 - 0.01 - pw, w / 2 - 0.01, yb, rod_y, 0.0, z1, p["pleats"], amp)
        return [Part("fabric", g.merge(cloth), "fabric"), Part("rod", g.merge(rod), "rod")]


def _ccw(pts) -> bool:
    s = 0.0
    for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1]):
        s += x0 * y1 - x1 * y0
    return s > 0


@register
class Whiteboard(FurnitureType):
    name = "whiteboard"
    semantic = "whiteboard"
    placement = "wall_hung"
    rooms = ("office", "meeting_room", "open_office", "corridor")
    slots = {"board": ("plastic", "metal_painted", "ceramic"), "frame": ("metal_brushed", "metal_painted", "plastic"),
             "tray": ("metal_brushed", "plastic")}
    max_triangles = 200

    def _sample(self, rng, room_type):
        return {"width": uniform(rng, 0.9, 2.4), "height": uniform(rng, 0.6, 1.2), "frame_width": uniform(rng, 0.012, 0.03),
                "tray": bool(rng.uniform() < 0.7), "markers": int(rng.integers(0, 4)), "mount_z": uniform(rng, 0.85, 1.0)}

    def footprint(self, p):
        return (p["width"], 0.07 if p["tray"] else 0.025, p["height"])

    def _build(self, p):
        w, h, fw = p["width"], p["height"], p["frame_width"]
        d = self.footprint(p)[1]
        y0 = -d / 2
        fy1 = y0 + 0.025
        board = g.box(-w / 2 + fw, w / 2 - fw, y0, fy1 - 0.005, fw, h - fw)
        frame = [g.box(-w / 2, w / 2, y0, fy1, 0.0, fw), g.box(-w / 2, w / 2, y0, fy1, h - fw, h),
                 g.box(-w / 2, -w / 2 + fw, y0, fy1, fw, h - fw), g.box(w / 2 - fw, w / 2, y0, fy1, fw, h - fw)]
        parts = [Part("board", board, "board"), Part("frame", g.merge(frame), "frame")]
        if p["tray"]:
            tray = [g.box(-w * 0.3, w * 0.3, fy1, -y0, 0.0, 0.008), g.box(-w * 0.3, w * 0.3, -y0 - 0.006, -y0, 0.008, 0.025)]
            for i in range(p["markers"]):
                x = -w * 0.25 + i * 0.06
                tray.append(g.rod((x, fy1 + 0.015, 0.016), (x + 0.12, fy1 + 0.015, 0.016), 0.008, sections=8))
            parts.append(Part("tray", g.merge(tray), "tray"))
        return parts


def _disc_y(cx: float, cz: float, r: float, y0: float, y1: float, sections: int = 32):
    """Disc of radius r facing +Y (axis along Y), centred at (cx, cz) in the wall plane."""
    t = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    # prism profile coordinates for axis "y" are (z, x); counter-clockwise in that plane
    prof = np.column_stack([cz + r * np.cos(t), cx + r * np.sin(t)])
    return g.prism(prof, y0, y1, "y")


@register
class Mirror(FurnitureType):
    """Wall mirror, rectangular or round, framed or frameless; the mirror face is not solid."""

    name = "mirror"
    semantic = "mirror"
    placement = "wall_hung"
    rooms = ("bathroom", "corridor", "bedroom", "wc")
    slots = {"frame": ("wood_oak", "wood_walnut", "wood_painted", "metal_brushed", "metal_painted"),
             "mirror": ("metal_chrome",)}
    max_triangles = 300

    def _sample(self, rng, room_type):
        shape = choice(rng, ["rect", "rect", "round"])
        w = uniform(rng, 0.4, 1.2)
        h = w if shape == "round" else uniform(rng, 0.5, 1.0)
        return {"shape": shape, "width": w, "height": h, "frame_width": uniform(rng, 0.0, 0.05),
                "depth": uniform(rng, 0.015, 0.04), "mount_z": uniform(rng, 1.0, 1.3)}

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, h, fw, d = p["width"], p["height"], p["frame_width"], p["depth"]
        y0, y1 = -d / 2, d / 2
        if p["shape"] == "round":
            r = w / 2
            back = _disc_y(0.0, r, r, y0, y1 - 0.004)
            glass = _disc_y(0.0, r, r - max(fw, 0.005), y1 - 0.004, y1)
        else:
            back = g.box(-w / 2, w / 2, y0, y1 - 0.004, 0.0, h)
            m = max(fw, 0.005)
            glass = g.box(-w / 2 + m, w / 2 - m, y1 - 0.004, y1, m, h - m)
            if fw > 0.01:  # a raised frame around the glass
                yf = y1 - 0.004
                back = g.merge([back, g.box(-w / 2, w / 2, yf, y1, 0.0, m), g.box(-w / 2, w / 2, yf, y1, h - m, h),
                                g.box(-w / 2, -w / 2 + m, yf, y1, m, h - m), g.box(w / 2 - m, w / 2, yf, y1, m, h - m)])
        return [Part("frame", back, "frame"), Part("mirror", glass, "mirror", solid=False)]


@register
class WallShelf(FurnitureType):
    """Wall-mounted shelf board (floating or on brackets) whose top holds small objects."""

    name = "wall_shelf"
    semantic = "shelves"
    placement = "wall_hung"
    rooms = ("living_room", "bedroom", "office", "kitchen", "corridor", "wc")
    slots = {"board": ("wood_oak", "wood_walnut", "wood_painted", "metal_painted", "glass"),
             "brackets": ("metal_painted", "metal_brushed", "wood_oak")}
    max_triangles = 200

    def _sample(self, rng, room_type):
        return {"width": uniform(rng, 0.6, 1.5), "depth": uniform(rng, 0.18, 0.3), "thickness": uniform(rng, 0.02, 0.045),
                "brackets": bool(rng.uniform() < 0.6), "bracket_height": uniform(rng, 0.1, 0.2),
                "mount_z": uniform(rng, 1.0, 1.6)}

    def _bz(self, p):
        return p["bracket_height"] if p["brackets"] else 0.0

    def footprint(self, p):
        return (p["width"], p["depth"], self._bz(p) + p["thickness"])

    def _build(self, p):
        w, d, t = p["width"], p["depth"], p["thickness"]
        bz = self._bz(p)
        parts = [Part("board", g.box(-w / 2, w / 2, -d / 2, d / 2, bz, bz + t), "board")]
        if bz > 0:
            br = []
            for sx in (-1, 1):
                x = sx * (w / 2 - 0.12)
                br.append(g.box(x - 0.01, x + 0.01, -d / 2, -d / 2 + 0.015, 0.0, bz))
                br.append(g.box(x - 0.01, x + 0.01, -d / 2, d / 2 - 0.03, bz - 0.015, bz))
            parts.append(Part("brackets", g.merge(br), "brackets"))
        return parts

    def surfaces(self, p):
        w, d = p["width"], p["depth"]
        return [Surface(z=self._bz(p) + p["thickness"], rect=(-w / 2 + 0.02, -d / 2 + 0.02, w / 2 - 0.02, d / 2 - 0.02))]
