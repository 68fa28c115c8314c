"""SceneSpec: the versioned JSON document that fully describes one scene, generated from one seed.

Schema ``lenscope.scene/1`` (documented in docs/generator.md). World frame Z up, metres, degrees.
``generate_spec(seed, config)`` runs the stages floor plan -> furniture -> materials -> lights ->
environment, each on its own seeded stream (``seeding.stage_rng``); the result is rounded to 6
decimals so that the in-memory spec equals its canonical JSON (``to_json``) exactly.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lenscope.atomic import dumps_json, write_text
from lenscope.errors import UserError

from .config import SceneConfig
from .records import Building, FloorPlan, Light, Material, Opening, Room, SceneObject
from .seeding import check_seed, stage_rng
from .spec_checks import SCHEMA, check_document

GENERATOR_VERSION = "0.1.0"

#: Floor / wall / ceiling family preferences per room type (subsets of materials.ARCHITECTURE_SLOTS;
#: a family listed twice is drawn twice as often).
FLOOR_PREF: dict[str, tuple[str, ...]] = {
    "living_room": ("parquet", "wood_oak", "parquet", "wood_walnut", "carpet", "tiles", "vinyl"),
    "kitchen": ("tiles", "tiles", "vinyl", "parquet", "concrete", "wood_oak"),
    "bedroom": ("parquet", "wood_oak", "carpet", "carpet", "wood_walnut"),
    "bathroom": ("tiles", "tiles", "marble", "tiles", "vinyl"),
    "office": ("carpet", "vinyl", "carpet", "parquet"),
    "corridor": ("parquet", "tiles", "wood_oak", "vinyl", "concrete"),
    "meeting_room": ("carpet", "vinyl", "carpet", "parquet"),
    "open_office": ("carpet", "carpet", "vinyl", "concrete"),
    "lobby": ("tiles", "marble", "concrete", "tiles", "wood_oak"),
    "wc": ("tiles", "tiles", "vinyl"),
}
WALL_PREF: dict[str, tuple[str, ...]] = {
    "living_room": ("painted_plaster", "painted_plaster", "wallpaper", "brick", "wood_panel"),
    "kitchen": ("tiles", "painted_plaster", "tiles", "brick", "painted_plaster"),
    "bedroom": ("painted_plaster", "wallpaper", "painted_plaster", "wallpaper", "wood_panel"),
    "bathroom": ("tiles", "tiles", "tiles", "painted_plaster"),
    "office": ("painted_plaster", "painted_plaster", "concrete", "wood_panel", "brick"),
    "corridor": ("painted_plaster", "wallpaper", "painted_plaster", "wood_panel", "brick"),
    "meeting_room": ("painted_plaster", "wood_panel", "concrete", "painted_plaster"),
    "open_office": ("painted_plaster", "concrete", "brick", "painted_plaster"),
    "lobby": ("concrete", "wood_panel", "tiles", "brick", "painted_plaster"),
    "wc": ("tiles", "tiles", "painted_plaster"),
}
CEILING_PREF: dict[str, tuple[str, ...]] = {
    "living_room": ("painted_plaster", "painted_plaster", "wood_panel"),
    "kitchen": ("painted_plaster",),
    "bedroom": ("painted_plaster", "painted_plaster", "wood_panel"),
    "bathroom": ("painted_plaster",),
    "office": ("ceiling_panels", "ceiling_panels", "painted_plaster"),
    "corridor": ("painted_plaster", "ceiling_panels"),
    "meeting_room": ("ceiling_panels", "ceiling_panels", "wood_panel"),
    "open_office": ("ceiling_panels",),
    "lobby": ("painted_plaster", "wood_panel", "ceiling_panels"),
    "wc": ("ceiling_panels", "painted_plaster"),
}
#: Slots whose materials get the procedural image finish of their family (when no photo set is drawn).
FINISH_SLOTS = ("floor", "wall", "ceiling")


def round_floats(obj: Any, nd: int = 6) -> Any:
    """Round every float in a JSON-like tree to ``nd`` decimals (and turn -0.0 into 0.0)."""
    if isinstance(obj, float):
        if not np.isfinite(obj):
            raise ValueError(f"spec: non-finite number {obj!r}")
        v = round(obj, nd)
        return 0.0 if v == 0 else v
    if isinstance(obj, (np.floating,)):
        return round_floats(float(obj), nd)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, dict):
        return {str(k): round_floats(v, nd) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [round_floats(v, nd) for v in obj]
    return obj


@dataclass
class SceneSpec:
    """A scene description (schema ``lenscope.scene/1``) as typed records: the building shell, rooms,
    openings, objects, materials and lights (world frame Z up, metres, degrees).

    ``from_dict``/``from_json``/``load`` check the document and read it into records; ``to_dict`` and
    ``to_json`` write it back (``to_json`` is the canonical, byte-identical JSON of the document).
    ``config``, ``environment``, ``provenance`` and ``assets`` stay the JSON values they are.
    """

    seed: int  #: the seed it was generated from
    density: str  #: furnishing preset (vocabulary.Density)
    config: dict[str, Any]  #: the SceneConfig it was generated with (``SceneConfig.to_dict()``)
    building: Building  #: the shell shared by every room
    rooms: list[Room]  #: ids 0..n-1 in order
    openings: list[Opening]  #: doors and portals, then windows, ids in order
    objects: list[SceneObject]  #: furniture and small objects, ids in order
    materials: list[Material]  #: ids in order
    lights: list[Light]  #: ceiling lights per room, then lamps, ids in order
    environment: dict[str, Any]  #: sky, sun and optional HDRI (lights_spec.environment)
    provenance: list[dict[str, Any]]  #: licence records of the CC0 files it uses
    assets: dict[str, Any] | None = None  #: the asset library it draws from (None: procedural only)
    generator_version: str = GENERATOR_VERSION
    schema: str = SCHEMA

    def plan(self) -> FloorPlan:
        """The building, rooms and openings as a :class:`~lenscope.generator.records.FloorPlan` (the same records)."""
        return FloorPlan(building=self.building, rooms=self.rooms, openings=self.openings)

    # -- serialisation ------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The JSON document (rounded like its canonical JSON; a new dict, records written out)."""
        return round_floats({
            "schema": self.schema, "generator_version": self.generator_version, "seed": self.seed,
            "density": self.density, "config": self.config, "building": self.building.to_dict(),
            "rooms": [r.to_dict() for r in self.rooms], "openings": [o.to_dict() for o in self.openings],
            "objects": [ob.to_dict() for ob in self.objects], "materials": [m.to_dict() for m in self.materials],
            "lights": [li.to_dict() for li in self.lights], "environment": self.environment,
            "provenance": self.provenance, "assets": self.assets})

    def to_json(self) -> str:
        """Canonical JSON text (sorted keys, 6-decimal floats): byte-identical per seed and version."""
        return dumps_json(self.to_dict())

    @classmethod
    def from_dict(cls, data: dict, *, source: str = "spec") -> "SceneSpec":
        """Check a JSON document (rounded like the JSON form) and read it into records; UserError
        naming ``source`` and the field on failure."""
        data = round_floats(data)
        check_document(data, source)
        try:
            return cls(seed=data["seed"], density=data["density"], config=data["config"],
                       building=Building.from_dict(data["building"]),
                       rooms=[Room.from_dict(r) for r in data["rooms"]],
                       openings=[Opening.from_dict(o) for o in data["openings"]],
                       objects=[SceneObject.from_dict(ob) for ob in data["objects"]],
                       materials=[Material.from_dict(m) for m in data["materials"]],
                       lights=[Light.from_dict(li) for li in data["lights"]],
                       environment=data["environment"], provenance=data["provenance"],
                       assets=data.get("assets"), generator_version=data["generator_version"],
                       schema=data["schema"])
        except (KeyError, TypeError, ValueError) as exc:
            raise UserError(f"{source}: {exc}") from None

    @classmethod
    def from_json(cls, text: str, *, source: str = "scene.json") -> "SceneSpec":
        """Parse, check and read canonical JSON text."""
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise UserError(f"{source}: not valid JSON ({exc})") from None
        return cls.from_dict(data, source=source)

    def save(self, path: str | os.PathLike) -> None:
        """Write ``scene.json`` atomically."""
        write_text(path, self.to_json())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "SceneSpec":
        """Read and check a ``scene.json``."""
        path = Path(path)
        if not path.is_file():
            raise UserError(f"{path}: scene spec not found")
        return cls.from_json(path.read_text("utf-8"), source=str(path))


