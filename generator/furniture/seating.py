"""Seating: sofa, armchair, chair (dining and office variants)."""

from __future__ import annotations

import math

import trimesh

from . import _geometry as g
from .base import LEGS, UPHOLSTERY, FurnitureType, Part, centre_parts, choice, register, uniform


def _legs_at(p: dict, positions) -> list:
    """Legs of height p['leg_height'] in style p['leg_style'] (block, tapered, round) at (x, y) positions."""
    h = p["leg_height"]
    style = p["leg_style"]
    out = []
    for x, y in positions:
        if style == "block":
            out.append(g.cbox(x, y, 0.0, 0.05, 0.05, h))
        elif style == "tapered":
            out.append(g.lathe([(0, 0), (0.012, 0), (0.022, h), (0, h)], sections=8).apply_translation([x, y, 0]))
        else:  # "round"
            out.append(g.cylinder(x, y, 0.0, h, 0.018, sections=8))
    return out


def _upholstered(p: dict, n_seat: int) -> list[Part]:
    """Sofa/armchair body: legs or plinth, base, arms, back frame, seat and back cushions.

    With ``chaise`` "left"/"right" the seat on that end runs forward to the full ``chaise_depth``
    (an L-shaped sofa); the footprint depth is then ``chaise_depth``.
    """
    w, h = p["width"], p["height"]
    chaise = p.get("chaise", "none")
    d_main = p["depth"]
    D = p["chaise_depth"] if chaise != "none" else d_main
    seat_h, lh = p["seat_height"], p["leg_height"]
    arm = p["arm_style"]
    aw = 0.0 if arm == "none" else p["arm_width"]
    ah = p["arm_height"]
    back_t = p["back_thickness"]
    cush_t = p["cushion_thickness"]
    rad = p["cushion_round"]
    x0, x1 = -w / 2, w / 2
    y0 = -D / 2
    y1 = y0 + d_main  # front of the main seat
    ix0, ix1 = x0 + aw, x1 - aw
    sw = (ix1 - ix0) / n_seat
    # the chaise takes the end seat on its side: x-range of that seat plus the arm
    cx0, cx1 = (x0, ix0 + sw) if chaise == "left" else (ix1 - sw, x1)
    body, cushions = [], []
    base_top = seat_h - cush_t
    body.append(g.box(x0, x1, y0, y1, lh, base_top))
    if chaise != "none":
        body.append(g.box(cx0, cx1, y1, y0 + D, lh, base_top))
    if p["leg_style"] == "plinth":
        legs = [g.box(x0 + 0.04, x1 - 0.04, y0 + 0.04, y1 - 0.04, 0.0, lh)]
        if chaise != "none":
            legs.append(g.box(cx0 + 0.04, cx1 - 0.04, y1 - 0.04, y0 + D - 0.04, 0.0, lh))
    else:
        lx0, lx1, ly0, ly1 = x0 + 0.05, x1 - 0.05, y0 + 0.05, y1 - 0.05
        spots = [(lx0, ly0), (lx1, ly0), (lx0, ly1), (lx1, ly1)]
        if chaise != "none":
            # the front leg on the chaise end moves to the chaise's front; one more at its inner corner
            ly2 = y0 + D - 0.05
            side_x, inner_x = (lx0, cx1 - 0.05) if chaise == "left" else (lx1, cx0 + 0.05)
            spots = [s_ for s_ in spots if s_ != (side_x, ly1)] + [(side_x, ly2), (inner_x, ly2)]
        legs = _legs_at(p, spots)
    for side in (-1, 1):
        if arm == "none":
            continue
        ax0, ax1 = (x0, x0 + aw) if side < 0 else (x1 - aw, x1)
        ay1 = y0 + D if (chaise == "left" and side < 0) or (chaise == "right" and side > 0) else y1
        if arm == "rounded":
            body.append(g.rounded_box(ax0, ax1, y0, ay1, lh, ah, min(aw / 2, 0.09), axis="y"))
        elif arm == "slim":
            body.append(g.box(ax0, ax1, y0, ay1, base_top, ah))
        else:  # "square"
            body.append(g.box(ax0, ax1, y0, ay1, lh, ah))
    body.append(g.rounded_box(ix0 if arm != "none" else x0, ix1 if arm != "none" else x1,
                              y0, y0 + back_t, base_top, h, min(back_t / 2, 0.05), axis="x"))
    seat_y0 = y0 + back_t
    n_back = p["back_cushions"]
    back_cush_t = 0.0
    if n_back > 0:
        back_cush_t = min(0.16, (y1 - seat_y0) * 0.3)
        bw = (ix1 - ix0) / n_back
        for i in range(n_back):
            bx0 = ix0 + i * bw
            cushions.append(g.rounded_box(bx0 + 0.005, bx0 + bw - 0.005, seat_y0, seat_y0 + back_cush_t,
                                          seat_h, h - 0.04, rad, axis="y"))
    for i in range(n_seat):
        sx0 = ix0 + i * sw
        on_chaise = (chaise == "left" and i == 0) or (chaise == "right" and i == n_seat - 1)
        front = (y0 + D if on_chaise else y1) - 0.005
        cushions.append(g.rounded_box(sx0 + 0.005, sx0 + sw - 0.005, seat_y0 + back_cush_t * 0.5,
                                      front, base_top, seat_h, rad, axis="x"))
    return [Part("legs", g.merge(legs), "legs"), Part("body", g.merge(body), "upholstery"),
            Part("cushions", g.merge(cushions), "cushions")]


