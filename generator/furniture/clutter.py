"""Lived-in clutter: book rows, bottles, cups, dish stacks, storage boxes, cushions, throws, folded
clothes, toys. Small, low-poly pieces that the clutter pass (``generator/clutter.py``) puts on the
support surfaces of placed furniture (shelves, tables, worktops, sofa seats, beds) and, for boxes
and toys, on the floor beside it. Local frame: origin at the footprint centre on the support,
+Y front, +Z up, metres; every piece fills [-sx/2, sx/2] x [-sy/2, sy/2] x [0, sz].
"""

from __future__ import annotations

import numpy as np

from . import _geometry as g
from .base import BOOKS, UPHOLSTERY, FurnitureType, Part, centre_parts, choice, r4, register, uniform

#: categories drawn only by the clutter pass
CLUTTER: frozenset[str] = frozenset({"book_row", "bottle", "cup", "dish_stack", "storage_box", "cushion", "throw",
                                     "clothes", "toy"})
_ALL_ROOMS = ("living_room", "kitchen", "bedroom", "bathroom", "office", "corridor", "meeting_room", "open_office",
              "lobby", "wc")


@register
class BookRow(FurnitureType):
    """A row of upright books side by side (``books``: [thickness, height, depth, slot] each)."""

    name = "book_row"
    semantic = "books"
    placement = "on_surface"
    rooms = ("living_room", "bedroom", "office", "meeting_room", "open_office", "lobby", "corridor")
    slots = {"book_a": BOOKS, "book_b": BOOKS, "book_c": BOOKS}
    max_triangles = 12 * 16

    def _sample(self, rng, room_type):
        n = int(rng.integers(3, 15))
        depth = uniform(rng, 0.13, 0.22)
        books = [[uniform(rng, 0.015, 0.05), uniform(rng, 0.16, 0.30), r4(depth * float(rng.uniform(0.85, 1.0))),
                  int(rng.integers(3))] for _ in range(n)]
        return {"books": books}

    def footprint(self, p):
        b = p["books"]
        return (_row_width(b), max(x[2] for x in b), max(x[1] for x in b))

    def _build(self, p):
        books = p["books"]
        w = _row_width(books)
        d = max(x[2] for x in books)
        x = -w / 2
        groups: dict[int, list] = {0: [], 1: [], 2: []}
        for t, h, bd, slot in books:
            groups[int(slot) % 3].append(g.box(x, x + t, -d / 2, -d / 2 + bd, 0.0, h))
            x += t + 0.002
        return [Part(f"book_{k}", g.merge(ms), f"book_{k}") for k, ms in zip("abc", groups.values()) if ms]

    def surfaces(self, p):
        return []


def _row_width(books) -> float:
    return sum(b[0] for b in books) + 0.002 * (len(books) - 1)


@register
class Bottle(FurnitureType):
    """A bottle: body, shoulder, neck (lathe, 8 sections)."""

    name = "bottle"
    semantic = "otherprop"
    placement = "on_surface"
    rooms = ("kitchen", "living_room", "bathroom", "bedroom", "wc", "meeting_room")
    slots = {"bottle": ("glass", "plastic", "ceramic")}
    max_triangles = 120

    def _sample(self, rng, room_type):
        return {"shape": choice(rng, ["wine", "jar"]), "radius": uniform(rng, 0.025, 0.045),
                "height": uniform(rng, 0.15, 0.33), "neck": uniform(rng, 0.25, 0.45)}

    def footprint(self, p):
        return (2 * p["radius"], 2 * p["radius"], p["height"])

    def _build(self, p):
        r, h, nk = p["radius"], p["height"], p["neck"]
        zs = h * (1 - nk)
        if p["shape"] == "jar":
            prof = [(0, 0), (r, 0), (r, h * 0.9), (r * 0.8, h), (0, h)]
        else:
            prof = [(0, 0), (r, 0), (r, zs), (r * 0.4, zs + 0.3 * nk * h), (r * 0.35, h), (0, h)]
        return [Part("bottle", g.lathe(prof, sections=8), "bottle")]