# ------------------------------------------------------------------------------------------------
# materials stage
# ------------------------------------------------------------------------------------------------
class _MaterialBook:
    """Collects the scene's materials; reuses some so that palettes repeat like real interiors.

    ``rng`` draws families and parameters, ``tex_rng`` photo texture sets, ``finish_rng`` the
    procedural finishes of floors, walls and ceilings (one sub-stream per material id, so a photo
    drawn for one material leaves the others' finishes as they are).
    """

    def __init__(self, rng: np.random.Generator, tex_rng: np.random.Generator, textures, config: SceneConfig,
                 finish_rng: np.random.Generator | None = None):
        self.rng, self.tex_rng, self.textures, self.config = rng, tex_rng, textures, config
        finish_rng = finish_rng if finish_rng is not None else tex_rng.spawn(1)[0]
        self.finish_key = int(finish_rng.integers(0, 2**63 - 1))  #: each material's finish: its own sub-stream
        self.items: list[dict] = []
        self.provenance: dict[str, dict] = {}
        self.slot_of: dict[int, str | None] = {}  #: material id -> the finish slot it was made for

    def new(self, family: str, slot: str | None = None, along_u: bool = True) -> int:
        """A new material of ``family``. On a ``slot`` of FINISH_SLOTS it gets the procedural image
        finish of its family when no photo set is drawn, its layout along U when ``along_u`` (wall
        panelling always stands: along V)."""
        from .materials import TEXTURABLE, sample_material
        from .procedural_textures import has_finish, texture_record

        m = sample_material(family, self.rng)
        texture = None
        if self.textures is not None and family in TEXTURABLE:
            if self.tex_rng.uniform() < self.config.texture_probability:
                texture = self.textures.pick(family, self.tex_rng)
                if texture is not None:
                    for rec in self.textures.provenance(texture):
                        self.provenance[rec["asset"]] = rec
        if texture is None and slot in FINISH_SLOTS and has_finish(family):
            along_u = along_u and not (slot == "wall" and family == "wood_panel")
            rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([self.finish_key, len(self.items)])))
            texture = texture_record(family, m["params"], rng, along_u=along_u)
        self.items.append({"id": len(self.items), "family": m["family"], "params": m["params"], "texture": texture})
        self.slot_of[len(self.items) - 1] = slot if slot in FINISH_SLOTS else None
        return len(self.items) - 1

    def pick(self, families: tuple[str, ...], reuse: float = 0.0, slot: str | None = None,
             along_u: bool = True) -> int:
        families = tuple(families)
        if reuse > 0 and self.rng.uniform() < reuse:
            # floors, walls and ceilings reuse their own kind (a finish is laid out for its surface)
            home = slot if slot in FINISH_SLOTS else None
            existing = [m["id"] for m in self.items if m["family"] in families
                        and (home is None or self.slot_of[m["id"]] == home)]
            if existing:
                return existing[int(self.rng.integers(len(existing)))]
        return self.new(families[int(self.rng.integers(len(families)))], slot, along_u)


