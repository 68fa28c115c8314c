"""Case furniture: bed, nightstand, wardrobe, bookshelf (with books), sideboard.

Shared helpers build a carcass (a box set back from the front by the front thickness) and fronts
(doors or drawers with handles) that occupy the front ``FRONT`` metres of the footprint.
"""

from __future__ import annotations

import numpy as np

from . import _geometry as g
from .base import BOOKS, LEGS, METAL, UPHOLSTERY, WOOD, FurnitureType, Part, Surface, choice, r4, register, uniform

FRONT = 0.045  # front zone depth: door/drawer thickness (0.02) + handle projection (0.025)
HANDLES = ("bar", "knob", "none")


def fronts(x0: float, x1: float, z0: float, z1: float, y_front: float, n: int, horizontal: bool,
           handle: str, gap: float = 0.004) -> tuple[list, list]:
    """n door/drawer panels tiling [x0, x1] x [z0, z1] on the face y = y_front - FRONT..y_front - 0.025.

    Returns (panels, handles); handles stick out up to y_front.
    """
    yb, yp = y_front - FRONT, y_front - 0.025
    panels, knobs = [], []
    for i in range(n):
        if horizontal:  # drawers stacked in z
            a, b = z0 + (z1 - z0) * i / n, z0 + (z1 - z0) * (i + 1) / n
            panels.append(g.box(x0 + gap, x1 - gap, yb, yp, a + gap, b - gap))
            cx, cz = (x0 + x1) / 2, (a + b) / 2 + (b - a) * 0.2
            if handle == "bar":
                hw = min(0.16, (x1 - x0) * 0.4)
                knobs.append(g.box(cx - hw / 2, cx + hw / 2, yp, y_front, cz - 0.008, cz + 0.008))
            elif handle == "knob":
                knobs.append(g.box(cx - 0.012, cx + 0.012, yp, y_front, cz - 0.012, cz + 0.012))
        else:  # doors side by side, handles next to the meeting edges
            a, b = x0 + (x1 - x0) * i / n, x0 + (x1 - x0) * (i + 1) / n
            panels.append(g.box(a + gap, b - gap, yb, yp, z0 + gap, z1 - gap))
            hx = b - 0.04 if i % 2 == 0 else a + 0.04
            if n == 1:
                hx = b - 0.04
            cz = z0 + min(z1 - z0, 1.9) * 0.55 if z1 - z0 > 1.0 else (z0 + z1) / 2
            if handle == "bar":
                hl = min(0.3, (z1 - z0) * 0.4)
                knobs.append(g.box(hx - 0.008, hx + 0.008, yp, y_front, cz - hl / 2, cz + hl / 2))
            elif handle == "knob":
                knobs.append(g.box(hx - 0.012, hx + 0.012, yp, y_front, cz - 0.012, cz + 0.012))
    if handle == "none":  # keep the footprint's front face: thin push-to-open strips
        knobs.append(g.box(x0 + gap, x0 + 0.02, yp, y_front, z0 + gap, z0 + 0.02))
    return panels, knobs


def base_legs(w: float, d: float, style: str, h: float, size: float = 0.035) -> list:
    """Plinth or four legs under a carcass of plan size w x d (back at -d/2, front zone excluded)."""
    if h <= 0:
        return []
    if style == "plinth":
        return [g.box(-w / 2 + 0.03, w / 2 - 0.03, -d / 2 + 0.01, d / 2 - FRONT - 0.03, 0.0, h)]
    out = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            x, y = sx * (w / 2 - 0.05), (-d / 2 + 0.05) if sy < 0 else (d / 2 - FRONT - 0.05)
            if style == "round":
                out.append(g.cylinder(x, y, 0.0, h, size / 2, sections=8))
            else:
                out.append(g.cbox(x, y, 0.0, size, size, h))
    return out


