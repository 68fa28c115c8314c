"""Soft furnishings and decor: rug, plant (seeded leaf layout), vase, book_stack, bowl."""

from __future__ import annotations

import math

import numpy as np
import trimesh

from . import _geometry as g
from .base import BOOKS, FurnitureType, Part, centre_parts, choice, register, uniform


@register
class Rug(FurnitureType):
    """Flat rug on the floor (rectangle, round or oval), optionally with a border band."""

    name = "rug"
    semantic = "floor_mat"
    placement = "free"
    rooms = ("living_room", "bedroom", "office", "corridor", "meeting_room", "lobby", "kitchen")
    slots = {"rug": ("carpet", "fabric"), "border": ("carpet", "fabric")}
    max_triangles = 400

    def _sample(self, rng, room_type):
        shape = choice(rng, ["rect", "rect", "round", "oval"])
        if room_type in ("corridor", "kitchen"):  # a runner
            shape = "rect"
            w, d = uniform(rng, 2.0, 4.5) if room_type == "corridor" else uniform(rng, 1.2, 2.2), uniform(rng, 0.6, 0.9)
        elif shape == "round":
            w = uniform(rng, 1.2, 2.2)
            d = w
        else:
            w, d = uniform(rng, 1.4, 3.2), uniform(rng, 1.0, 2.4)
        return {"shape": shape, "width": w, "depth": d, "thickness": uniform(rng, 0.006, 0.02),
                "border": uniform(rng, 0.04, 0.15) if rng.uniform() < 0.5 else 0.0}

    def footprint(self, p):
        return (p["width"], p["depth"], p["thickness"])

    def _build(self, p):
        w, d, t, b = p["width"], p["depth"], p["thickness"], p["border"]
        def slab(sx, sy, z0, z1):
            if p["shape"] == "rect":
                return g.box(-sx / 2, sx / 2, -sy / 2, sy / 2, z0, z1)
            m = g.cylinder(0, 0, z0, z1, 0.5, sections=48)
            m.vertices[:, 0] *= sx
            m.vertices[:, 1] *= sy
            return m
        if b > 0:
            # border: the full slab; field: a slightly raised inner slab (a visible second material)
            return [Part("border", slab(w, d, 0.0, t * 0.9), "border"),
                    Part("rug", slab(w - 2 * b, d - 2 * b, t * 0.9 - 0.001, t), "rug")]
        return [Part("rug", slab(w, d, 0.0, t), "rug")]


def _leaf(length: float, width: float, thickness: float = 0.003) -> trimesh.Trimesh:
    """Flat lens-shaped leaf along +X from the origin, width along Y, thickness along Z."""
    n = 4
    pts = [(0.0, 0.0)]
    for k in range(1, n):
        s = k / n
        pts.append((length * s, -width / 2 * math.sin(math.pi * s) ** 0.8))
    pts.append((length, 0.0))
    for k in range(n - 1, 0, -1):
        s = k / n
        pts.append((length * s, width / 2 * math.sin(math.pi * s) ** 0.8))
    return g.prism(np.array(pts), -thickness / 2, thickness / 2, "z")


def _place(mesh: trimesh.Trimesh, pitch: float, yaw: float, roll: float, origin) -> trimesh.Trimesh:
    """Rotate a leaf (roll about its axis, pitch up, yaw about Z) and move its base to ``origin``."""
    r = trimesh.transformations.rotation_matrix
    m = r(yaw, [0, 0, 1]) @ r(-pitch, [0, 1, 0]) @ r(roll, [1, 0, 0])
    m[:3, 3] = origin
    mesh.apply_transform(m)
    return mesh