def _prefs(table: dict[str, tuple[str, ...]], room_type: str, slot: str) -> tuple[str, ...]:
    from .materials import ARCHITECTURE_SLOTS

    allowed = ARCHITECTURE_SLOTS[slot]
    return tuple(f for f in table.get(room_type, allowed) if f in allowed) or allowed


def assign_materials(rng: np.random.Generator, tex_rng: np.random.Generator, plan: FloorPlan,
                     objects: list[SceneObject], registry: dict, config: SceneConfig,
                     textures=None, finish_rng: np.random.Generator | None = None) -> tuple[list[dict], list[dict]]:
    """Fill ``materials`` of the plan's rooms and openings and of ``objects`` (records) in place;
    returns (material records, provenance records).

    Floors, walls and ceilings are drawn per room from the room type's preferences; planks run along
    the room's longer side (world X or Y), wood panelling stands vertically, bricks lie horizontally.
    """
    from .materials import ARCHITECTURE_SLOTS

    book = _MaterialBook(rng, tex_rng, textures, config, finish_rng)
    skirting = book.pick(ARCHITECTURE_SLOTS["skirting"])
    door_frame = book.pick(ARCHITECTURE_SLOTS["door_frame"])
    door_leaf = book.pick(ARCHITECTURE_SLOTS["door_leaf"])
    window_frame = book.pick(ARCHITECTURE_SLOTS["window_frame"])
    glass = book.pick(ARCHITECTURE_SLOTS["glass"])
    for room in plan.rooms:
        x0, y0, x1, y1 = room.rect
        along_x = (x1 - x0) >= (y1 - y0)
        floor = book.pick(_prefs(FLOOR_PREF, room.type, "floor"), reuse=0.25, slot="floor", along_u=along_x)
        # wall UVs run horizontally (U) and up (V): bricks and tiles lie along U
        wall = book.pick(_prefs(WALL_PREF, room.type, "wall"), reuse=0.35, slot="wall")
        ceiling = book.pick(_prefs(CEILING_PREF, room.type, "ceiling"), reuse=0.4, slot="ceiling", along_u=along_x)
        room.materials = {"floor": floor, "wall": wall, "ceiling": ceiling, "skirting": skirting}
    for o in plan.openings:
        if o.kind == "window":
            o.materials = {"frame": window_frame, "glass": glass}
        elif o.kind == "door":
            o.materials = {"frame": door_frame, "leaf": door_leaf}
        else:
            o.materials = {"frame": plan.rooms[o.rooms[0]].materials["wall"]}
    shared: dict[tuple, int] = {}
    for ob in objects:
        t = registry[ob.category]
        mats = {}
        for slot in sorted(t.slots):
            key = (ob.room, ob.category, slot)
            if key in shared and rng.uniform() < 0.9:  # a set of chairs shares its upholstery
                mats[slot] = shared[key]
                continue
            mats[slot] = book.pick(t.slots[slot], reuse=0.3)
            shared[key] = mats[slot]
        ob.materials = mats
    prov = [book.provenance[k] for k in sorted(book.provenance)]
    return book.items, prov


