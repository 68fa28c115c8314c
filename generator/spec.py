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

from .config import ROOM_TYPES, SceneConfig
from .records import Building, FloorPlan, Opening, Room, SceneObject
from .seeding import check_seed, stage_rng

SCHEMA = "lenscope.scene/1"
GENERATOR_VERSION = "0.1.0"
OPENING_KINDS = ("door", "window", "portal")
LIGHT_KINDS = ("area", "point", "spot", "sun")

#: Floor / wall family preferences per room type (subsets of materials.ARCHITECTURE_SLOTS).
FLOOR_PREF: dict[str, tuple[str, ...]] = {
    "bathroom": ("tiles", "marble", "tiles", "concrete"),
    "kitchen": ("tiles", "parquet", "concrete", "marble", "wood_oak"),
    "corridor": ("parquet", "tiles", "wood_oak", "concrete", "carpet"),
}
WALL_PREF: dict[str, tuple[str, ...]] = {
    "bathroom": ("tiles", "tiles", "painted_plaster", "marble"),
    "kitchen": ("painted_plaster", "tiles", "painted_plaster", "wallpaper"),
    "bedroom": ("painted_plaster", "wallpaper", "painted_plaster"),
    "meeting_room": ("painted_plaster", "concrete", "painted_plaster"),
    "office": ("painted_plaster", "concrete", "painted_plaster"),
}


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
    """A scene description (the JSON dict of schema ``lenscope.scene/1``)."""

    data: dict  #: the JSON document

    # -- accessors ----------------------------------------------------------------------------------
    @property
    def seed(self) -> int:
        return int(self.data["seed"])

    @property
    def rooms(self) -> list[dict]:
        return self.data["rooms"]

    @property
    def openings(self) -> list[dict]:
        return self.data["openings"]

    @property
    def objects(self) -> list[dict]:
        return self.data["objects"]

    @property
    def materials(self) -> list[dict]:
        return self.data["materials"]

    @property
    def lights(self) -> list[dict]:
        return self.data["lights"]

    @property
    def building(self) -> dict:
        return self.data["building"]

    # -- typed records, read from the JSON document (they share its params and materials dicts) --
    def plan(self) -> FloorPlan:
        """The building, rooms and openings as :class:`~lenscope.generator.records.FloorPlan` records."""
        return FloorPlan.from_dict(self.data)

    def building_record(self) -> Building:
        """The building shell as a :class:`~lenscope.generator.records.Building`."""
        return Building.from_dict(self.data["building"])

    def room_records(self) -> list[Room]:
        """The rooms as :class:`~lenscope.generator.records.Room` records (world frame, metres)."""
        return [Room.from_dict(r) for r in self.data["rooms"]]

    def opening_records(self) -> list[Opening]:
        """The openings as :class:`~lenscope.generator.records.Opening` records (world frame, metres)."""
        return [Opening.from_dict(o) for o in self.data["openings"]]

    def object_records(self) -> list[SceneObject]:
        """The objects as :class:`~lenscope.generator.records.SceneObject` records (world, metres, degrees)."""
        return [SceneObject.from_dict(ob) for ob in self.data["objects"]]

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    # -- serialisation ------------------------------------------------------------------------------
    def to_json(self) -> str:
        """Canonical JSON text (sorted keys, 6-decimal floats): byte-identical per seed and version."""
        return dumps_json(round_floats(self.data))

    def to_dict(self) -> dict:
        """A deep copy of the document."""
        return json.loads(self.to_json())

    @classmethod
    def from_json(cls, text: str, *, source: str = "scene.json") -> "SceneSpec":
        """Parse and validate canonical JSON text."""
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise UserError(f"{source}: not valid JSON ({exc})") from None
        spec = cls(data)
        spec.validate(source=source)
        spec._read_records(source)
        return spec

    def _read_records(self, source: str) -> None:
        """Read every building, room, opening and object record back (UserError naming a bad field)."""
        try:
            self.plan()
            self.object_records()
        except (KeyError, TypeError, ValueError) as exc:
            raise UserError(f"{source}: {exc}") from None

    @classmethod
    def from_dict(cls, data: dict, *, source: str = "spec") -> "SceneSpec":
        """Wrap and validate a dict (rounded like the JSON form)."""
        spec = cls(round_floats(data))
        spec.validate(source=source)
        return spec

    def save(self, path: str | os.PathLike) -> None:
        """Write ``scene.json`` atomically."""
        write_text(path, self.to_json())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "SceneSpec":
        """Read and validate a ``scene.json``."""
        path = Path(path)
        if not path.is_file():
            raise UserError(f"{path}: scene spec not found")
        return cls.from_json(path.read_text("utf-8"), source=str(path))

    # -- validation -----------------------------------------------------------------------------
    def validate(self, *, source: str = "spec") -> None:
        """Check the schema and every cross-reference; UserError naming the field on failure."""
        d = self.data

        def fail(msg: str) -> None:
            raise UserError(f"{source}: {msg}")

        if not isinstance(d, dict):
            fail("expected a JSON object")
        if d.get("schema") != SCHEMA:
            fail(f"schema: expected {SCHEMA!r}, got {d.get('schema')!r}")
        for key in ("generator_version", "seed", "density", "config", "building", "rooms", "openings",
                    "objects", "materials", "lights", "environment", "provenance"):
            if key not in d:
                fail(f"missing field {key!r}")
        if isinstance(d["seed"], bool) or not isinstance(d["seed"], int) or d["seed"] < 0:
            fail(f"seed: expected a non-negative integer, got {d['seed']!r}")
        mats = d["materials"]
        for i, m in enumerate(mats):
            if m.get("id") != i:
                fail(f"materials[{i}].id: expected {i}, got {m.get('id')!r}")
            if not isinstance(m.get("family"), str):
                fail(f"materials[{i}].family: expected a string")
        n_mat = len(mats)

        def check_mats(where: str, ref: dict) -> None:
            if not isinstance(ref, dict):
                fail(f"{where}.materials: expected an object")
            for slot, mid in ref.items():
                if isinstance(mid, bool) or not isinstance(mid, int) or not 0 <= mid < n_mat:
                    fail(f"{where}.materials.{slot}: unknown material id {mid!r}")

        rooms = d["rooms"]
        if not 1 <= len(rooms) <= 6:
            fail(f"rooms: expected 1-6 rooms, got {len(rooms)}")
        for i, r in enumerate(rooms):
            if r.get("id") != i:
                fail(f"rooms[{i}].id: expected {i}, got {r.get('id')!r}")
            if r.get("type") not in ROOM_TYPES:
                fail(f"rooms[{i}].type: unknown room type {r.get('type')!r}")
            x0, y0, x1, y1 = r["rect"]
            if not (x1 > x0 and y1 > y0):
                fail(f"rooms[{i}].rect: empty rectangle {r['rect']}")
            if not r.get("height", 0) > 0:
                fail(f"rooms[{i}].height: must be positive")
            check_mats(f"rooms[{i}]", r.get("materials", {}))
        for i, o in enumerate(d["openings"]):
            if o.get("id") != i:
                fail(f"openings[{i}].id: expected {i}, got {o.get('id')!r}")
            if o.get("kind") not in OPENING_KINDS:
                fail(f"openings[{i}].kind: unknown {o.get('kind')!r}")
            if o.get("axis") not in ("x", "y"):
                fail(f"openings[{i}].axis: expected 'x' or 'y', got {o.get('axis')!r}")
            for rid in o["rooms"]:
                if not -1 <= rid < len(rooms):
                    fail(f"openings[{i}].rooms: unknown room {rid}")
            if not o["to"] > o["from"] or not o["top"] > o["sill"]:
                fail(f"openings[{i}]: empty extent")
            check_mats(f"openings[{i}]", o.get("materials", {}))
        objs = d["objects"]
        for i, ob in enumerate(objs):
            if ob.get("id") != i:
                fail(f"objects[{i}].id: expected {i}, got {ob.get('id')!r}")
            if not isinstance(ob.get("category"), str):
                fail(f"objects[{i}].category: expected a string")
            if not 0 <= ob.get("room", -1) < len(rooms):
                fail(f"objects[{i}].room: unknown room {ob.get('room')!r}")
            par = ob.get("parent")
            if par is not None and not (isinstance(par, int) and 0 <= par < i):
                fail(f"objects[{i}].parent: must be the id of an earlier object, got {par!r}")
            if len(ob.get("position", [])) != 3:
                fail(f"objects[{i}].position: expected [x, y, z]")
            if "asset" in ob and not (isinstance(ob["asset"], str) and isinstance(ob.get("asset_sha256"), str)
                                      and len(ob["asset_sha256"]) == 64 and len(ob.get("scale", [])) == 3):
                fail(f"objects[{i}]: a catalog object needs asset, asset_sha256 (64 hex digits) and scale [sx, sy, sz]")
            check_mats(f"objects[{i}]", ob.get("materials", {}))
        for i, li in enumerate(d["lights"]):
            if li.get("id") != i:
                fail(f"lights[{i}].id: expected {i}, got {li.get('id')!r}")
            if li.get("kind") not in LIGHT_KINDS:
                fail(f"lights[{i}].kind: unknown {li.get('kind')!r}")
            if not li.get("power_w", -1) >= 0:
                fail(f"lights[{i}].power_w: must be non-negative")
            ob = li.get("object")
            if ob is not None and not 0 <= ob < len(objs):
                fail(f"lights[{i}].object: unknown object {ob!r}")


