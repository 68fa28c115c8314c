"""Tables: dining_table, coffee_table, desk (with monitor and keyboard), meeting_table."""

from __future__ import annotations

import math

from . import _geometry as g
from .base import LEGS, METAL, WOOD, FurnitureType, Part, Surface, choice, register, uniform

TOPS = WOOD + ("marble", "glass", "metal_painted", "plastic")


def _top(p: dict) -> object:
    """Table top mesh: rectangle (rounded corners), round or oval, z in [height - thickness, height]."""
    w, d, h, t = p["width"], p["depth"], p["height"], p["top_thickness"]
    shape = p["shape"]
    if shape == "rect":
        return g.rounded_box(-w / 2, w / 2, -d / 2, d / 2, h - t, h, p.get("corner_radius", 0.0), axis="z", seg=3)
    m = g.cylinder(0, 0, h - t, h, 0.5, sections=32)
    m.vertices[:, 0] *= w
    m.vertices[:, 1] *= d
    return m


def _leg_positions(p: dict) -> list[tuple[float, float]]:
    w, d, inset = p["width"], p["depth"], p["leg_inset"]
    if p["shape"] == "rect":
        return [(sx * (w / 2 - inset), sy * (d / 2 - inset)) for sx in (-1, 1) for sy in (-1, 1)]
    # ellipse: legs on the diagonals, inside the top
    c = math.sqrt(0.5)
    return [(sx * (w / 2 - inset) * c, sy * (d / 2 - inset) * c) for sx in (-1, 1) for sy in (-1, 1)]


def _base(p: dict) -> list:
    """Under-structure of a table: four legs, trestle panels, pedestal or sled frame."""
    w, d, h, t = p["width"], p["depth"], p["height"], p["top_thickness"]
    zt = h - t
    style = p["leg_style"]
    ls = p["leg_size"]
    out = []
    if style in ("square", "round", "tapered"):
        for x, y in _leg_positions(p):
            if style == "square":
                out.append(g.cbox(x, y, 0.0, ls, ls, zt))
            elif style == "round":
                out.append(g.cylinder(x, y, 0.0, zt, ls / 2, sections=12))
            else:
                out.append(g.lathe([(0, 0), (ls * 0.3, 0), (ls / 2, zt), (0, zt)], sections=12).apply_translation([x, y, 0]))
        if p["shape"] == "rect" and p.get("apron", True):
            xi, yi = w / 2 - p["leg_inset"], d / 2 - p["leg_inset"]
            out.append(g.box(-xi, xi, yi - 0.01, yi + 0.01, zt - 0.08, zt))
            out.append(g.box(-xi, xi, -yi - 0.01, -yi + 0.01, zt - 0.08, zt))
    elif style == "trestle":
        xi = w / 2 - p["leg_inset"]
        for sx in (-1, 1):
            out.append(g.box(sx * xi - ls / 2, sx * xi + ls / 2, -d / 2 + 0.08, d / 2 - 0.08, 0.0, zt))
        out.append(g.box(-xi, xi, -0.03, 0.03, zt * 0.25, zt * 0.25 + 0.06))
    elif style == "pedestal":
        rx = min(w, d) * 0.3
        out.append(g.cylinder(0, 0, 0.0, 0.03, rx, sections=24))
        out.append(g.cylinder(0, 0, 0.03, zt, ls / 2 + 0.02, sections=12))
    else:  # "sled": two metal U frames
        xi = w / 2 - p["leg_inset"]
        for sx in (-1, 1):
            x = sx * xi
            out.append(g.box(x - ls / 2, x + ls / 2, -d / 2 + 0.06, d / 2 - 0.06, 0.0, 0.02))
            for sy in (-1, 1):
                y = sy * (d / 2 - 0.06 - ls / 2)
                out.append(g.box(x - ls / 2, x + ls / 2, y - ls / 2, y + ls / 2, 0.02, zt))
    return out


def _top_rect(p: dict, margin: float = 0.03) -> tuple[float, float, float, float]:
    w, d = p["width"], p["depth"]
    if p["shape"] == "rect":
        m = margin + 0.3 * p.get("corner_radius", 0.0)  # keep the corners off the rounded edge
        return (-w / 2 + m, -d / 2 + m, w / 2 - m, d / 2 - m)
    c = math.sqrt(0.5)
    return (-w / 2 * c + margin, -d / 2 * c + margin, w / 2 * c - margin, d / 2 * c - margin)