def case_parts(body, panels: list, knobs: list, legs: list = ()) -> list[Part]:
    """The parts of a carcass with fronts: ``body`` (a mesh), fronts, then handles and legs where there are any."""
    parts = [Part("body", body, "body"), Part("fronts", g.merge(panels), "fronts")]
    if knobs:
        parts.append(Part("handles", g.merge(knobs), "handles"))
    if legs:
        parts.append(Part("legs", g.merge(legs), "legs"))
    return parts


def top_surface(p: dict) -> list[Surface]:
    """The support surface on top of a carcass (``p["width"] x p["depth"]`` at ``p["height"]``), 2 cm in
    from the edges and behind the front zone."""
    w, d = p["width"], p["depth"]
    return [Surface(z=p["height"], rect=(-w / 2 + 0.02, -d / 2 + 0.02, w / 2 - 0.02, d / 2 - FRONT))]


CASE = WOOD + ("metal_painted", "plastic")


@register
class Nightstand(FurnitureType):
    name = "nightstand"
    semantic = "night_stand"
    placement = "wall"
    rooms = ("bedroom",)
    slots = {"body": CASE, "fronts": CASE, "handles": METAL + ("wood_oak",), "legs": LEGS}
    max_triangles = 600

    def _sample(self, rng, room_type):
        base = choice(rng, ["plinth", "square", "round", "none"])
        return {
            "width": uniform(rng, 0.4, 0.6), "depth": uniform(rng, 0.35, 0.45), "height": uniform(rng, 0.45, 0.65),
            "drawers": int(rng.integers(0, 4)), "handle": choice(rng, HANDLES), "base": base,
            "base_height": 0.0 if base == "none" else uniform(rng, 0.05, 0.18 if base != "plinth" else 0.08),
        }

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, d, h, bh = p["width"], p["depth"], p["height"], p["base_height"]
        body = [g.box(-w / 2, w / 2, -d / 2, d / 2 - FRONT, bh, h)]
        n = p["drawers"]
        if n:
            panels, knobs = fronts(-w / 2, w / 2, bh, h - 0.02, d / 2, n, True, p["handle"])
        else:  # open niche with a door-less shelf: a front lip
            panels, knobs = fronts(-w / 2, w / 2, bh, bh + (h - bh) * 0.45, d / 2, 1, True, p["handle"])
        return case_parts(g.merge(body), panels, knobs, base_legs(w, d, p["base"], bh))

    def surfaces(self, p):
        return top_surface(p)


@register
class Sideboard(FurnitureType):
    """Low cabinet / sideboard / TV bench: doors and optional drawer row, on plinth or legs."""

    name = "sideboard"
    semantic = "cabinet"
    placement = "wall"
    rooms = ("living_room", "kitchen", "office", "meeting_room", "corridor", "bedroom", "lobby", "open_office")
    slots = {"body": CASE, "fronts": CASE + ("glass",), "handles": METAL + ("wood_oak",), "legs": LEGS}
    max_triangles = 1200

    def _sample(self, rng, room_type):
        base = choice(rng, ["plinth", "square", "round", "none"])
        w = uniform(rng, 0.8, 2.0)
        return {
            "width": w, "depth": uniform(rng, 0.38, 0.5), "height": uniform(rng, 0.55, 0.95),
            "doors": int(rng.integers(max(1, int(w / 0.6)), max(2, int(w / 0.4)) + 1)),
            "drawer_row": bool(rng.uniform() < 0.5), "handle": choice(rng, HANDLES), "base": base,
            "base_height": 0.0 if base == "none" else uniform(rng, 0.06, 0.2 if base != "plinth" else 0.1),
        }

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, d, h, bh = p["width"], p["depth"], p["height"], p["base_height"]
        body = g.box(-w / 2, w / 2, -d / 2, d / 2 - FRONT, bh, h)
        top_z = h - 0.02
        panels, knobs = [], []
        if p["drawer_row"]:
            dz = 0.16
            for i in range(p["doors"]):
                a = -w / 2 + w * i / p["doors"]
                pa, kn = fronts(a, a + w / p["doors"], top_z - dz, top_z, d / 2, 1, True, p["handle"])
                panels += pa
                knobs += kn
            top_z -= dz
        pa, kn = fronts(-w / 2, w / 2, bh, top_z, d / 2, p["doors"], False, p["handle"])
        panels += pa
        knobs += kn
        return case_parts(body, panels, knobs, base_legs(w, d, p["base"], bh))

    def surfaces(self, p):
        return top_surface(p)


