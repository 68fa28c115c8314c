"""Fitted and fixed pieces: splashback, extractor hood, microwave, radiator, towel rail, blinds,
reception desk.

Splashbacks, hoods, radiators and blinds are placed by the fitted-room rules of
``generator/fitted.py`` (over a kitchen run, under or in a window), never drawn at random
(``FITTED_ONLY``). Local frame as everywhere: origin at the footprint centre on the floor (or the
underside of a wall-hung piece), +Y front, +Z up, metres; backs on y = -sy/2.
"""

from __future__ import annotations

from . import _geometry as g
from .base import METAL, WOOD, FurnitureType, Part, Surface, centre_parts, choice, r4, register, uniform

#: categories placed only by the fitted-room rules (never by the random floor / wall passes)
FITTED_ONLY: frozenset[str] = frozenset({"splashback", "extractor_hood", "radiator", "blinds"})


@register
class Splashback(FurnitureType):
    """Tiled panel on the wall between a worktop and the wall cabinets (``width`` x ``height``)."""

    name = "splashback"
    semantic = "otherstructure"
    placement = "wall_hung"
    rooms = ("kitchen",)
    slots = {"panel": ("tiles", "marble", "ceramic", "metal_brushed", "glass"), }
    max_triangles = 24

    def _sample(self, rng, room_type):
        return {"style": choice(rng, ["panel", "upstand"]), "width": uniform(rng, 1.2, 3.6), "height": uniform(rng, 0.45, 0.65),
                "depth": uniform(rng, 0.008, 0.012), "mount_z": uniform(rng, 0.9, 0.95)}

    @staticmethod
    def fit(params: dict, *, width: float, height: float, mount_z: float) -> dict:
        """Copy of ``params`` sized to a stretch of wall: width and height (m), underside height."""
        return dict(params, width=r4(width), height=r4(height), mount_z=r4(mount_z))

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, d, h = p["width"], p["depth"], p["height"]
        if p.get("style") == "upstand":  # a thinner panel over a deeper upstand strip on the worktop
            return [Part("panel", g.merge([g.box(-w / 2, w / 2, -d / 2, d / 2 - 0.4 * d, 0.03, h),
                                           g.box(-w / 2, w / 2, -d / 2, d / 2, 0.0, 0.03)]), "panel")]
        return [Part("panel", g.box(-w / 2, w / 2, -d / 2, d / 2, 0.0, h), "panel")]


@register
class ExtractorHood(FurnitureType):
    """Chimney hood over a hob: a canopy and a chimney rising to ``height``."""

    name = "extractor_hood"
    semantic = "appliance"
    placement = "wall_hung"
    rooms = ("kitchen",)
    slots = {"body": ("metal_brushed", "metal_painted", "glass"), "chimney": ("metal_brushed", "metal_painted")}
    max_triangles = 60

    def _sample(self, rng, room_type):
        return {"style": choice(rng, ["chimney", "canopy"]), "width": uniform(rng, 0.6, 0.9), "depth": uniform(rng, 0.45, 0.5),
                "canopy": uniform(rng, 0.06, 0.14),
                "height": uniform(rng, 0.55, 0.9), "chimney_width": uniform(rng, 0.24, 0.32), "mount_z": uniform(rng, 1.55, 1.65)}

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"] if p["style"] == "chimney" else p["canopy"])

    def _build(self, p):
        w, d, h, c, cw = p["width"], p["depth"], p["height"], p["canopy"], p["chimney_width"]
        canopy = g.box(-w / 2, w / 2, -d / 2, d / 2, 0.0, c)
        if p["style"] == "canopy":  # slim hood under a wall cabinet line
            return [Part("body", canopy, "body")]
        chimney = g.box(-cw / 2, cw / 2, -d / 2, -d / 2 + min(0.25, d - 0.05), c, h)
        return [Part("body", canopy, "body"), Part("chimney", chimney, "chimney")]


@register
class Microwave(FurnitureType):
    """Countertop microwave: a case, a door with a dark window and a control panel."""

    name = "microwave"
    semantic = "appliance"
    placement = "on_surface"
    rooms = ("kitchen",)
    slots = {"body": ("metal_brushed", "metal_painted", "plastic"), "door": ("screen", "plastic"),
             "panel": ("plastic", "metal_brushed")}
    max_triangles = 60

    def _sample(self, rng, room_type):
        return {"width": uniform(rng, 0.44, 0.52), "depth": uniform(rng, 0.34, 0.4), "height": uniform(rng, 0.26, 0.31),
                "handle": bool(rng.uniform() < 0.5)}

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, d, h = p["width"], p["depth"], p["height"]
        f = 0.03 if p["handle"] else 0.01  # a bar handle stands 2 cm proud of the door
        body = g.box(-w / 2, w / 2, -d / 2, d / 2 - f, 0.0, h)
        door = g.box(-w / 2 + 0.01, w / 2 - 0.13, d / 2 - f, d / 2 - f + 0.01, 0.02, h - 0.02)
        panel = g.box(w / 2 - 0.12, w / 2 - 0.01, d / 2 - f, d / 2, 0.02, h - 0.02)
        parts = [Part("body", body, "body"), Part("door", door, "door"), Part("panel", panel, "panel")]
        if p["handle"]:
            parts.append(Part("handle", g.box(w / 2 - 0.16, w / 2 - 0.14, d / 2 - 0.02, d / 2, 0.05, h - 0.05), "panel"))
        return parts


