"""Core types of the furniture library: Part, Surface, FurnitureType and shared constants.

Local frame of every category: origin at the centre of the footprint on the floor (z = 0), +Y is the
object's front, +Z up, metres. The built parts fill exactly the box
[-sx/2, sx/2] x [-sy/2, sy/2] x [0, sz] with (sx, sy, sz) = footprint(params).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import trimesh

from ..vocabulary import MATERIAL_FAMILIES, ROOM_TYPES  # one vocabulary for the planner, materials and furniture

PLACEMENTS: tuple[str, ...] = ("wall", "corner", "free", "on_surface", "wall_hung", "ceiling")

# Common slot family groups.
WOOD = ("wood_oak", "wood_walnut", "wood_painted")
METAL = ("metal_brushed", "metal_chrome", "metal_painted")
UPHOLSTERY = ("fabric", "velvet", "leather")
LEGS = ("wood_oak", "wood_walnut", "wood_painted", "metal_brushed", "metal_chrome", "metal_painted")
BOOKS = ("paper", "leather", "fabric")


@dataclass(frozen=True)
class Part:
    """One piece of a furniture object: a mesh in the object's local frame and its material slot."""

    name: str  #: part name, unique within the object
    mesh: trimesh.Trimesh  #: object-local mesh, metres
    slot: str  #: material slot name (a key of the type's ``slots``)
    solid: bool = True  #: False for glass and emitting lamp shades (invalid depth)
    emitter: bool = False  #: True for surfaces that emit light
    semantic: str | None = None  #: class of this part when it differs from its type's (a sink in a counter)


@dataclass(frozen=True)
class Surface:
    """A horizontal top where small objects can stand, in the object's local frame."""

    z: float  #: height of the top above the object's floor, metres
    rect: tuple[float, float, float, float]  #: usable area (x0, y0, x1, y1), local metres


def r4(x: float) -> float:
    """Round a sampled number to 4 decimals (params are JSON-safe and stable)."""
    return round(float(x), 4)


def uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    """One uniform draw in [lo, hi), rounded to 4 decimals."""
    return r4(rng.uniform(lo, hi))


def choice(rng: np.random.Generator, options) -> str | int:
    """One uniform choice from a sequence (returns a plain Python value)."""
    opts = list(options)
    v = opts[int(rng.integers(len(opts)))]
    return v.item() if hasattr(v, "item") else v


def params_key(params: dict) -> str:
    """Canonical JSON of params (cache key)."""
    return json.dumps(params, sort_keys=True, separators=(",", ":"))


class FurnitureType:
    """One furniture category: sampling of parameters and a deterministic parametric build.

    Subclasses set the class attributes and implement ``_sample``, ``_build`` and, where it is cheap
    to state, ``footprint``; the default footprint measures the built parts.
    """

    name: str = ""
    semantic: str = ""
    placement: str = "wall"
    rooms: tuple[str, ...] = ()
    slots: dict[str, tuple[str, ...]] = {}
    max_triangles: int = 4000  #: triangle budget of one built object (checked by the tests)

    # -- public API -----------------------------------------------------------------------------
    def sample_params(self, rng: np.random.Generator, *, room_type: str) -> dict:
        """Draw JSON-safe parameters (floats rounded to 4 decimals) for a room of ``room_type``."""
        if room_type not in ROOM_TYPES:
            raise ValueError(f"room_type: unknown room type {room_type!r} (one of {', '.join(ROOM_TYPES)})")
        return self._sample(rng, room_type)

    def build(self, params: dict) -> list[Part]:
        """Parts of the object in its local frame; a pure function of ``params``."""
        try:
            parts = self._build(params)
        except KeyError as exc:
            raise ValueError(f"{self.name}: missing parameter {exc.args[0]!r}") from None
        return parts

    def footprint(self, params: dict) -> tuple[float, float, float]:
        """Size (x, y, z) of the local bounding box of all parts, metres (centred in x, y; z from 0)."""
        return _measured_footprint(self.name, params_key(params))

    def placement_for(self, params: dict) -> str:
        """Placement of this instance (a category with variants, e.g. tv, may differ from ``placement``)."""
        return self.placement

    def surfaces(self, params: dict) -> list[Surface]:
        """Tops where small objects can stand ([] if none)."""
        return []

    def light(self, params: dict) -> dict | None:
        """For lamps: {"kind", "position" (local emitter centre), "power_w", "size"}; else None."""
        return None

    def chair_slots(self, params: dict, *, offset: float = 0.3) -> list[tuple[float, float, float]]:
        """Where chairs go around a table or desk: local (x, y, yaw_deg), a chair's front facing the
        table, its centre ``offset`` metres out from the edge; [] for categories without seats."""
        return []

    def __repr__(self) -> str:
        return f"<FurnitureType {self.name}>"

    # -- for subclasses ------------------------------------------------------------------------
    def _sample(self, rng: np.random.Generator, room_type: str) -> dict:
        raise NotImplementedError

    def _build(self, params: dict) -> list[Part]:
        raise NotImplementedError


_TYPES_BY_NAME: dict[str, FurnitureType] = {}


def register(cls: type[FurnitureType]) -> type[FurnitureType]:
    """Class decorator: instantiate a category and add it to the registry."""
    inst = cls()
    if not inst.name or inst.name in _TYPES_BY_NAME:
        raise ValueError(f"register: bad or duplicate category name {inst.name!r}")
    for slot, fams in inst.slots.items():
        bad = [f for f in fams if f not in MATERIAL_FAMILIES]
        if bad:
            raise ValueError(f"{inst.name}: slot {slot!r} names unknown families {bad}")
    if inst.placement not in PLACEMENTS:
        raise ValueError(f"{inst.name}: unknown placement {inst.placement!r}")
    _TYPES_BY_NAME[inst.name] = inst
    return cls


@lru_cache(maxsize=1024)
def _measured_footprint(name: str, key: str) -> tuple[float, float, float]:
    parts = _TYPES_BY_NAME[name].build(json.loads(key))
    lo, hi = bounds_of(parts)
    return (float(hi[0] - lo[0]), float(hi[1] - lo[1]), float(hi[2] - lo[2]))


def bounds_of(parts: list[Part]) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) corners of the union of the parts' meshes."""
    v = np.vstack([p.mesh.vertices for p in parts])
    return v.min(axis=0), v.max(axis=0)


def centre_parts(parts: list[Part]) -> tuple[list[Part], np.ndarray]:
    """Translate parts so their bounds are centred in x, y with z starting at 0; returns (parts, shift)."""
    lo, hi = bounds_of(parts)
    shift = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    for p in parts:
        p.mesh.apply_translation(shift)
    return parts, shift