def _sample_upholstered(rng, width: tuple[float, float], max_seat: int) -> dict:
    arm = choice(rng, ["square", "rounded", "slim", "none"] if max_seat > 1 else ["square", "rounded", "slim"])
    p = {
        "width": uniform(rng, *width),
        "depth": uniform(rng, 0.8, 1.0),
        "height": uniform(rng, 0.75, 0.95),
        "seat_height": uniform(rng, 0.42, 0.48),
        "leg_height": uniform(rng, 0.05, 0.16),
        "leg_style": choice(rng, ["block", "tapered", "round", "plinth"]),
        "arm_style": arm,
        "arm_width": uniform(rng, 0.1, 0.24),
        "arm_height": uniform(rng, 0.56, 0.68),
        "back_thickness": uniform(rng, 0.15, 0.25),
        "cushion_thickness": uniform(rng, 0.12, 0.2),
        "cushion_round": uniform(rng, 0.02, 0.06),
        "seat_cushions": int(rng.integers(1, max_seat + 1)),
        "back_cushions": 0,
    }
    if p["leg_style"] == "plinth":
        p["leg_height"] = uniform(rng, 0.04, 0.08)
    p["back_cushions"] = int(rng.integers(0, 2)) * p["seat_cushions"]
    p["chaise"] = "none"
    p["chaise_depth"] = uniform(rng, 1.4, 1.7)
    if max_seat > 1 and p["seat_cushions"] >= 2 and p["width"] >= 2.0:
        p["chaise"] = choice(rng, ["none", "none", "left", "right"])
    return p


@register
class Sofa(FurnitureType):
    name = "sofa"
    semantic = "sofa"
    placement = "wall"
    rooms = ("living_room", "office", "bedroom", "lobby")
    slots = {"upholstery": UPHOLSTERY, "cushions": UPHOLSTERY, "legs": LEGS}
    max_triangles = 3000

    def _sample(self, rng, room_type):
        return _sample_upholstered(rng, (1.6, 2.6), 3)

    def _build(self, p):
        return _upholstered(p, p["seat_cushions"])

    def footprint(self, p):
        d = p["chaise_depth"] if p.get("chaise", "none") != "none" else p["depth"]
        return (p["width"], d, p["height"])


@register
class Armchair(FurnitureType):
    name = "armchair"
    semantic = "chair"
    placement = "corner"
    rooms = ("living_room", "bedroom", "office", "lobby")
    slots = {"upholstery": UPHOLSTERY, "cushions": UPHOLSTERY, "legs": LEGS}
    max_triangles = 2000

    def _sample(self, rng, room_type):
        p = _sample_upholstered(rng, (0.7, 1.0), 1)
        p["depth"] = uniform(rng, 0.75, 0.92)
        del p["chaise"], p["chaise_depth"]  # one seat: no chaise
        return p

    def _build(self, p):
        return _upholstered(p, 1)

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])