@register
class Wardrobe(FurnitureType):
    name = "wardrobe"
    semantic = "cabinet"
    placement = "wall"
    rooms = ("bedroom", "corridor")
    slots = {"body": CASE, "fronts": CASE + ("glass",), "handles": METAL + ("wood_oak",), "legs": LEGS}
    max_triangles = 1200

    def _sample(self, rng, room_type):
        w = uniform(rng, 0.8, 2.4)
        base = choice(rng, ["plinth", "square", "none"])
        return {
            "width": w, "depth": uniform(rng, 0.55, 0.65), "height": uniform(rng, 1.8, 2.4),
            "doors": int(rng.integers(max(1, int(w / 0.6)), max(2, int(w / 0.45)) + 1)),
            "drawers": int(rng.integers(0, 3)), "handle": choice(rng, ["bar", "knob", "none"]),
            "base": base, "base_height": 0.0 if base == "none" else uniform(rng, 0.05, 0.12),
            "cornice": bool(rng.uniform() < 0.4),
        }

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, d, h, bh = p["width"], p["depth"], p["height"], p["base_height"]
        body = [g.box(-w / 2, w / 2, -d / 2, d / 2 - FRONT, bh, h - (0.04 if p["cornice"] else 0.0))]
        if p["cornice"]:
            body.append(g.box(-w / 2, w / 2, -d / 2, d / 2 - 0.025, h - 0.04, h))
        top = h - (0.04 if p["cornice"] else 0.0)
        z0 = bh
        panels, knobs = [], []
        n_dr = p["drawers"]
        if n_dr:
            dz = 0.2 * n_dr
            pa, kn = fronts(-w / 2, w / 2, bh, bh + dz, d / 2, n_dr, True, p["handle"])
            panels += pa
            knobs += kn
            z0 = bh + dz
        pa, kn = fronts(-w / 2, w / 2, z0, top, d / 2, p["doors"], False, p["handle"])
        panels += pa
        knobs += kn
        return case_parts(g.merge(body), panels, knobs, base_legs(w, d, p["base"], bh, 0.05))


def book_meshes(x0: float, x1: float, y0: float, y1: float, z0: float, z_max: float, seed: int,
                fill: float, n_slots: int) -> list[list]:
    """Books standing (and sometimes lying) on one shelf span, grouped by colour slot.

    The layout comes from ``np.random.default_rng(seed)``: a pure function of the numbers passed in.
    """
    rng = np.random.default_rng(seed)
    groups = [[] for _ in range(n_slots)]
    x = x0 + 0.01
    gap_h = z_max - z0
    depth = y1 - y0
    while x < x1 - 0.03:
        if rng.uniform() > fill:
            x += rng.uniform(0.05, 0.2)
            continue
        if rng.uniform() < 0.12 and x1 - x > 0.3 and gap_h > 0.12:  # a lying stack
            bw = rng.uniform(0.15, 0.25)
            zc = z0
            for _ in range(int(rng.integers(2, 5))):
                t = rng.uniform(0.02, 0.05)
                if zc + t > z0 + gap_h * 0.8:
                    break
                bd = depth * rng.uniform(0.6, 0.95)
                groups[int(rng.integers(n_slots))].append(g.box(x, x + bw, y0, y0 + bd, zc, zc + t))
                zc += t
            x += bw + 0.01
            continue
        t = rng.uniform(0.018, 0.06)
        if x + t > x1 - 0.01:
            break
        bh = min(gap_h * rng.uniform(0.55, 0.92), 0.36)
        bd = depth * rng.uniform(0.65, 0.95)
        groups[int(rng.integers(n_slots))].append(g.box(x, x + t, y0, y0 + bd, z0, z0 + bh))
        x += t + rng.uniform(0.0, 0.004)
    return groups