@register
class Radiator(FurnitureType):
    """Panel radiator on two brackets (usually under a window): vertical fins in front of a panel."""

    name = "radiator"
    semantic = "otherfurniture"
    placement = "wall"
    rooms = ("living_room", "kitchen", "bedroom", "bathroom", "office", "corridor", "meeting_room", "open_office",
             "lobby", "wc")
    slots = {"panel": ("metal_painted",), "pipes": ("metal_chrome", "metal_painted")}
    max_triangles = 400

    def _sample(self, rng, room_type):
        return {"width": uniform(rng, 0.5, 1.6), "height": uniform(rng, 0.3, 0.6), "depth": uniform(rng, 0.08, 0.12),
                "lift": uniform(rng, 0.12, 0.18), "fins": int(rng.integers(6, 20))}

    @staticmethod
    def fit(params: dict, *, width: float, height: float) -> dict:
        """Copy of ``params`` with a given overall width and height (m, from the floor)."""
        return dict(params, width=r4(width), height=r4(height))

    def footprint(self, p):
        return (p["width"], p["depth"], p["height"])

    def _build(self, p):
        w, h, d, lift = p["width"], p["height"], p["depth"], min(p["lift"], p["height"] - 0.15)
        panel = [g.box(-w / 2, w / 2, -d / 2 + 0.03, -d / 2 + 0.06, lift, h)]
        n = max(2, int(p["fins"] * w / 1.0))
        n = min(n, 24)
        pitch = w / n
        for i in range(n):
            x = -w / 2 + (i + 0.5) * pitch
            panel.append(g.box(x - pitch * 0.2, x + pitch * 0.2, -d / 2 + 0.06, d / 2, lift + 0.02, h - 0.02))
        pipes = [g.box(sx * (w / 2 - 0.06) - 0.01, sx * (w / 2 - 0.06) + 0.01, -d / 2, -d / 2 + 0.03, 0.0, lift + 0.03)
                 for sx in (-1, 1)]
        return [Part("panel", g.merge(panel), "panel"), Part("pipes", g.merge(pipes), "pipes")]


@register
class TowelRail(FurnitureType):
    """Wall-hung towel rail with a towel folded over it (the towel is class ``towel``)."""

    name = "towel_rail"
    semantic = "otherfurniture"
    placement = "wall_hung"
    rooms = ("bathroom", "wc", "kitchen")
    slots = {"rail": ("metal_chrome", "metal_brushed"), "towel": ("fabric",)}
    max_triangles = 120

    def _sample(self, rng, room_type):
        return {"width": uniform(rng, 0.4, 0.8), "towel_width": uniform(rng, 0.3, 0.6), "drop": uniform(rng, 0.25, 0.5),
                "mount_z": uniform(rng, 0.9, 1.2), "bars": int(rng.integers(1, 3))}

    def _build(self, p):
        w, drop = p["width"], p["drop"]
        tw = min(p["towel_width"], w - 0.1)
        top = drop + 0.05
        rail = [g.box(-w / 2, w / 2, 0.0, 0.02, top - 0.03 - 0.08 * k, top - 0.01 - 0.08 * k) for k in range(p["bars"])]
        rail += [
                g.box(-w / 2, -w / 2 + 0.02, -0.05, 0.0, top - 0.04, top),
                g.box(w / 2 - 0.02, w / 2, -0.05, 0.0, top - 0.04, top)]
        towel = [g.box(-tw / 2, tw / 2, 0.02, 0.035, 0.0, top), g.box(-tw / 2, tw / 2, -0.015, 0.0, drop * 0.4, top - 0.035)]
        parts = [Part("rail", g.merge(rail), "rail"), Part("towel", g.merge(towel), "towel", semantic="towel")]
        return centre_parts(parts)[0]


