"""The generator's vocabularies, each defined once: room types, densities, building kinds, opening
and light kinds, material families.

Every enum is a ``StrEnum``: a member is its string value (``RoomType.KITCHEN == "kitchen"``,
``json.dumps`` writes ``"kitchen"``), so spec and config values stay the plain strings they always
were. Python 3.11 raises on ``"kitchen" in RoomType``; membership tests and error texts use the value
tuples beside each enum (``ROOM_TYPES`` ...), which list the values in the enum's order.
"""

from __future__ import annotations

from enum import StrEnum


def values(kind: type[StrEnum]) -> tuple[str, ...]:
    """The plain string values of an enum, in definition order."""
    return tuple(m.value for m in kind)


class RoomType(StrEnum):
    """Room types the floor planner knows (a spec room's ``type``)."""

    LIVING_ROOM = "living_room"
    KITCHEN = "kitchen"
    BEDROOM = "bedroom"
    BATHROOM = "bathroom"
    OFFICE = "office"
    CORRIDOR = "corridor"
    MEETING_ROOM = "meeting_room"
    OPEN_OFFICE = "open_office"
    LOBBY = "lobby"
    WC = "wc"


class Density(StrEnum):
    """Furnishing presets of the dataset: ``sparse`` (first generation) and ``dense`` (second)."""

    SPARSE = "sparse"
    DENSE = "dense"


class BuildingKind(StrEnum):
    """What a spec's ``building.kind`` is: a home or an office floor."""

    HOME = "home"
    OFFICE = "office"


class BuildingChoice(StrEnum):
    """What the config's ``building`` asks for: a home, an office floor, or a mix of both."""

    HOME = "home"
    OFFICE = "office"
    MIX = "mix"


class OpeningKind(StrEnum):
    """Kinds of openings in a wall."""

    DOOR = "door"
    WINDOW = "window"
    PORTAL = "portal"


class LightKind(StrEnum):
    """Kinds of spec lights (Blender lamp types)."""

    AREA = "area"
    POINT = "point"
    SPOT = "spot"
    SUN = "sun"


class MaterialFamily(StrEnum):
    """Material families: each names a procedural node graph (``generator/blender/materials.py``)
    whose parameters ``generator/materials.py`` draws; ``asset`` is a catalog model's own material."""

    PAINTED_PLASTER = "painted_plaster"
    WOOD_OAK = "wood_oak"
    WOOD_WALNUT = "wood_walnut"
    WOOD_PAINTED = "wood_painted"
    PARQUET = "parquet"
    TILES = "tiles"
    MARBLE = "marble"
    CONCRETE = "concrete"
    FABRIC = "fabric"
    VELVET = "velvet"
    LEATHER = "leather"
    CARPET = "carpet"
    METAL_BRUSHED = "metal_brushed"
    METAL_CHROME = "metal_chrome"
    METAL_PAINTED = "metal_painted"
    PLASTIC = "plastic"
    GLASS = "glass"
    CERAMIC = "ceramic"
    WALLPAPER = "wallpaper"
    RUBBER = "rubber"
    PAPER = "paper"
    PLANT_LEAF = "plant_leaf"
    SCREEN = "screen"
    EMISSION = "emission"
    ASSET = "asset"
    BRICK = "brick"
    VINYL = "vinyl"
    CEILING_PANELS = "ceiling_panels"
    WOOD_PANEL = "wood_panel"


ROOM_TYPES: tuple[str, ...] = values(RoomType)
DENSITIES: tuple[str, ...] = values(Density)
BUILDING_KINDS: tuple[str, ...] = values(BuildingKind)
BUILDING_CHOICES: tuple[str, ...] = values(BuildingChoice)
OPENING_KINDS: tuple[str, ...] = values(OpeningKind)
LIGHT_KINDS: tuple[str, ...] = values(LightKind)
MATERIAL_FAMILIES: tuple[str, ...] = values(MaterialFamily)