@register
class Chair(FurnitureType):
    """Dining chair (legs, seat, slatted/solid back) or office chair (five-star base on casters)."""

    name = "chair"
    semantic = "chair"
    placement = "free"
    rooms = ("living_room", "kitchen", "office", "meeting_room", "bedroom", "open_office")
    slots = {"frame": LEGS + ("plastic",), "seat": UPHOLSTERY + ("wood_oak", "wood_walnut", "plastic"),
             "base": ("metal_chrome", "metal_painted", "plastic")}
    max_triangles = 2000

    def _sample(self, rng, room_type):
        office = room_type in ("office", "meeting_room", "open_office") and rng.uniform() < 0.8
        if office:
            return {
                "variant": "office",
                "seat_width": uniform(rng, 0.46, 0.54), "seat_depth": uniform(rng, 0.44, 0.52),
                "seat_height": uniform(rng, 0.43, 0.52), "back_height": uniform(rng, 0.4, 0.65),
                "base_radius": uniform(rng, 0.3, 0.35), "armrests": bool(rng.uniform() < 0.6),
                "back_tilt": uniform(rng, 0.0, 0.15), "cushion_round": uniform(rng, 0.02, 0.05),
            }
        return {
            "variant": "dining",
            "seat_width": uniform(rng, 0.42, 0.5), "seat_depth": uniform(rng, 0.42, 0.52),
            "seat_height": uniform(rng, 0.44, 0.48), "back_height": uniform(rng, 0.35, 0.5),
            "leg_style": choice(rng, ["square", "round", "tapered"]),
            "leg_size": uniform(rng, 0.03, 0.045),
            "back_style": choice(rng, ["solid", "slats", "rails"]),
            "slats": int(rng.integers(2, 6)),
            "seat_thickness": uniform(rng, 0.025, 0.06),
        }

    def _build(self, p):
        parts = self._office(p) if p["variant"] == "office" else self._dining(p)
        return centre_parts(parts)[0]

    def _dining(self, p):
        w, d, sh = p["seat_width"], p["seat_depth"], p["seat_height"]
        top = sh + p["back_height"]
        ls, st = p["leg_size"], p["seat_thickness"]
        frame = []
        for sx in (-1, 1):
            for sy in (-1, 1):
                x, y = sx * (w / 2 - ls / 2), sy * (d / 2 - ls / 2)
                z1 = top if sy < 0 else sh - st
                if p["leg_style"] == "square":
                    frame.append(g.cbox(x, y, 0.0, ls, ls, z1))
                elif p["leg_style"] == "round":
                    frame.append(g.cylinder(x, y, 0.0, z1, ls / 2, sections=8))
                else:
                    frame.append(g.lathe([(0, 0), (ls * 0.3, 0), (ls / 2, z1), (0, z1)], sections=8).apply_translation([x, y, 0]))
        frame.append(g.box(-w / 2 + ls, w / 2 - ls, -d / 2 + ls * 0.2, -d / 2 + ls * 0.8, sh - st - 0.06, sh - st))
        y0, y1 = -d / 2 + ls * 0.2, -d / 2 + ls * 0.8
        bx0, bx1 = -w / 2 + ls, w / 2 - ls
        if p["back_style"] == "solid":
            frame.append(g.box(bx0, bx1, y0, y1, top - p["back_height"] * 0.6, top - 0.01))
        elif p["back_style"] == "slats":
            n = p["slats"]
            sw = (bx1 - bx0) / (2 * n - 1)
            for i in range(n):
                frame.append(g.box(bx0 + 2 * i * sw, bx0 + (2 * i + 1) * sw, y0, y1, sh + 0.05, top - 0.06))
            frame.append(g.box(bx0, bx1, y0, y1, top - 0.06, top - 0.01))
        else:  # rails
            n = p["slats"]
            span = p["back_height"] - 0.08
            for i in range(n):
                z = sh + 0.08 + span * i / max(n - 1, 1) * 0.9
                frame.append(g.box(bx0, bx1, y0, y1, z - 0.015, z + 0.015))
        seat = g.rounded_box(-w / 2, w / 2, -d / 2 + ls, d / 2, sh - st, sh, 0.01, axis="x")
        return [Part("frame", g.merge(frame), "frame"), Part("seat", seat, "seat")]

    def _office(self, p):
        w, d, sh = p["seat_width"], p["seat_depth"], p["seat_height"]
        R = p["base_radius"]
        base = [g.cylinder(0, 0, 0.06, 0.1, 0.04, sections=12)]
        for k in range(5):
            a = math.pi / 2 + 2 * math.pi * k / 5
            tip = (R * math.cos(a), R * math.sin(a))
            base.append(g.rod((0, 0, 0.08), (tip[0], tip[1], 0.07), 0.018, sections=6))
            base.append(g.cylinder(tip[0], tip[1], 0.0, 0.055, 0.025, sections=8))
        base.append(g.cylinder(0, 0, 0.1, sh - 0.08, 0.022, sections=12))
        base.append(g.box(-0.09, 0.09, -0.09, 0.09, sh - 0.08, sh - 0.07))
        seat = [g.rounded_box(-w / 2, w / 2, -d / 2, d / 2, sh - 0.07, sh, p["cushion_round"], axis="x")]
        bh = p["back_height"]
        tilt = p["back_tilt"]
        back = g.rounded_box(-w / 2 + 0.02, w / 2 - 0.02, -0.03, 0.03, 0.0, bh, p["cushion_round"] * 1.5, axis="y")
        # rotating about +X by +tilt moves the top of the back towards -Y (reclined)
        rot = trimesh.transformations.rotation_matrix(tilt, [1, 0, 0])
        back.apply_transform(rot)
        back.apply_translation([0, -d / 2 + 0.02, sh + 0.06])
        frame = [g.box(-0.03, 0.03, -d / 2 - 0.02, -d / 2 + 0.1, sh - 0.07, sh - 0.05),
                 g.box(-0.03, 0.03, -d / 2 - 0.02, -d / 2 + 0.01, sh - 0.05, sh + 0.12)]
        if p["armrests"]:
            for sx in (-1, 1):
                x = sx * (w / 2 + 0.02)
                frame.append(g.box(x - 0.015, x + 0.015, -0.05, 0.0, sh - 0.06, sh + 0.2))
                frame.append(g.rounded_box(x - 0.035, x + 0.035, -0.2, 0.12, sh + 0.2, sh + 0.23, 0.012, axis="y"))
        seat.append(back)
        return [Part("base", g.merge(base), "base"), Part("frame", g.merge(frame), "frame"),
                Part("seat", g.merge(seat), "seat")]