@register
class Bookshelf(FurnitureType):
    """Open shelving unit with n shelves of books (book layout from the params' ``books_seed``)."""

    name = "bookshelf"
    semantic = "bookshelf"
    placement = "wall"
    rooms = ("living_room", "office", "bedroom", "meeting_room", "corridor", "open_office", "lobby")
    slots = {"frame": WOOD + ("metal_painted",), "back": WOOD + ("painted_plaster", "metal_painted"),
             "book_a": BOOKS, "book_b": BOOKS, "book_c": BOOKS, "book_d": BOOKS}
    max_triangles = 4000

    def _sample(self, rng, room_type):
        h = uniform(rng, 0.8, 2.2)
        return {
            "width": uniform(rng, 0.6, 1.6), "depth": uniform(rng, 0.25, 0.4), "height": h,
            "shelves": int(rng.integers(max(2, int(h / 0.45)), max(3, int(h / 0.32)) + 1)),
            "board": uniform(rng, 0.018, 0.035), "back_panel": bool(rng.uniform() < 0.6),
            "fill": uniform(rng, 0.3, 0.95), "books_seed": int(rng.integers(0, 2**31 - 1)),
            "uprights": int(rng.integers(0, 3)),
        }

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _levels(self, p):
        """z of the top face of each shelf board (bottom shelf first), plus the top board."""
        h, t, n = p["height"], p["board"], p["shelves"]
        z0 = 0.06
        return [z0 + t + (h - t - z0 - t) * i / n for i in range(n)]

    def _build(self, p):
        w, d, h, t = p["width"], p["depth"], p["height"], p["board"]
        frame = [g.box(-w / 2, -w / 2 + t, -d / 2, d / 2, 0.0, h), g.box(w / 2 - t, w / 2, -d / 2, d / 2, 0.0, h),
                 g.box(-w / 2 + t, w / 2 - t, -d / 2, d / 2, h - t, h),
                 g.box(-w / 2 + t, w / 2 - t, -d / 2 + 0.01, d / 2 - 0.01, 0.0, 0.06)]
        levels = self._levels(p)
        for z in levels:
            frame.append(g.box(-w / 2 + t, w / 2 - t, -d / 2, d / 2, z - t, z))
        nu = p["uprights"]
        spans = [(-w / 2 + t + (w - 2 * t) * i / (nu + 1), -w / 2 + t + (w - 2 * t) * (i + 1) / (nu + 1)) for i in range(nu + 1)]
        for i in range(1, nu + 1):
            x = spans[i][0]
            for k, z in enumerate(levels):
                ztop = levels[k + 1] - t if k + 1 < len(levels) else h - t
                frame.append(g.box(x - t / 2, x + t / 2, -d / 2, d / 2, z, ztop))
        parts = [Part("frame", g.merge(frame), "frame")]
        yb = -d / 2
        if p["back_panel"]:
            parts.append(Part("back", g.box(-w / 2 + t, w / 2 - t, -d / 2, -d / 2 + 0.008, 0.06, h - t), "back"))
            yb = -d / 2 + 0.008
        groups = [[] for _ in range(4)]
        for k, z in enumerate(levels):
            ztop = levels[k + 1] - t if k + 1 < len(levels) else h - t
            for j, (a, b) in enumerate(spans):
                a2, b2 = (a + t / 2 if j > 0 else a), (b - t / 2 if j < nu else b)
                seed = (p["books_seed"] + 7919 * k + 104729 * j) % (2**31 - 1)
                for slot, ms in enumerate(book_meshes(a2, b2, yb + 0.005, d / 2 - 0.01, z, ztop, seed, p["fill"], 4)):
                    groups[slot] += ms
        for slot, ms in zip("abcd", groups):
            if ms:
                parts.append(Part(f"books_{slot}", g.merge(ms), f"book_{slot}"))
        return parts

    def surfaces(self, p):
        w, d = p["width"], p["depth"]
        if p["height"] > 1.5:
            return []
        return [Surface(z=p["height"], rect=(-w / 2 + 0.02, -d / 2 + 0.02, w / 2 - 0.02, d / 2 - 0.02))]