# ------------------------------------------------------------------------------------------------
# materials stage
# ------------------------------------------------------------------------------------------------
class _MaterialBook:
    """Collects the scene's materials; reuses some so that palettes repeat like real interiors."""

    def __init__(self, rng: np.random.Generator, tex_rng: np.random.Generator, textures, config: SceneConfig):
        self.rng, self.tex_rng, self.textures, self.config = rng, tex_rng, textures, config
        self.items: list[dict] = []
        self.provenance: dict[str, dict] = {}

    def new(self, family: str) -> int:
        from .materials import TEXTURABLE, sample_material

        m = sample_material(family, self.rng)
        texture = None
        if self.textures is not None and family in TEXTURABLE:
            if self.tex_rng.uniform() < self.config.texture_probability:
                texture = self.textures.pick(family, self.tex_rng)
                if texture is not None:
                    for rec in self.textures.provenance(texture):
                        self.provenance[rec["asset"]] = rec
        self.items.append({"id": len(self.items), "family": m["family"], "params": m["params"], "texture": texture})
        return len(self.items) - 1

    def pick(self, families: tuple[str, ...], reuse: float = 0.0) -> int:
        families = tuple(families)
        if reuse > 0 and self.rng.uniform() < reuse:
            existing = [m["id"] for m in self.items if m["family"] in families]
            if existing:
                return existing[int(self.rng.integers(len(existing)))]
        return self.new(families[int(self.rng.integers(len(families)))])