@register
class Plant(FurnitureType):
    """Potted plant: pot, soil, stems and leaves laid out by ``np.random.default_rng(params['leaf_seed'])``.

    Styles: "rosette" (strap leaves from the soil), "bush" (leaves on short stems), "tree" (a trunk
    with a leafy crown). ``size`` "small" plants stand on surfaces, "floor" plants on the floor.
    """

    name = "plant"
    semantic = "plant"
    placement = "corner"
    rooms = ("living_room", "kitchen", "bedroom", "bathroom", "office", "corridor", "meeting_room", "lobby", "open_office")
    slots = {"pot": ("ceramic", "concrete", "plastic", "metal_painted"), "soil": ("concrete",),
             "stems": ("wood_walnut", "plant_leaf"), "leaves": ("plant_leaf",)}
    max_triangles = 5000

    def placement_for(self, params: dict) -> str:
        return "on_surface" if params["size"] == "small" else "corner"

    def _sample(self, rng, room_type):
        small = bool(rng.uniform() < 0.4)
        style = choice(rng, ["rosette", "bush"] if small else ["rosette", "bush", "tree"])
        if small:
            pr, ph, height = uniform(rng, 0.05, 0.1), uniform(rng, 0.07, 0.14), uniform(rng, 0.2, 0.45)
        else:
            pr, ph, height = uniform(rng, 0.12, 0.25), uniform(rng, 0.2, 0.45), uniform(rng, 0.6, 1.8)
        return {"size": "small" if small else "floor", "style": style, "pot_radius": pr, "pot_height": ph,
                "pot_shape": choice(rng, ["cylinder", "tapered", "bowl"]), "height": height,
                "spread": uniform(rng, 0.6, 1.3), "leaf_count": int(rng.integers(12, 60 if not small else 30)),
                "leaf_length": uniform(rng, 0.1, 0.35) if not small else uniform(rng, 0.05, 0.15),
                "leaf_aspect": uniform(rng, 0.15, 0.5), "leaf_seed": int(rng.integers(0, 2**31 - 1))}

    def _build(self, p):
        pr, ph, H = p["pot_radius"], p["pot_height"], p["height"]
        shape = p["pot_shape"]
        if shape == "tapered":
            prof = [(0, 0), (pr * 0.75, 0), (pr, ph), (0, ph)]
        elif shape == "bowl":
            prof = [(0, 0), (pr * 0.5, 0), (pr, ph * 0.6), (pr * 0.95, ph), (0, ph)]
        else:
            prof = [(0, 0), (pr, 0), (pr, ph), (0, ph)]
        pot = g.lathe(prof, sections=16)
        soil = g.cylinder(0, 0, ph, ph + 0.01, pr * 0.9, sections=16)
        rng = np.random.default_rng(p["leaf_seed"])
        n = p["leaf_count"]
        ll, la = p["leaf_length"], p["leaf_aspect"]
        style = p["style"]
        stems, leaves = [], []
        z_soil = ph + 0.01
        if style == "tree":
            trunk_top = z_soil + (H - z_soil) * 0.55
            stems.append(g.rod((0, 0, z_soil - 0.02), (0, 0, trunk_top), max(0.012, pr * 0.08), sections=6))
            crown_r = max(0.15, (H - trunk_top) * 0.5) * p["spread"]
            crown_c = np.array([0.0, 0.0, trunk_top + (H - trunk_top) * 0.45])
            for _ in range(n):
                d = rng.normal(size=3)
                d /= np.linalg.norm(d) + 1e-12
                base = crown_c + d * crown_r * rng.uniform(0.3, 0.9)
                base[2] = min(base[2], H - ll)
                length = ll * rng.uniform(0.7, 1.1)
                leaves.append(_place(_leaf(length, length * la), rng.uniform(-0.3, 0.6), rng.uniform(0, 2 * math.pi),
                                     rng.uniform(-0.5, 0.5), base))
        else:
            for i in range(n):
                yaw = 2 * math.pi * i / n * 2.618 + rng.uniform(-0.2, 0.2)  # golden-angle spiral
                if style == "rosette":
                    pitch = rng.uniform(0.9, 1.45)
                    length = (H - z_soil) / max(math.sin(pitch), 0.3) * rng.uniform(0.6, 1.0)
                    base = (rng.uniform(-0.3, 0.3) * pr, rng.uniform(-0.3, 0.3) * pr, z_soil - 0.005)
                    leaves.append(_place(_leaf(length, min(length * la * 0.4, 0.08)), pitch, yaw,
                                         rng.uniform(-0.3, 0.3), base))
                else:  # bush
                    h_s = (H - z_soil - ll * 0.5) * rng.uniform(0.2, 1.0)
                    r_s = pr * p["spread"] * rng.uniform(0.2, 1.2)
                    tip = (r_s * math.cos(yaw), r_s * math.sin(yaw), z_soil + h_s)
                    stems.append(g.rod((0, 0, z_soil - 0.005), tip, 0.003, sections=4))
                    length = ll * rng.uniform(0.6, 1.0)
                    leaves.append(_place(_leaf(length, length * la), rng.uniform(0.0, 0.7), yaw,
                                         rng.uniform(-0.4, 0.4), tip))
        parts = [Part("pot", pot, "pot"), Part("soil", soil, "soil"), Part("leaves", g.merge(leaves), "leaves")]
        if stems:
            parts.append(Part("stems", g.merge(stems), "stems"))
        return centre_parts(parts)[0]


