"""Hall and locker-room furniture: shoe_cabinet, bench (with shoes), coat_rack (with coats), locker.

What lines the corridors, entrances and lobbies of homes and offices: low cabinets and benches along
the walls, coat stands in the corners, banks of steel lockers.
"""

from __future__ import annotations

import math

from . import _geometry as g
from .base import (
    LEGS,
    METAL,
    UPHOLSTERY,
    WOOD,
    FurnitureType,
    Part,
    Surface,
    centre_parts,
    choice,
    r4,
    register,
    uniform,
)
from .storage import CASE, FRONT, base_legs, case_parts, fronts, top_surface

HALLS = ("corridor", "lobby")


@register
class ShoeCabinet(FurnitureType):
    """A shallow low cabinet with tilt-out doors (or drawers) on a plinth or legs."""

    name = "shoe_cabinet"
    semantic = "cabinet"
    placement = "wall"
    rooms = HALLS + ("bedroom",)
    slots = {"body": CASE, "fronts": CASE, "handles": METAL + ("wood_oak",), "legs": LEGS}
    max_triangles = 700

    def _sample(self, rng, room_type):
        w = uniform(rng, 0.6, 1.4)
        base = choice(rng, ["plinth", "square", "none"])
        return {"width": w, "depth": uniform(rng, 0.24, 0.36), "height": uniform(rng, 0.8, 1.25),
                "doors": int(rng.integers(2, 4)), "handle": choice(rng, ["bar", "knob", "none"]), "base": base,
                "base_height": 0.0 if base == "none" else uniform(rng, 0.05, 0.12)}

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, d, h, bh = p["width"], p["depth"], p["height"], p["base_height"]
        body = g.box(-w / 2, w / 2, -d / 2, d / 2 - FRONT, bh, h)
        panels, knobs = fronts(-w / 2, w / 2, bh, h - 0.01, d / 2, p["doors"], True, p["handle"])
        return case_parts(body, panels, knobs, base_legs(w, d, p["base"], bh))

    def surfaces(self, p):
        return top_surface(p)


def _shoe(x: float, y: float, length: float, yaw: float) -> object:
    """One shoe: a low sole slab and a rounded upper, along local +Y rotated by ``yaw`` degrees."""
    sole = g.cbox(0.0, 0.0, 0.0, 0.1, length, 0.025)
    upper = g.rounded_box(-0.045, 0.045, -length / 2, length * 0.15, 0.025, 0.11, 0.03, "y", 3)
    return g.rotate_z(g.merge([sole, upper]), yaw).apply_translation((x, y, 0.0))


@register
class Bench(FurnitureType):
    """A hall bench: a seat board or cushion on a frame, sometimes a shoe shelf, shoes beneath."""

    name = "bench"
    semantic = "otherfurniture"
    placement = "wall"
    rooms = HALLS + ("bathroom", "bedroom")
    slots = {"seat": WOOD + UPHOLSTERY, "frame": LEGS, "shoes": ("leather", "fabric", "rubber")}
    max_triangles = 1600

    def _sample(self, rng, room_type):
        w = uniform(rng, 0.8, 1.6)
        n = int(rng.integers(0, 4))
        shoes = [[uniform(rng, -w / 2 + 0.2, w / 2 - 0.2), uniform(rng, 0.24, 0.3), uniform(rng, -15.0, 15.0)]
                 for _ in range(n)]
        return {"width": w, "depth": uniform(rng, 0.32, 0.42), "height": uniform(rng, 0.42, 0.5),
                "shelf": bool(rng.uniform() < 0.5), "cushion": bool(rng.uniform() < 0.4), "shoes": shoes}

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, d, h = p["width"], p["depth"], p["height"]
        t = 0.04
        frame = [g.cbox(sx * (w / 2 - 0.03), sy * (d / 2 - 0.03), 0.0, 0.04, 0.04, h - t)
                 for sx in (-1, 1) for sy in (-1, 1)]
        if p["shelf"]:
            frame.append(g.box(-w / 2 + 0.05, w / 2 - 0.05, -d / 2 + 0.02, d / 2 - 0.02, 0.12, 0.14))
        parts = [Part("seat", g.box(-w / 2, w / 2, -d / 2, d / 2, h - t, h), "seat"),
                 Part("frame", g.merge(frame), "frame")]
        if p["cushion"]:
            parts[0] = Part("seat", g.merge([g.box(-w / 2, w / 2, -d / 2, d / 2, h - t, h - 0.02),
                                             g.rounded_box(-w / 2 + 0.01, w / 2 - 0.01, -d / 2 + 0.01, d / 2 - 0.01,
                                                           h - 0.021, h, 0.008, "x", 2)]), "seat")
        z0 = 0.14 if p["shelf"] else 0.0
        shoes = []
        for x, length, yaw in p["shoes"]:
            s = _shoe(x, 0.0, min(length, d - 0.06), yaw).apply_translation((0.0, 0.0, z0 + 0.001))
            shoes.append(s)
        if shoes:
            parts.append(Part("shoes", g.merge(shoes), "shoes"))
        return parts

    def surfaces(self, p):
        return [Surface(z=p["height"], rect=(-p["width"] / 2 + 0.03, -p["depth"] / 2 + 0.03,
                                             p["width"] / 2 - 0.03, p["depth"] / 2 - 0.03))]