def table_chair_slots(w: float, d: float, shape: str, offset: float, pitch: float = 0.62) -> list[tuple[float, float, float]]:
    """Chair positions around a top of size w x d: along the long sides every ``pitch`` metres and at
    the ends of long tables (rect/oval), or evenly around a round top. (x, y, yaw_deg), local."""
    out = []
    if shape == "round":
        r = w / 2 + offset
        n = max(2, int(math.pi * w / pitch))
        for k in range(n):
            a = 2 * math.pi * k / n
            # a chair at angle a faces the centre: its front (+Y) turned to point along -(cos a, sin a)
            out.append((round(r * math.cos(a), 6), round(r * math.sin(a), 6), round(math.degrees(a) + 90.0, 6)))
        return out
    n = max(1, int((w - 0.1) / pitch))
    for i in range(n):
        x = (i - (n - 1) / 2) * pitch
        out.append((round(x, 6), round(d / 2 + offset, 6), 180.0))
        out.append((round(x, 6), round(-d / 2 - offset, 6), 0.0))
    if d >= 0.75 and w >= 1.4:
        out.append((round(w / 2 + offset, 6), 0.0, 90.0))
        out.append((round(-w / 2 - offset, 6), 0.0, -90.0))
    return out


class _Table(FurnitureType):
    slots = {"top": TOPS, "legs": LEGS}

    def _build(self, p):
        return [Part("top", _top(p), "top"), Part("legs", g.merge(_base(p)), "legs")]

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def surfaces(self, p):
        return [Surface(z=p["height"], rect=_top_rect(p))]

    def chair_slots(self, p, *, offset=0.3):
        return table_chair_slots(p["width"], p["depth"], p["shape"], offset)


def _table_common(rng, shape: str, legs: list[str]) -> dict:
    style = choice(rng, legs)
    return {
        "shape": shape,
        "top_thickness": uniform(rng, 0.025, 0.05),
        "corner_radius": uniform(rng, 0.0, 0.06) if shape == "rect" else 0.0,
        "leg_style": style,
        "leg_size": uniform(rng, 0.04, 0.07),
        "leg_inset": uniform(rng, 0.06, 0.12),
        "apron": bool(rng.uniform() < 0.6),
    }


def _sample_table(rng, shapes: list[str], rect_legs: list[str], other_legs: list[str], width, depth, height,
                  diameter=None) -> dict:
    """The draws the tables share, in this order: the top's shape, :func:`_table_common` (leg styles
    by shape), the size (one ``diameter`` range for round tops, else ``width`` and ``depth``) and the
    ``height``; each range is (lo, hi) metres."""
    shape = choice(rng, shapes)
    p = _table_common(rng, shape, rect_legs if shape == "rect" else other_legs)
    if shape == "round":
        dia = uniform(rng, *diameter)
        p.update(width=dia, depth=dia)
    else:
        p.update(width=uniform(rng, *width), depth=uniform(rng, *depth))
    p["height"] = uniform(rng, *height)
    return p


@register
class DiningTable(_Table):
    name = "dining_table"
    semantic = "table"
    placement = "free"
    rooms = ("living_room", "kitchen")
    max_triangles = 1500

    def _sample(self, rng, room_type):
        return _sample_table(rng, ["rect", "rect", "round", "oval"], ["square", "round", "tapered", "trestle", "sled"],
                             ["pedestal", "round", "tapered"], (1.2, 2.2), (0.8, 1.05), (0.72, 0.77), (0.9, 1.3))


@register
class CoffeeTable(_Table):
    name = "coffee_table"
    semantic = "table"
    placement = "free"
    rooms = ("living_room", "bedroom", "office", "lobby")
    max_triangles = 1500

    def _sample(self, rng, room_type):
        p = _sample_table(rng, ["rect", "rect", "round", "oval"], ["square", "round", "tapered", "sled"],
                          ["pedestal", "round", "tapered"], (0.8, 1.4), (0.45, 0.75), (0.35, 0.48), (0.6, 1.0))
        shape = p["shape"]
        p["leg_size"] = uniform(rng, 0.03, 0.05)
        p["lower_shelf"] = bool(shape == "rect" and p["leg_style"] in ("square", "round") and rng.uniform() < 0.5)
        return p

    def _build(self, p):
        parts = super()._build(p)
        if p.get("lower_shelf"):
            xi, yi = p["width"] / 2 - p["leg_inset"], p["depth"] / 2 - p["leg_inset"]
            parts.append(Part("shelf", g.box(-xi, xi, -yi, yi, 0.1, 0.12), "top"))
        return parts