@register
class Blinds(FurnitureType):
    """Window blind: a roller blind (head box and cloth) or venetian slats, sized to a window."""

    name = "blinds"
    semantic = "blinds"
    placement = "wall_hung"
    rooms = ("living_room", "kitchen", "bedroom", "bathroom", "office", "meeting_room", "open_office", "lobby", "wc")
    slots = {"cloth": ("fabric", "plastic", "wood_oak", "metal_painted"), "head": ("metal_painted", "plastic")}
    max_triangles = 800

    def _sample(self, rng, room_type):
        return {"style": choice(rng, ["roller", "venetian"]), "width": uniform(rng, 0.6, 2.0),
                "height": uniform(rng, 0.3, 1.6), "lowered": uniform(rng, 0.15, 0.9), "mount_z": uniform(rng, 1.0, 1.4)}

    @staticmethod
    def fit(params: dict, *, width: float, height: float, mount_z: float) -> dict:
        """Copy of ``params`` sized to a window: overall width and height (m) and underside height."""
        return dict(params, width=r4(width), height=r4(height), mount_z=r4(mount_z))

    def footprint(self, p):
        return (p["width"], 0.06, p["height"])

    def _build(self, p):
        w, h = p["width"], p["height"]
        head = g.box(-w / 2, w / 2, -0.03, 0.03, h - 0.06, h)
        cloth_h = h - 0.06  # the layout sizes ``height`` to how far the blind is let down
        z0 = 0.0
        if p["style"] == "roller":
            cloth = [g.box(-w / 2 + 0.01, w / 2 - 0.01, -0.005, 0.005, z0, h - 0.06),
                     g.box(-w / 2 + 0.01, w / 2 - 0.01, -0.01, 0.01, z0, z0 + 0.02)]
        else:
            n = max(2, min(40, int(cloth_h / 0.05)))
            pitch = cloth_h / n
            cloth = [g.box(-w / 2 + 0.01, w / 2 - 0.01, -0.025, 0.025, z0 + i * pitch, z0 + i * pitch + 0.004)
                     for i in range(n)]
        return [Part("head", head, "head"), Part("cloth", g.merge(cloth), "cloth")]


@register
class ReceptionDesk(FurnitureType):
    """Lobby reception desk: a work top behind a raised front panel with a transaction ledge (+Y:
    the visitors' side); the receptionist's chair goes behind it."""

    name = "reception_desk"
    semantic = "desk"
    placement = "free"
    rooms = ("lobby",)
    slots = {"body": WOOD + ("plastic", "metal_painted"), "top": WOOD + ("marble", "plastic"), "ledge": WOOD + ("marble", "glass"),
             "plinth": METAL + ("wood_painted",)}
    max_triangles = 160

    def _sample(self, rng, room_type):
        return {"width": uniform(rng, 1.6, 3.0), "depth": uniform(rng, 0.75, 0.9), "height": uniform(rng, 0.72, 0.76),
                "front_height": uniform(rng, 1.05, 1.15), "ledge_depth": uniform(rng, 0.2, 0.3), "plinth": bool(rng.uniform() < 0.5)}

    def footprint(self, p):
        return (p["width"], p["depth"], p["front_height"])

    def chair_slots(self, p, *, offset=0.3):
        return [(0.0, round(-(p["depth"] / 2 + offset), 6), 0.0)]

    def _build(self, p):
        w, d, h, fh, ld = p["width"], p["depth"], p["height"], p["front_height"], p["ledge_depth"]
        yf = d / 2 - ld
        front = g.box(-w / 2, w / 2, yf, yf + 0.04, 0.05, fh - 0.03)
        sides = [g.box(sx * w / 2 - (0.04 if sx > 0 else 0), sx * w / 2 + (0.04 if sx < 0 else 0), -d / 2, yf, 0.05, h - 0.03)
                 for sx in (-1, 1)]
        top = g.box(-w / 2, w / 2, -d / 2, yf, h - 0.03, h)
        ledge = g.box(-w / 2, w / 2, yf, d / 2, fh - 0.03, fh)
        plinth = g.box(-w / 2 + 0.05, w / 2 - 0.05, yf - 0.05, yf + 0.04, 0.0, 0.05)
        parts = [Part("body", g.merge([front] + sides), "body"), Part("top", top, "top"), Part("ledge", ledge, "ledge")]
        if p["plinth"]:  # a recessed metal kick plate, else the panels stand on short feet
            parts.append(Part("plinth", plinth, "plinth"))
        else:
            parts.append(Part("plinth", g.merge([g.cbox(x, yf + 0.02, 0.0, 0.04, 0.04, 0.05) for x in (-w / 2 + 0.1, w / 2 - 0.1)]
                                                + [g.cbox(sx * (w / 2 - 0.02), -d / 2 + 0.03, 0.0, 0.04, 0.04, 0.05) for sx in (-1, 1)]),
                              "plinth"))
        return parts

    def surfaces(self, p):
        w, d, h, fh, ld = p["width"], p["depth"], p["height"], p["front_height"], p["ledge_depth"]
        yf = d / 2 - ld
        return [Surface(z=h, rect=(-w / 2 + 0.06, -d / 2 + 0.03, w / 2 - 0.06, yf - 0.02)),
                Surface(z=fh, rect=(-w / 2 + 0.03, yf + 0.05, w / 2 - 0.03, d / 2 - 0.02))]