@register
class CoatRack(FurnitureType):
    """A coat stand: a pole on a base with hooks and the coats hanging from them."""

    name = "coat_rack"
    semantic = "otherfurniture"
    placement = "corner"
    rooms = HALLS + ("bedroom", "office")
    slots = {"stand": WOOD + METAL, "coats": ("fabric", "velvet", "leather")}
    max_triangles = 1400

    def _sample(self, rng, room_type):
        n = int(rng.integers(1, 5))
        return {"height": uniform(rng, 1.7, 1.9), "radius": uniform(rng, 0.22, 0.3),
                "coats": [[r4(360.0 * k / n + float(rng.uniform(-20, 20))), uniform(rng, 0.7, 1.05),
                           uniform(rng, 0.35, 0.5)] for k in range(n)]}

    def _build(self, p):
        h, r = p["height"], p["radius"]
        stand = [g.cylinder(0.0, 0.0, 0.0, 0.025, r * 0.8, sections=16), g.cylinder(0.0, 0.0, 0.025, h, 0.018, 8)]
        coats = []
        for yaw, length, width in p["coats"]:
            a = math.radians(yaw)
            ux, uy = math.cos(a), math.sin(a)
            stand.append(g.rod((0.0, 0.0, h - 0.1), (ux * 0.12, uy * 0.12, h - 0.04), 0.008))
            top = h - 0.08
            bottom = max(top - length, 0.3)
            depth = min(0.14, r - 0.12)
            # the coat hangs outside the pole, its back against it: a slab tangent to the hook's direction
            c = g.box(-width / 2, width / 2, 0.0, depth, bottom, top)
            coats.append(g.rotate_z(c, yaw - 90.0).apply_translation((ux * 0.03, uy * 0.03, 0.0)))
        parts = [Part("stand", g.merge(stand), "stand")]
        if coats:
            parts.append(Part("coats", g.merge(coats), "coats"))
        return centre_parts(parts)[0]


@register
class Locker(FurnitureType):
    """A bank of steel lockers: one to three tiers of doors per column, vents and handles."""

    name = "locker"
    semantic = "cabinet"
    placement = "wall"
    rooms = ("corridor", "open_office", "office", "lobby")
    slots = {"body": ("metal_painted",), "fronts": ("metal_painted", "wood_painted"), "handles": METAL, "legs": METAL}
    max_triangles = 2400

    def _sample(self, rng, room_type):
        cols = int(rng.integers(2, 6))
        return {"columns": cols, "column_width": uniform(rng, 0.3, 0.4), "depth": uniform(rng, 0.45, 0.5),
                "height": uniform(rng, 1.75, 1.95), "tiers": int(rng.integers(1, 4)), "base_height": 0.1}

    def footprint(self, p):
        return (p["columns"] * p["column_width"], p["depth"], p["height"])

    def _build(self, p):
        cw, d, h, bh = p["column_width"], p["depth"], p["height"], p["base_height"]
        w = p["columns"] * cw
        body = g.box(-w / 2, w / 2, -d / 2, d / 2 - FRONT, bh, h)
        panels, knobs = [], []
        for c in range(p["columns"]):
            x0 = -w / 2 + c * cw
            pa, kn = fronts(x0, x0 + cw, bh, h - 0.01, d / 2, p["tiers"], True, "bar")
            panels += pa
            knobs += kn
        return case_parts(body, panels, knobs, base_legs(w, d, "plinth", bh))

    def surfaces(self, p):
        return top_surface({"width": p["columns"] * p["column_width"], "depth": p["depth"], "height": p["height"]})