# ------------------------------------------------------------------------------------------------
# the generator
# ------------------------------------------------------------------------------------------------
def generate_spec(seed: int, config: SceneConfig | None = None, *, textures=None, registry: dict | None = None,
                  library=None) -> SceneSpec:
    """Generate the SceneSpec of ``seed``: pure Python, byte-identical JSON for the same seed and version.

    ``textures`` is an optional :class:`lenscope.generator.textures.TextureLibrary` (CC0 sets that may
    replace procedural materials); ``registry`` defaults to the furniture library's REGISTRY;
    ``library`` is an optional :class:`lenscope.generator.assets.AssetLibrary` whose catalog furniture
    replaces procedural pieces with probability ``config.asset_share`` (None: procedural only, the
    same draws as without the option).
    """
    from .asset_furniture import ASSET_STREAM, Catalog, asset_materials, is_catalog, library_record
    from .furnishing_rules import check_satisfiable
    from .layout import plan_floor
    from .lights_spec import environment, make_lights
    from .placement import furnish

    seed = check_seed(seed)
    config = SceneConfig() if config is None else config
    if not isinstance(config, SceneConfig):
        raise ValueError(f"config: expected a SceneConfig, got {type(config).__name__}")
    if registry is None:
        from .furniture import REGISTRY as registry  # noqa: N811
    check_satisfiable(config, registry)
    plan = plan_floor(stage_rng(seed, "floorplan"), config)
    plan = FloorPlan.from_dict(round_floats(plan.to_dict()))  # the plan as its JSON form holds it
    catalog = Catalog(library, registry, config.asset_share) if library is not None else None
    scene_registry = catalog.registry if catalog is not None else registry
    pickers = None if catalog is None else (
        lambda room_id: catalog.picker(stage_rng(seed, "furniture", room_id, ASSET_STREAM)))
    objects = furnish(lambda room_id: stage_rng(seed, "furniture", room_id), plan, config, scene_registry,
                      asset_pickers=pickers, clutter_rngs=lambda room_id: stage_rng(seed, "clutter", room_id))
    objects = [SceneObject.from_dict(ob) for ob in round_floats([ob.to_dict() for ob in objects])]
    procedural = [ob for ob in objects if not is_catalog(ob.params)]
    materials, provenance = assign_materials(stage_rng(seed, "materials"), stage_rng(seed, "materials", 1),
                                             plan, procedural, registry, config, textures,
                                             finish_rng=stage_rng(seed, "materials", 2))
    if catalog is not None:
        catalog_materials, catalog_provenance = asset_materials(objects, catalog, len(materials))
        listed = {rec["asset"] for rec in provenance}  # an image may also be a texture set's
        materials = materials + catalog_materials
        provenance = provenance + [rec for rec in catalog_provenance if rec["asset"] not in listed]
    lights = make_lights(stage_rng(seed, "lights"), plan.rooms, objects, scene_registry, config)
    env = environment(stage_rng(seed, "environment"), config, library)
    data = {"schema": SCHEMA, "generator_version": GENERATOR_VERSION, "seed": seed, "density": config.density,
            "config": config.to_dict(), "building": plan.building.to_dict(),
            "rooms": [r.to_dict() for r in plan.rooms], "openings": [o.to_dict() for o in plan.openings],
            "objects": [ob.to_dict() for ob in objects], "materials": materials,
            "lights": [li.to_dict() for li in lights],
            "environment": env, "provenance": provenance, "assets": library_record(library)}
    return SceneSpec.from_dict(data, source=f"seed {seed}")