@register
class Vase(FurnitureType):
    name = "vase"
    semantic = "otherprop"
    placement = "on_surface"
    rooms = ("living_room", "bedroom", "office", "corridor", "meeting_room", "kitchen", "bathroom", "lobby", "wc")
    slots = {"vase": ("ceramic", "glass", "metal_brushed", "concrete")}
    max_triangles = 600

    def _sample(self, rng, room_type):
        return {"height": uniform(rng, 0.12, 0.45), "radius": uniform(rng, 0.04, 0.12),
                "belly": uniform(rng, 0.2, 0.7), "neck": uniform(rng, 0.3, 0.9), "foot": uniform(rng, 0.5, 1.0),
                "lip": uniform(rng, 0.5, 1.1)}

    def _build(self, p):
        h, r = p["height"], p["radius"]
        prof = [(0.0, 0.0), (r * p["foot"], 0.0), (r, h * p["belly"]), (r * p["neck"] * 0.6 + 0.005, h * 0.85),
                (r * p["lip"] * 0.6 + 0.005, h), (0.0, h)]
        m = g.lathe(prof, sections=24)
        return [Part("vase", m, "vase")]

    def footprint(self, p):
        r, h = p["radius"], p["height"]
        rmax = max(r * p["foot"], r, r * p["neck"] * 0.6 + 0.005, r * p["lip"] * 0.6 + 0.005)
        return (2 * rmax, 2 * rmax, h)


@register
class BookStack(FurnitureType):
    """A few books lying on top of each other, each turned by its own yaw from the params."""

    name = "book_stack"
    semantic = "books"
    placement = "on_surface"
    rooms = ("living_room", "bedroom", "office", "meeting_room", "open_office", "lobby")
    slots = {"book_a": BOOKS, "book_b": BOOKS, "book_c": BOOKS}
    max_triangles = 200

    def _sample(self, rng, room_type):
        n = int(rng.integers(2, 7))
        books = []
        for _ in range(n):
            books.append([uniform(rng, 0.13, 0.3), uniform(rng, 0.1, 0.22), uniform(rng, 0.01, 0.05),
                          uniform(rng, -0.25, 0.25), int(rng.integers(0, 3))])
        return {"books": books}

    def _build(self, p):
        z = 0.0
        groups = {0: [], 1: [], 2: []}
        for length, width, thick, yaw, slot in p["books"]:
            m = g.box(-length / 2, length / 2, -width / 2, width / 2, z, z + thick)
            g.rotate_z(m, yaw)
            groups[int(slot) % 3].append(m)
            z += thick
        parts = [Part(f"books_{c}", g.merge(groups[i]), f"book_{c}") for i, c in enumerate("abc") if groups[i]]
        return centre_parts(parts)[0]


@register
class Bowl(FurnitureType):
    """Open bowl (a revolved shell), optionally holding a few round fruit."""

    name = "bowl"
    semantic = "otherprop"
    placement = "on_surface"
    rooms = ("living_room", "kitchen", "meeting_room")
    slots = {"bowl": ("ceramic", "wood_oak", "wood_walnut", "glass", "metal_brushed"), "fruit": ("plastic", "ceramic")}
    max_triangles = 900

    def _sample(self, rng, room_type):
        r = uniform(rng, 0.08, 0.18)
        return {"radius": r, "height": uniform(rng, 0.05, 0.12), "foot": uniform(rng, 0.35, 0.6),
                "fruit": int(rng.integers(0, 5)), "fruit_radius": uniform(rng, 0.03, 0.045), "fruit_phase": uniform(rng, 0, 6.2832)}

    def _build(self, p):
        r, h, f = p["radius"], p["height"], p["foot"]
        t = 0.006
        outer = [(0.0, 0.0), (r * f, 0.0), (r * 0.85, h * 0.55), (r, h)]
        inner = [(r - t, h), (r * 0.85 - t, h * 0.55), (r * f - t, t), (0.0, t)]
        bowl = g.lathe(outer + inner, sections=24)
        if bowl.volume < 0:
            bowl.invert()
        parts = [Part("bowl", bowl, "bowl")]
        n = p["fruit"]
        fr = min(p["fruit_radius"], r * 0.45)
        if n:
            fruit = []
            for i in range(n):
                a = p["fruit_phase"] + 2 * math.pi * i / n
                rr = 0.0 if n == 1 else min(r * 0.45, r - fr - t)
                s = trimesh.creation.icosphere(subdivisions=1, radius=fr)
                s.apply_translation([rr * math.cos(a), rr * math.sin(a), t + fr])
                fruit.append(s)
            parts.append(Part("fruit", g.merge(fruit), "fruit"))
        return centre_parts(parts)[0]