@register
class MeetingTable(_Table):
    name = "meeting_table"
    semantic = "table"
    placement = "free"
    rooms = ("meeting_room", "office", "open_office")
    slots = {"top": TOPS, "legs": LEGS, "cable_box": METAL + ("plastic",)}
    max_triangles = 1500

    def _sample(self, rng, room_type):
        p = _sample_table(rng, ["rect", "rect", "oval"], ["square", "trestle", "sled", "pedestal"],
                          ["pedestal", "round"], (1.8, 4.0), (0.9, 1.4), (0.72, 0.76))
        shape = p["shape"]
        p["corner_radius"] = uniform(rng, 0.0, 0.3) if shape == "rect" else 0.0
        p["cable_boxes"] = int(rng.integers(0, 3))
        return p

    def _build(self, p):
        parts = super()._build(p)
        if p["leg_style"] == "pedestal":
            # long tables get two pedestals instead of one
            w = p["width"]
            legs = []
            for sx in (-1, 1):
                for m in _base(dict(p, width=w / 2)):
                    legs.append(m.apply_translation([sx * w / 4, 0, 0]))
            parts[1] = Part("legs", g.merge(legs), "legs")
        n = p["cable_boxes"]
        if n:
            h = p["height"]
            boxes = [g.cbox((i - (n - 1) / 2) * 0.8, 0.0, h, 0.24, 0.1, 0.012) for i in range(n)]
            parts.append(Part("cable_box", g.merge(boxes), "cable_box"))
        return parts

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"] + (0.012 if p["cable_boxes"] else 0.0))

    def surfaces(self, p):
        (s,) = super().surfaces(p)
        if not p["cable_boxes"]:
            return [s]
        x0, y0, x1, y1 = s.rect  # keep clear of the cable boxes on the centre line
        return [Surface(z=s.z, rect=(x0, y0, x1, -0.07)), Surface(z=s.z, rect=(x0, 0.07, x1, y1))]