@register
class Stool(FurnitureType):
    """Stool: bar height (with a foot ring) or low; round or square seat; 3-4 legs or a pedestal."""

    name = "stool"
    semantic = "chair"
    placement = "free"
    rooms = ("kitchen", "living_room", "bedroom")
    slots = {"seat": ("wood_oak", "wood_walnut", "leather", "fabric", "plastic"), "frame": LEGS}
    max_triangles = 800

    def _sample(self, rng, room_type):
        bar = room_type == "kitchen" and rng.uniform() < 0.7
        return {"height": uniform(rng, 0.65, 0.8) if bar else uniform(rng, 0.42, 0.5), "bar": bool(bar),
                "seat_radius": uniform(rng, 0.16, 0.21), "seat_shape": choice(rng, ["round", "square"]),
                "seat_thickness": uniform(rng, 0.03, 0.07), "legs": choice(rng, [3, 4, 1]),
                "splay": uniform(rng, 0.0, 0.06)}

    def _build(self, p):
        h, r, st = p["height"], p["seat_radius"], p["seat_thickness"]
        zs = h - st
        if p["seat_shape"] == "round":
            seat = g.cylinder(0, 0, zs, h, r, sections=20)
        else:
            seat = g.rounded_box(-r, r, -r, r, zs, h, 0.02, axis="z")
        frame = []
        n = int(p["legs"])
        if n == 1:
            frame.append(g.cylinder(0, 0, 0.0, 0.02, r * 0.9, sections=20))
            frame.append(g.cylinder(0, 0, 0.02, zs, 0.025, sections=8))
            if p["bar"]:
                frame.append(g.cylinder(0, 0, h * 0.38, h * 0.38 + 0.015, r * 0.7, sections=16))
        else:
            top_r = r * 0.7
            foot_r = top_r + p["splay"] * h / 0.5
            for k in range(n):
                a = math.pi / 4 + 2 * math.pi * k / n
                frame.append(g.rod((foot_r * math.cos(a), foot_r * math.sin(a), 0.0),
                                   (top_r * math.cos(a), top_r * math.sin(a), zs), 0.015, sections=6))
            if p["bar"]:
                zr = h * 0.35
                rr = top_r + (foot_r - top_r) * (1 - zr / zs)
                for k in range(n):
                    a0, a1 = math.pi / 4 + 2 * math.pi * k / n, math.pi / 4 + 2 * math.pi * (k + 1) / n
                    frame.append(g.rod((rr * math.cos(a0), rr * math.sin(a0), zr), (rr * math.cos(a1), rr * math.sin(a1), zr),
                                       0.01, sections=6))
        return centre_parts([Part("seat", seat, "seat"), Part("frame", g.merge(frame), "frame")])[0]