def assign_materials(rng: np.random.Generator, tex_rng: np.random.Generator, plan: FloorPlan,
                     objects: list[SceneObject], registry: dict, config: SceneConfig,
                     textures=None) -> tuple[list[dict], list[dict]]:
    """Fill ``materials`` of the plan's rooms and openings and of ``objects`` (records) in place;
    returns (material records, provenance records)."""
    from .materials import ARCHITECTURE_SLOTS

    book = _MaterialBook(rng, tex_rng, textures, config)
    ceiling = book.pick(ARCHITECTURE_SLOTS["ceiling"])
    skirting = book.pick(ARCHITECTURE_SLOTS["skirting"])
    door_frame = book.pick(ARCHITECTURE_SLOTS["door_frame"])
    door_leaf = book.pick(ARCHITECTURE_SLOTS["door_leaf"])
    window_frame = book.pick(ARCHITECTURE_SLOTS["window_frame"])
    glass = book.pick(ARCHITECTURE_SLOTS["glass"])
    for room in plan.rooms:
        allowed_f = ARCHITECTURE_SLOTS["floor"]
        allowed_w = ARCHITECTURE_SLOTS["wall"]
        fl = tuple(f for f in FLOOR_PREF.get(room.type, allowed_f) if f in allowed_f) or allowed_f
        wl = tuple(f for f in WALL_PREF.get(room.type, allowed_w) if f in allowed_w) or allowed_w
        room.materials = {"floor": book.pick(fl, reuse=0.25), "wall": book.pick(wl, reuse=0.35),
                             "ceiling": ceiling, "skirting": skirting}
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
    from .catalog import ASSET_STREAM, Catalog, asset_materials, is_catalog, library_record
    from .layout import plan_floor
    from .lights_spec import environment, make_lights
    from .placement import check_satisfiable, furnish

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
                                             plan, procedural, registry, config, textures)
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
            "objects": [ob.to_dict() for ob in objects], "materials": materials, "lights": lights,
            "environment": env, "provenance": provenance, "assets": library_record(library)}
    return SceneSpec.from_dict(data, source=f"seed {seed}")