@register
class Cup(FurnitureType):
    """A mug or glass: a short cylinder, a mug with a handle on its +X side."""

    name = "cup"
    semantic = "otherprop"
    placement = "on_surface"
    rooms = ("kitchen", "living_room", "office", "open_office", "meeting_room", "bedroom")
    slots = {"cup": ("ceramic", "glass", "plastic")}
    max_triangles = 80

    def _sample(self, rng, room_type):
        return {"radius": uniform(rng, 0.035, 0.05), "height": uniform(rng, 0.08, 0.12), "handle": bool(rng.uniform() < 0.6)}

    def _build(self, p):
        r, h = p["radius"], p["height"]
        ms = [g.cylinder(0.0, 0.0, 0.0, h, r, sections=8)]
        if p["handle"]:
            ms.append(g.box(r - 0.002, r + 0.02, -0.006, 0.006, h * 0.25, h * 0.8))
        return centre_parts([Part("cup", g.merge(ms), "cup")])[0]


@register
class DishStack(FurnitureType):
    """A stack of plates or bowls (short 16-section cylinders)."""

    name = "dish_stack"
    semantic = "otherprop"
    placement = "on_surface"
    rooms = ("kitchen", "living_room")
    slots = {"dish": ("ceramic", "plastic")}
    max_triangles = 64 * 8

    def _sample(self, rng, room_type):
        return {"radius": uniform(rng, 0.08, 0.14), "count": int(rng.integers(1, 8)), "thickness": uniform(rng, 0.012, 0.025)}

    def footprint(self, p):
        return (2 * p["radius"], 2 * p["radius"], p["count"] * p["thickness"])

    def _build(self, p):
        r, n, t = p["radius"], p["count"], p["thickness"]
        ms = [g.cylinder(0.0, 0.0, i * t, (i + 1) * t, r if i % 2 == 0 else r * 0.97, sections=16) for i in range(n)]
        return [Part("dish", g.merge(ms), "dish")]


@register
class StorageBox(FurnitureType):
    """A lidded storage box (cardboard, plastic or wood)."""

    name = "storage_box"
    semantic = "box"
    placement = "on_surface"
    rooms = _ALL_ROOMS
    slots = {"box": ("paper", "plastic", "wood_oak", "wood_painted"), "lid": ("paper", "plastic", "wood_painted")}
    max_triangles = 24

    def _sample(self, rng, room_type):
        return {"width": uniform(rng, 0.2, 0.5), "depth": uniform(rng, 0.15, 0.4), "height": uniform(rng, 0.1, 0.35),
                "lid": bool(rng.uniform() < 0.6)}

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, d, h = p["width"], p["depth"], p["height"]
        if not p.get("lid", True):
            return [Part("box", g.box(-w / 2, w / 2, -d / 2, d / 2, 0.0, h), "box")]
        return [Part("box", g.box(-w / 2 + 0.005, w / 2 - 0.005, -d / 2 + 0.005, d / 2 - 0.005, 0.0, h - 0.02), "box"),
                Part("lid", g.box(-w / 2, w / 2, -d / 2, d / 2, h - 0.02, h), "lid")]


@register
class Cushion(FurnitureType):
    """A scatter cushion lying on a seat or bed (rounded box)."""

    name = "cushion"
    semantic = "pillow"
    placement = "on_surface"
    rooms = ("living_room", "bedroom", "lobby", "office")
    slots = {"cover": UPHOLSTERY}
    max_triangles = 64

    def _sample(self, rng, room_type):
        return {"size": uniform(rng, 0.35, 0.55), "thickness": uniform(rng, 0.1, 0.16), "round": uniform(rng, 0.02, 0.05),
                "softness": int(rng.integers(1, 4))}

    def footprint(self, p):
        return (p["size"], p["size"], p["thickness"])

    def _build(self, p):
        s, t = p["size"], p["thickness"]
        return [Part("cover", g.rounded_box(-s / 2, s / 2, -s / 2, s / 2, 0.0, t, min(p["round"], t / 2 - 0.005),
                                            axis="x", seg=p["softness"]), "cover")]