@register
class Desk(FurnitureType):
    """Office desk: top, panel or four legs, optional drawer pedestal, monitor(s) and keyboard."""

    name = "desk"
    semantic = "desk"
    placement = "wall"
    rooms = ("office", "bedroom", "living_room", "open_office")
    slots = {"top": WOOD + ("plastic", "metal_painted"), "legs": LEGS, "drawers": WOOD + ("metal_painted",),
             "monitor": ("plastic", "metal_painted"), "screen": ("screen",), "keyboard": ("plastic",)}
    max_triangles = 2000

    def _sample(self, rng, room_type):
        p = self._draw(rng, room_type)
        p["monitors"] = min(p["monitors"], int((p["width"] - 0.1) // (p["monitor_width"] + 0.02)))  # side by side on the top
        return p

    def _draw(self, rng, room_type):
        return {
            "width": uniform(rng, 1.0, 1.8), "depth": uniform(rng, 0.6, 0.8), "height": uniform(rng, 0.72, 0.76),
            "top_thickness": uniform(rng, 0.02, 0.04),
            "leg_style": choice(rng, ["panel", "square", "sled"]),
            "leg_size": uniform(rng, 0.03, 0.05),
            "drawer_unit": bool(rng.uniform() < 0.5), "drawers": int(rng.integers(2, 5)),
            "monitors": int(rng.integers(1, 3)) if room_type in ("office", "open_office") else int(rng.integers(0, 2)),
            "monitor_width": uniform(rng, 0.5, 0.72), "monitor_height": uniform(rng, 0.3, 0.42),
            "keyboard": bool(rng.uniform() < 0.85),
        }

    def chair_slots(self, p, *, offset=0.3):
        return [(0.0, round(p["depth"] / 2 + offset, 6), 180.0)]

    def _monitor_top(self, p):
        return p["height"] + 0.12 + p["monitor_height"]

    def footprint(self, p):
        h = self._monitor_top(p) if p["monitors"] else p["height"] + (0.02 if p["keyboard"] else 0.0)
        return (p["width"], p["depth"], h)

    def _build(self, p):
        w, d, h, t = p["width"], p["depth"], p["height"], p["top_thickness"]
        zt = h - t
        ls = p["leg_size"]
        parts = [Part("top", g.box(-w / 2, w / 2, -d / 2, d / 2, zt, h), "top")]
        legs = []
        if p["leg_style"] == "panel":
            for sx in (-1, 1):
                legs.append(g.box(sx * (w / 2 - 0.01) - 0.01, sx * (w / 2 - 0.01) + 0.01, -d / 2 + 0.02, d / 2 - 0.04, 0.0, zt))
            legs.append(g.box(-w / 2 + 0.02, w / 2 - 0.02, -d / 2 + 0.03, -d / 2 + 0.05, zt - 0.35, zt))
        elif p["leg_style"] == "square":
            for sx in (-1, 1):
                for sy in (-1, 1):
                    legs.append(g.cbox(sx * (w / 2 - 0.04), sy * (d / 2 - 0.04), 0.0, ls, ls, zt))
        else:
            for sx in (-1, 1):
                x = sx * (w / 2 - 0.06)
                legs.append(g.box(x - ls / 2, x + ls / 2, -d / 2 + 0.04, d / 2 - 0.04, 0.0, 0.02))
                legs.append(g.box(x - ls / 2, x + ls / 2, -ls / 2, ls / 2, 0.02, zt))
        parts.append(Part("legs", g.merge(legs), "legs"))
        if p["drawer_unit"]:
            uw = 0.4
            x1 = w / 2 - 0.04
            n = p["drawers"]
            unit = [g.box(x1 - uw, x1, -d / 2 + 0.06, d / 2 - 0.06, 0.0, zt)]
            dh = (zt - 0.04) / n
            for i in range(n):
                z0 = 0.04 + i * dh
                unit.append(g.box(x1 - uw + 0.01, x1 - 0.01, d / 2 - 0.06, d / 2 - 0.04, z0 + 0.005, z0 + dh - 0.005))
            parts.append(Part("drawers", g.merge(unit), "drawers"))
        n = p["monitors"]
        if n:
            mw, mh = p["monitor_width"], p["monitor_height"]
            frame, screens = [], []
            for i in range(n):
                cx = (i - (n - 1) / 2) * (mw + 0.02)
                cy = -d / 2 + 0.15
                frame.append(g.cbox(cx, cy, h, 0.22, 0.16, 0.012))
                frame.append(g.cbox(cx, cy - 0.03, h + 0.012, 0.05, 0.02, 0.12))
                frame.append(g.box(cx - mw / 2, cx + mw / 2, cy - 0.01, cy + 0.015, h + 0.12, h + 0.12 + mh))
                screens.append(g.box(cx - mw / 2 + 0.01, cx + mw / 2 - 0.01, cy + 0.015, cy + 0.02,
                                     h + 0.13, h + 0.12 + mh - 0.01))
            # cables: one lead per monitor from its stand down the back edge of the top
            cables = [g.box(cx - 0.006, cx + 0.006, -d / 2 + 0.005, -d / 2 + 0.017, zt - 0.3, h + 0.004)
                      for cx in ((i - (n - 1) / 2) * (mw + 0.02) for i in range(n))]
            parts.append(Part("monitor", g.merge(frame), "monitor", semantic="monitor"))
            parts.append(Part("screen", g.merge(screens), "screen", semantic="monitor"))
            parts.append(Part("cables", g.merge(cables), "keyboard", semantic="otherprop"))
        if p["keyboard"]:
            kb = [g.cbox(0.0, d / 2 - 0.2, h, 0.44, 0.14, 0.02), g.cbox(0.32, d / 2 - 0.2, h, 0.06, 0.1, 0.02)]
            parts.append(Part("keyboard", g.merge(kb), "keyboard", semantic="otherprop"))
        return parts

    def surfaces(self, p):
        w, d, h = p["width"], p["depth"], p["height"]
        rects = []
        used = (p["monitors"] * (p["monitor_width"] + 0.02)) / 2 if p["monitors"] else (0.26 if p["keyboard"] else 0.0)
        used = max(used, 0.38 if p["keyboard"] else 0.0)
        for sx in (-1, 1):
            a, b = used + 0.02, w / 2 - 0.03
            if b - a >= 0.18:
                rects.append((a, -d / 2 + 0.03, b, d / 2 - 0.03) if sx > 0 else (-b, -d / 2 + 0.03, -a, d / 2 - 0.03))
        return [Surface(z=h, rect=r) for r in sorted(rects)]
