"""Procedural furniture library: parametric categories built from trimesh primitives.

``REGISTRY`` maps category names (sorted) to ``FurnitureType`` instances; ``get(name)`` looks one up.
Every category's ``build(params)`` is a pure function of its JSON-safe params, in the object-local
frame (origin at the footprint centre on the floor, +Y front, +Z up, metres). See docs/furniture.md.
"""

from __future__ import annotations

from lenscope.errors import UserError

# the category modules register their types on import
from . import bathroom, clutter, decor, fitted, hall, kitchen, lighting, seating, storage, tables, wall  # noqa: F401
from .base import _TYPES_BY_NAME, PLACEMENTS, ROOM_TYPES, FurnitureType, Part, Surface

REGISTRY: dict[str, FurnitureType] = {k: _TYPES_BY_NAME[k] for k in sorted(_TYPES_BY_NAME)}


#: semantic class names used by the categories (generator/semantics.py must list each of them)
SEMANTICS: tuple[str, ...] = tuple(sorted({t.semantic for t in REGISTRY.values()}))


def get(name: str) -> FurnitureType:
    """The furniture category called ``name``; raises UserError for an unknown name."""
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise UserError(f"furniture category: unknown name {name!r} (known: {', '.join(REGISTRY)})") from None


def for_room(room_type: str) -> list[FurnitureType]:
    """Categories that belong to ``room_type``, in name order."""
    return [t for t in REGISTRY.values() if room_type in t.rooms]


__all__ = ["PLACEMENTS", "REGISTRY", "ROOM_TYPES", "SEMANTICS", "FurnitureType", "Part", "Surface",
           "for_room", "get"]