@register
class Bed(FurnitureType):
    """Bed with frame, headboard, mattress, duvet and pillows; headboard against the wall (-Y)."""

    name = "bed"
    semantic = "bed"
    placement = "wall"
    rooms = ("bedroom",)
    slots = {"frame": WOOD + UPHOLSTERY, "legs": LEGS, "mattress": ("fabric",), "duvet": ("fabric", "velvet"),
             "pillows": ("fabric", "velvet")}
    max_triangles = 2000

    def _sample(self, rng, room_type):
        w = choice(rng, [0.9, 1.2, 1.4, 1.6, 1.8, 2.0])
        return {
            "width": r4(float(w) + 0.06), "length": uniform(rng, 2.05, 2.2),
            "frame_height": uniform(rng, 0.2, 0.38), "mattress_thickness": uniform(rng, 0.16, 0.28),
            "headboard": choice(rng, ["panel", "upholstered", "slats", "none"]),
            "headboard_height": uniform(rng, 0.85, 1.3), "leg_style": choice(rng, ["block", "round", "plinth"]),
            "leg_height": uniform(rng, 0.08, 0.2), "pillows": int(rng.integers(1, 3)) * (1 if w < 1.3 else 2),
            "duvet_cover": uniform(rng, 0.55, 0.8), "footboard": bool(rng.uniform() < 0.25),
        }

    def footprint(self, p):
        pillow_top = p["frame_height"] + p["mattress_thickness"] + 0.12
        h = max(pillow_top, p["headboard_height"] if p["headboard"] != "none" else 0.0)
        return (p["width"], p["length"], h)

    def _build(self, p):
        w, L = p["width"], p["length"]
        fh, mt, lh = p["frame_height"], p["mattress_thickness"], p["leg_height"]
        lh = min(lh, fh - 0.06)
        y0, y1 = -L / 2, L / 2
        hb_t = 0.06 if p["headboard"] != "none" else 0.0
        frame = [g.box(-w / 2, w / 2, y0 + hb_t, y1, lh, fh)]
        style = p["headboard"]
        hh = p["headboard_height"]
        if style == "panel":
            frame.append(g.box(-w / 2, w / 2, y0, y0 + hb_t, 0.0, hh))
        elif style == "upholstered":
            frame.append(g.rounded_box(-w / 2, w / 2, y0, y0 + hb_t, 0.0, hh, 0.03, axis="x"))
        elif style == "slats":
            frame.append(g.box(-w / 2, -w / 2 + 0.05, y0, y0 + hb_t, 0.0, hh))
            frame.append(g.box(w / 2 - 0.05, w / 2, y0, y0 + hb_t, 0.0, hh))
            frame.append(g.box(-w / 2 + 0.05, w / 2 - 0.05, y0 + 0.01, y0 + hb_t - 0.01, hh - 0.08, hh))
            n = max(3, int(w / 0.15))
            span = (w - 0.1) / n
            for i in range(n):
                a = -w / 2 + 0.05 + i * span
                frame.append(g.box(a + span * 0.25, a + span * 0.75, y0 + 0.015, y0 + hb_t - 0.015, fh, hh - 0.08))
        if p["footboard"]:
            frame.append(g.box(-w / 2, w / 2, y1 - 0.04, y1, lh, fh + 0.12))
        legs = []
        if p["leg_style"] == "plinth":
            legs.append(g.box(-w / 2 + 0.05, w / 2 - 0.05, y0 + hb_t + 0.05, y1 - 0.05, 0.0, lh))
        else:
            for sx in (-1, 1):
                for y in (y0 + hb_t + 0.06, y1 - 0.06):
                    if p["leg_style"] == "round":
                        legs.append(g.cylinder(sx * (w / 2 - 0.06), y, 0.0, lh, 0.025, sections=8))
                    else:
                        legs.append(g.cbox(sx * (w / 2 - 0.06), y, 0.0, 0.06, 0.06, lh))
        m_y0, m_y1 = y0 + hb_t + 0.02, y1 - (0.05 if p["footboard"] else 0.02)
        mx = w / 2 - 0.03
        mtop = fh + mt
        mattress = g.rounded_box(-mx, mx, m_y0, m_y1, fh, mtop, 0.04, axis="y")
        dy0 = m_y1 - (m_y1 - m_y0) * p["duvet_cover"]
        duvet = g.rounded_box(-w / 2 + 0.005, w / 2 - 0.005, dy0, m_y1 + 0.015, mtop - mt * 0.6, mtop + 0.04, 0.05, axis="y")
        pillows = []
        n = p["pillows"]
        pw = min(0.7, (2 * mx - 0.04) / n - 0.02)
        for i in range(n):
            cx = (i - (n - 1) / 2) * ((2 * mx - 0.04) / n)
            py0 = m_y0 + 0.03
            pillows.append(g.rounded_box(cx - pw / 2, cx + pw / 2, py0, py0 + 0.4, mtop, mtop + 0.12, 0.05, axis="x"))
        parts = [Part("frame", g.merge(frame), "frame"), Part("mattress", mattress, "mattress"),
                 Part("duvet", duvet, "duvet"), Part("pillows", g.merge(pillows), "pillows")]
        if legs:
            parts.append(Part("legs", g.merge(legs), "legs"))
        return parts