@register
class Throw(FurnitureType):
    """A folded throw or blanket (a flat, slightly rounded slab)."""

    name = "throw"
    semantic = "clothes"
    placement = "on_surface"
    rooms = ("living_room", "bedroom", "lobby")
    slots = {"cloth": ("fabric", "velvet")}
    max_triangles = 200

    def _sample(self, rng, room_type):
        return {"width": uniform(rng, 0.4, 1.2), "depth": uniform(rng, 0.3, 0.5), "thickness": uniform(rng, 0.02, 0.05),
                "folds": int(rng.integers(1, 4))}

    def footprint(self, p):
        return (p["width"], p["depth"], p["thickness"])

    def _build(self, p):
        w, d, t, n = p["width"], p["depth"], p["thickness"], p["folds"]
        layer = t / n
        ms = [g.rounded_box(-w / 2, w / 2, -d / 2, d / 2, i * layer, (i + 1) * layer, layer / 2 - 0.001, axis="x")
              for i in range(n)]
        return [Part("cloth", g.merge(ms), "cloth")]


@register
class Clothes(FurnitureType):
    """A pile of folded clothes: 1-4 slabs, each a little offset."""

    name = "clothes"
    semantic = "clothes"
    placement = "on_surface"
    rooms = ("bedroom", "living_room", "bathroom")
    slots = {"cloth_a": ("fabric",), "cloth_b": ("fabric", "velvet", "leather")}
    max_triangles = 48

    def _sample(self, rng, room_type):
        n = int(rng.integers(1, 5))
        return {"items": [[uniform(rng, 0.25, 0.4), uniform(rng, 0.2, 0.32), uniform(rng, 0.02, 0.05),
                           uniform(rng, -0.03, 0.03), uniform(rng, -0.03, 0.03)] for _ in range(n)]}

    def _build(self, p):
        z = 0.0
        a, b = [], []
        for i, (w, d, t, ox, oy) in enumerate(p["items"]):
            (a if i % 2 == 0 else b).append(g.box(ox - w / 2, ox + w / 2, oy - d / 2, oy + d / 2, z, z + t))
            z += t
        parts = [Part("cloth_a", g.merge(a), "cloth_a")] + ([Part("cloth_b", g.merge(b), "cloth_b")] if b else [])
        return centre_parts(parts)[0]


@register
class Toy(FurnitureType):
    """A toy: a ball, a stack of blocks or a teddy-like figure of boxes."""

    name = "toy"
    semantic = "otherprop"
    placement = "on_surface"
    rooms = ("bedroom", "living_room")
    slots = {"toy": ("plastic", "fabric", "wood_painted"), "detail": ("plastic", "fabric")}
    max_triangles = 200

    def _sample(self, rng, room_type):
        return {"kind": choice(rng, ["ball", "blocks", "figure"]), "size": uniform(rng, 0.08, 0.25),
                "seed": int(rng.integers(0, 2**31 - 1))}

    def _build(self, p):
        s = p["size"]
        if p["kind"] == "ball":
            prof = [(0.0, 0.0)] + [(s / 2 * np.sin(a), s / 2 * (1 - np.cos(a))) for a in np.linspace(0.4, np.pi - 0.4, 5)] \
                + [(0.0, s)]
            parts = [Part("toy", g.lathe(prof, sections=8), "toy")]
        elif p["kind"] == "blocks":
            lay = np.random.default_rng(p["seed"])
            ms, z = [], 0.0
            for _ in range(int(lay.integers(2, 5))):
                e = s * float(lay.uniform(0.3, 0.5))
                ox, oy = float(lay.uniform(-0.2, 0.2)) * e, float(lay.uniform(-0.2, 0.2)) * e
                ms.append(g.cbox(ox, oy, z, e, e, e))
                z += e
            parts = [Part("toy", g.merge(ms[::2]), "toy")] + ([Part("detail", g.merge(ms[1::2]), "detail")] if ms[1::2] else [])
        else:
            body = g.box(-s * 0.25, s * 0.25, -s * 0.18, s * 0.18, 0.0, s * 0.55)
            head = g.box(-s * 0.18, s * 0.18, -s * 0.15, s * 0.15, s * 0.55, s * 0.85)
            ears = [g.cbox(sx * s * 0.14, 0.0, s * 0.85, s * 0.1, s * 0.06, s * 0.1) for sx in (-1, 1)]
            parts = [Part("toy", g.merge([body, head]), "toy"), Part("detail", g.merge(ears), "detail")]
        return centre_parts(parts)[0]