@register
class OfficeCabinet(FurnitureType):
    """Office storage: a filing cabinet (2-4 drawers) or a cupboard with doors, optionally tall."""

    name = "office_cabinet"
    semantic = "cabinet"
    placement = "wall"
    rooms = ("office", "meeting_room", "open_office", "corridor", "lobby")
    slots = {"body": ("metal_painted", "wood_painted", "wood_oak", "plastic"),
             "fronts": ("metal_painted", "wood_painted", "wood_oak", "plastic", "glass"), "handles": METAL}
    max_triangles = 600

    def _sample(self, rng, room_type):
        variant = choice(rng, ["filing", "cupboard"])
        if variant == "filing":
            return {"variant": variant, "width": uniform(rng, 0.4, 0.5), "depth": uniform(rng, 0.55, 0.65),
                    "height": uniform(rng, 0.7, 1.35), "drawers": int(rng.integers(2, 5)), "doors": 1,
                    "handle": choice(rng, ["bar", "knob"]), "plinth": uniform(rng, 0.0, 0.05)}
        return {"variant": variant, "width": uniform(rng, 0.8, 1.2), "depth": uniform(rng, 0.4, 0.5),
                "height": uniform(rng, 0.75, 2.0), "drawers": 0, "doors": int(rng.integers(1, 3)),
                "handle": choice(rng, ["bar", "knob", "none"]), "plinth": uniform(rng, 0.0, 0.08)}

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, d, h, ph = p["width"], p["depth"], p["height"], p["plinth"]
        body = [g.box(-w / 2, w / 2, -d / 2, d / 2 - FRONT, 0.0, h)]
        z0 = max(ph, 0.0)
        if p["variant"] == "filing":
            panels, knobs = fronts(-w / 2, w / 2, z0, h - 0.01, d / 2, p["drawers"], True, p["handle"])
        else:
            panels, knobs = fronts(-w / 2, w / 2, z0, h - 0.01, d / 2, p["doors"], False, p["handle"])
        return case_parts(g.merge(body), panels, knobs)

    def surfaces(self, p):
        return [] if p["height"] > 1.4 else top_surface(p)
