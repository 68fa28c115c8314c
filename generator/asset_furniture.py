"""Catalog furniture: the CC0 asset library's models as Lenscope furniture categories.

A catalog model (``lenscope.generator.assets``: furniture frame, origin at the footprint centre on
the floor, +Y front, +Z up, metres) replaces a procedural piece of the Lenscope category it maps to
(a sofa for a sofa, a chair for a chair); the furnisher draws from the catalog with probability
``SceneConfig.asset_share`` wherever a category has catalog models for the room, on a stream of its
own (``stage_rng(seed, "furniture", room, ASSET_STREAM)``), so that without a library every draw
of the procedural stream is what it was.

- :class:`AssetFurniture` is one model behind the :class:`~lenscope.generator.furniture.FurnitureType`
  interface (``build``, ``footprint``, ``placement_for``, ``surfaces``, ``light``, ``chair_slots``);
  its params are ``{"asset": id, "scale": s, "size": [sx, sy, sz]}`` (plus ``mount_z`` for wall-hung
  models and ``power_w`` for lamps with light sources), so every stage that only sees params can
  tell a catalog piece from a procedural one (:func:`is_catalog`).
- :class:`CatalogCategory` is a registry entry that answers for the procedural type and its catalog
  models alike, dispatching on the params; :class:`Catalog` holds the library's mapped models and
  the scene registry; :class:`AssetPicker` makes one room's catalog draws.
- :func:`asset_materials` turns the models' MTL materials into spec materials of family ``asset``.

Sizes are the catalog's; a piece is scaled uniformly by at most ``SCALE_TOLERANCE`` (the scale is
recorded). Collisions use the model's convex footprint hull, surfaces are the model's horizontal
faces at the catalog's drop-on-top height, lamps light up at the catalog's light sources.

Over 500 lines on purpose: a catalog model behind the FurnitureType interface, its picker and the
library's resolution and checks form one interface whose parts change together.
"""

from __future__ import annotations

import functools
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lenscope.atomic import sha256_file
from lenscope.errors import IntegrityError, UserError

from .furniture.base import FurnitureType, Part, Surface
from .records import Room, SceneObject
from .seeding import stage_key

if TYPE_CHECKING:
    from .assets import AssetFile

#: sub-stream key of the catalog draws of a room: ``stage_rng(seed, "furniture", room, ASSET_STREAM)``
ASSET_STREAM: int = stage_key("assets")
#: a catalog piece is scaled uniformly by a factor in [1 - tolerance, 1 + tolerance]
SCALE_TOLERANCE = 0.05
#: catalog categories never used indoors
EXCLUDED_CATALOG_CATEGORIES = frozenset({"exterior"})
#: what ``SceneConfig.assets`` may say besides a folder
AUTO, NONE = "auto", "none"
NO_LIBRARY_NOTE = "no CC0 asset library installed (lenscope assets fetch): procedural furniture only"

#: Lenscope category of each model of the pinned catalog (Sweet Home 3D's Blend Swap CC-0 catalog in
#: Debian's sweethome3d-furniture 1.8-1) that has a close one.
MODEL_CATEGORIES: dict[str, str] = {
    "L_shaped_sofa": "sofa", "couch": "sofa", "couch2": "sofa", "sofa": "sofa", "sofa2": "sofa",
    "armchair2": "armchair", "designChair": "armchair", "modernArmchair": "armchair",
    "antiqueChair": "chair", "armchair": "chair", "chair": "chair", "chair2": "chair",
    "chairWithCushion": "chair", "oakChair": "chair", "osakaChair": "chair", "plasticChair": "chair",
    "sillaBlanca": "chair", "silla2": "stool", "stool": "stool",
    "bed1": "bed", "bed2": "bed", "bed3": "bed", "bedWithTexture": "bed", "bedsideTable2": "nightstand",
    "cupboard": "wardrobe", "wardrobeWithSlidingDoors": "wardrobe",
    "oakTable": "dining_table", "table": "dining_table", "tableWithTablecloth": "dining_table",
    "desk": "desk", "technicalTable1": "desk", "technicalTable2": "desk",
    "bookcase": "bookshelf", "verticalShelves": "bookshelf", "shelves": "sideboard", "tatami": "rug",
    "augalas": "plant", "cactus": "plant", "decorativePlant": "plant", "littlePlant": "plant",
    "orchids": "plant", "plant": "plant",
    "led_tv": "tv", "refrigerator": "fridge", "whiteBoard": "whiteboard",
    "toiletsUnit": "toilet", "washbasin": "sink", "modernVanity": "sink", "showerStall": "shower",
    "desklamp": "table_lamp", "lamp2": "ceiling_lamp", "wallLight": "wall_lamp",
    # small things that stand on tables, counters and shelves, in the rooms of their catalog category
    "beerGlass": "prop", "bread": "prop", "butter": "prop", "caffe_final": "prop", "coffeeBrewer": "prop",
    "cupcake": "prop", "kitchenaid": "prop", "knifeStandSwap": "prop", "mamadeira": "prop", "plasticCup": "prop",
    "tetrapak": "prop", "yogurtBottle": "prop", "comb": "prop", "cosmeticsPot": "prop", "flacon": "prop",
    "cissors_swap": "prop", "kalender": "prop", "ruler": "prop", "textMarker": "prop", "deer": "prop",
    "briefcase": "prop", "cardGame": "prop", "cartoon_biplane": "prop", "handbag": "prop", "housePuzzle": "prop",
    "teddyBear": "prop",
    "headphones": "prop", "iphone": "prop", "speaker2": "prop", "speaker3": "prop", "tableFan": "prop",
    "televisionCabinet": "sideboard", "pianoBench": "stool",
}
#: rooms of props whose catalog category (``Miscellaneous``) says none
MODEL_ROOMS: dict[str, tuple[str, ...]] = {
    "headphones": ("living_room", "bedroom", "office"), "iphone": ("living_room", "bedroom", "office", "meeting_room"),
    "speaker2": ("living_room", "bedroom", "office"), "speaker3": ("living_room", "bedroom"),
    "tableFan": ("living_room", "bedroom", "office"),
}
#: models of the pinned catalog deliberately left out: no close Lenscope category (props, appliances,
#: toys, vehicles, radiators), or a role the generator has no place for (shower heads, towel rails)
LEFT_OUT: frozenset[str] = frozenset("""
    ammoBox babyRockingBed barrel basketball bench bidet bootie box caballito ceilingFan chicken
    childHut childSwing crate cuckooClock deckChair doubleOven dustbin electricGuitar emergencySign
    fence fireExtinguisher flowerBox foldingChair forkLift horse2 lantern lockedLocker mano_cooktop
    mofx_mailbox motorbike numberLock oven pallet peterbilt pianoAQueue plantie poolTable potty radiator
    radiator1 radiator2 radiator3 rangeHood relaxChair riggedFan rock1 rock2 rock3 seesaw
    shippingContainer shower showerDoor slippers spiralStaircase stoneLantern stove table_football
    tennisRacket toiletBrush toiletPaperDispenser towel2 towel3 umbrella umbrellaFolded urinal
    wheelbarrow
""".split())
#: room types of each catalog category, for models whose Lenscope category does not say (props)
CATALOG_ROOMS: dict[str, tuple[str, ...]] = {
    "living room": ("living_room",), "kitchen": ("kitchen",), "bedroom": ("bedroom",),
    "bathroom": ("bathroom",), "office": ("office", "meeting_room"),
}
#: for models of other catalogs: (words in the catalog name, Lenscope category), first match wins;
#: "table" and "lamp" are refined by size (:func:`_refine`)
NAME_KEYWORDS: tuple[tuple[str, str], ...] = (
    ("bedside", "nightstand"), ("nightstand", "nightstand"), ("sofa", "sofa"), ("couch", "sofa"),
    ("armchair", "armchair"), ("bed", "bed"), ("stool", "stool"), ("chair", "chair"),
    ("wardrobe", "wardrobe"), ("bookcase", "bookshelf"), ("bookshelf", "bookshelf"), ("shelves", "bookshelf"),
    ("sideboard", "sideboard"), ("desk lamp", "table_lamp"), ("lamp", "table_lamp"), ("light", "table_lamp"),
    ("desk", "desk"), ("table", "dining_table"), ("plant", "plant"), ("tv", "tv"), ("television", "tv"),
    ("toilet", "toilet"), ("washbasin", "sink"), ("sink", "sink"), ("vanity", "sink"),
    ("bathtub", "bathtub"), ("shower stall", "shower"), ("refrigerator", "fridge"), ("fridge", "fridge"),
    ("whiteboard", "whiteboard"), ("white board", "whiteboard"),
)
#: categories whose pieces carry small objects (their procedural types have surfaces)
HOST_CATEGORIES = frozenset({"bookshelf", "coffee_table", "desk", "dining_table", "fridge", "kitchen_counter",
                             "meeting_table", "nightstand", "office_cabinet", "sideboard", "sink", "wall_shelf"})
#: electric power (Blender W) drawn for a catalog lamp of each category
LAMP_POWER: dict[str, tuple[float, float]] = {
    "table_lamp": (15.0, 40.0), "floor_lamp": (30.0, 80.0), "ceiling_lamp": (40.0, 120.0), "wall_lamp": (20.0, 60.0),
}
SURFACE_MARGIN = 0.03  #: objects stand this far inside the edge of a top, metres
SURFACE_MIN_CLEAR = 0.3  #: parts of a top with less free height above are no surface, metres


@dataclass(frozen=True)
class CatalogOnlyCategory:
    """A Lenscope category that only catalog models fill (no procedural type)."""

    name: str  #: category name
    semantic: str  #: class of generator/semantics.py
    placement: str  #: placement kind (furniture/base.py PLACEMENTS)
    rooms: tuple[str, ...]  #: room types it belongs to


CATALOG_ONLY: dict[str, CatalogOnlyCategory] = {
    "wall_lamp": CatalogOnlyCategory("wall_lamp", "lamp", "wall_hung",
                                     ("living_room", "bedroom", "corridor", "bathroom", "office")),
    # rooms: each prop's catalog category's (CATALOG_ROOMS)
    "prop": CatalogOnlyCategory("prop", "otherprop", "on_surface", ()),
}


@dataclass(frozen=True)
class CatalogSurface(Surface):
    """A top of a catalog model; ``clear`` is the free height above it (metres, local frame)."""

    clear: float = 9.0  #: free height above ``z`` over ``rect``, metres


# ------------------------------------------------------------------------------------------------
# params, libraries
# ------------------------------------------------------------------------------------------------
def is_catalog(params) -> bool:
    """True for the params of a catalog piece (they name an asset)."""
    return isinstance(params, dict) and "asset" in params


def catalog_size(params: dict) -> tuple[float, float, float]:
    """(sx, sy, sz) of a catalog piece's box, centred in x, y, z from 0 (metres, scale applied)."""
    sx, sy, sz = params["size"]
    return (float(sx), float(sy), float(sz))


def resolve_library(setting: str):
    """The AssetLibrary that ``SceneConfig.assets`` names: ``"auto"`` the installed one (None, with a
    note on stderr once per process, when there is none), ``"none"`` None, else the library folder
    (UserError naming it when it has no library)."""
    from .assets import AssetLibrary, default_library

    if setting == NONE:
        return None
    if setting == AUTO:
        lib = default_library()
        if lib is None:
            _note_no_library()
        return lib
    folder = Path(setting).expanduser()
    if not (folder / "ledger.json").is_file():
        raise UserError(f"assets: {folder}: no asset library there (run `lenscope assets fetch --dir {folder}`)")
    return AssetLibrary.open(folder)


@functools.lru_cache(maxsize=1)
def _note_no_library() -> None:
    """Say on stderr that scenes get procedural furniture only (cached: once per process)."""
    print(NO_LIBRARY_NOTE, file=sys.stderr)


def library_record(library) -> dict | None:
    """The spec's ``assets`` record of a library: ``{"ledger_sha256", "format"}`` (None without one)."""
    if library is None:
        return None
    import json

    ledger = library.root / "ledger.json"
    return {"ledger_sha256": sha256_file(ledger), "format": json.loads(ledger.read_text("utf-8"))["format"]}


def mesh_file(entry) -> "AssetFile":
    """The ledger's record (AssetFile) of a furniture entry's ``mesh.npz``."""
    for f in entry.files:
        if f.path.endswith("/mesh.npz"):
            return f
    raise IntegrityError(f"asset {entry.id}: the ledger lists no mesh.npz")


def load_verified_mesh(library, asset_id: str, sha256: str):
    """The AssetMesh of ``asset_id`` after checking that its ``mesh.npz`` hashes to ``sha256``
    (IntegrityError naming the asset otherwise)."""
    path = library.root / "furniture" / asset_id / "mesh.npz"
    if not path.is_file():
        raise IntegrityError(f"asset {asset_id}: {path} is missing (run `lenscope assets fetch`)")
    actual = sha256_file(path)
    if actual != sha256:
        raise IntegrityError(f"asset {asset_id}: {path} has sha256 {actual[:12]}..., expected {sha256[:12]}... "
                             "(run `lenscope assets fetch`)")
    return _load_mesh(library.root, asset_id, sha256)


@functools.lru_cache(maxsize=256)
def _load_mesh(root: Path, asset_id: str, sha256: str):
    from .assets import AssetLibrary

    return AssetLibrary.open(root).load_mesh(asset_id)


def srgb_to_linear(c) -> list[float]:
    """sRGB-encoded [0, 1] values -> linear Rec.709 (the IEC 61966-2-1 decoding)."""
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return [float(v) for v in lin]


# ------------------------------------------------------------------------------------------------
# mapping
# ------------------------------------------------------------------------------------------------
def lenscope_category(entry) -> str | None:
    """The Lenscope category a catalog furniture entry maps to, None when it has none (or is an
    exterior model, a door or a window)."""
    rec = entry.record
    if entry.category.lower() in EXCLUDED_CATALOG_CATEGORIES or rec.get("door_or_window"):
        return None
    if entry.id in MODEL_CATEGORIES:
        return MODEL_CATEGORIES[entry.id]
    if entry.id in LEFT_OUT:
        return None
    words = " " + "".join(ch if ch.isalnum() else " " for ch in entry.name.lower()) + " "
    for keyword, category in NAME_KEYWORDS:
        if f" {keyword} " in words or f" {keyword}s " in words:
            return _refine(category, entry)
    return None


def _refine(category: str, entry) -> str:
    """Tables and lamps of other catalogs by size: low tables are coffee tables; a lamp near the
    ceiling hangs from it, one above the floor is a wall light, a tall one stands in a corner."""
    _w, _d, h = entry.size_m
    elevation = float(entry.record.get("elevation_m") or 0.0)
    if category == "dining_table" and h < 0.55:
        return "coffee_table"
    if category == "table_lamp":
        if elevation + h > 2.2:
            return "ceiling_lamp"
        if elevation > 0.5:
            return "wall_lamp"
        if h > 1.2:
            return "floor_lamp"
    return category


def model_placement(category: str, base_placement: str, entry) -> str:
    """Placement kind of a catalog model: its category's, except small plants (on surfaces), TVs on
    a stand (on surfaces) or hung (wall-hung), and floor-standing models of wall-hung categories
    (against a wall: a whiteboard on feet)."""
    _w, _d, h = entry.size_m
    elevation = float(entry.record.get("elevation_m") or 0.0)
    if category == "plant":
        return "on_surface" if h <= 0.6 else "corner"
    if category == "tv":
        return "wall_hung" if elevation > 0.3 else "on_surface"
    if base_placement == "wall_hung" and elevation <= 0.0:
        return "wall"
    return base_placement


# ------------------------------------------------------------------------------------------------
# one model
# ------------------------------------------------------------------------------------------------
class AssetFurniture(FurnitureType):
    """One catalog model as a furniture type (params: ``{"asset", "scale", "size"}`` and optionally
    ``mount_z``, ``power_w``). The mesh is read on first use and checked against the ledger's sha256."""

    def __init__(self, library, entry, category: str, semantic: str, placement: str, rooms: tuple[str, ...]):
        self.library, self.entry = library, entry
        self.id = entry.id
        self.name = category
        self.semantic = semantic
        self.placement = placement
        self.rooms = rooms
        self.sha256 = mesh_file(entry).sha256
        self.max_triangles = int(entry.record.get("triangles") or 0)
        self.elevation = float(entry.record.get("elevation_m") or 0.0)
        self._mesh = None

    def __repr__(self) -> str:
        return f"<AssetFurniture {self.id} as {self.name}>"

    # -- the model --------------------------------------------------------------------------------
    @property
    def mesh(self):
        """The AssetMesh (furniture frame, metres, catalog size)."""
        if self._mesh is None:
            self._mesh = load_verified_mesh(self.library, self.id, self.sha256)
        return self._mesh

    @property
    def slots(self) -> dict[str, tuple[str, ...]]:
        """One material slot per material group: ``g000``, ``g001``..."""
        return {f"g{i:03d}": ("asset",) for i in range(len(self.mesh.groups))}

    def unit_size(self) -> tuple[float, float, float]:
        """(sx, sy, sz) at scale 1: the catalog size, from the entry (metres)."""
        w, d, h = self.entry.size_m
        return (float(w), float(d), float(h))

    def scaled_size(self, scale: float) -> list[float]:
        """The symmetric box (sx, sy, sz) that bounds the model scaled by ``scale`` (metres)."""
        b = self.mesh.bounds.astype(np.float64)
        half = np.maximum(np.abs(b[0, :2]), np.abs(b[1, :2]))
        return [round(2.0 * float(half[0]) * scale, 6), round(2.0 * float(half[1]) * scale, 6),
                round(float(b[1, 2]) * scale, 6)]

    def hull(self, params: dict) -> np.ndarray:
        """(K, 2) counter-clockwise convex footprint hull in the local frame, metres, scale applied."""
        return self.mesh.footprint.astype(np.float64) * float(params["scale"])

    # -- FurnitureType ------------------------------------------------------------------------------
    def sample_params(self, rng: np.random.Generator, *, room_type: str,
                      max_height: float | None = None) -> dict | None:
        """Draw a scale within the tolerance (below ``max_height`` metres when given) and, for lamps
        with light sources, a power; None when even the smallest scale is too tall."""
        h = self.unit_size()[2]
        hi = 1.0 + SCALE_TOLERANCE
        if max_height is not None and h > 0:
            hi = min(hi, max_height / h)
        lo = 1.0 - SCALE_TOLERANCE
        if hi < lo:
            return None
        scale = round(float(rng.uniform(lo, hi)), 4)
        params = {"asset": self.id, "scale": scale, "size": self.scaled_size(scale)}
        if self.placement == "wall_hung":
            params["mount_z"] = round(self.elevation, 4)
        if self.name in LAMP_POWER and self.entry.record.get("light_sources_m"):
            params["power_w"] = round(float(rng.uniform(*LAMP_POWER[self.name])), 4)
        return params

    def build(self, params: dict) -> list[Part]:
        """One part per material group (slot ``g000``...), scaled; transparent groups are not solid."""
        import trimesh

        s = float(params["scale"])
        return [Part(name=f"g{i:03d}", slot=f"g{i:03d}", solid=not g.transparent,
                     mesh=trimesh.Trimesh(g.vertices.astype(np.float64) * s, g.faces, process=False))
                for i, g in enumerate(self.mesh.groups)]

    def footprint(self, params: dict) -> tuple[float, float, float]:
        return catalog_size(params)

    def placement_for(self, params: dict) -> str:
        return self.placement

    def surfaces(self, params: dict) -> list[Surface]:
        """The model's top at the catalog's drop-on-top height (its top when the catalog gives none),
        where it has horizontal faces with free height above; only for host categories."""
        if self.name not in HOST_CATEGORIES:
            return []
        found = _cached_top_surface(self.mesh, self._drop_height())
        if found is None:
            return []
        z, rect, clear = found
        s = float(params["scale"])
        return [CatalogSurface(z=z * s, rect=tuple(v * s for v in rect), clear=min(clear * s, 9.0))]

    def light(self, params: dict) -> dict | None:
        """A point light at the centre of the catalog's light sources (local frame), for lamps."""
        sources = self.entry.record.get("light_sources_m") or []
        if "power_w" not in params or not sources:
            return None
        s = float(params["scale"])
        centre = np.mean(np.asarray(sources, dtype=np.float64), axis=0) * s
        return {"kind": "point", "position": [float(v) for v in centre], "direction": [0.0, 0.0, -1.0],
                "size": 0.05, "power_w": float(params["power_w"])}

    def chair_slots(self, params: dict, *, offset: float = 0.3) -> list[tuple[float, float, float]]:
        return []  # the furnisher seats chairs along the footprint box

    def _drop_height(self) -> float:
        drop = self.entry.record.get("drop_on_top_m")
        return self.unit_size()[2] if drop is None else float(drop)


@functools.lru_cache(maxsize=256)
def _cached_top_surface(mesh, z_top: float) -> tuple[float, tuple, float] | None:
    """:func:`_top_surface`, once per model (AssetMeshes are cached per file and sha256) and process."""
    return _top_surface(mesh, z_top)


def _top_surface(mesh, z_top: float) -> tuple[float, tuple, float] | None:
    """(z, rect, clear) of a model's top at ``z_top`` (metres, scale 1): the largest axis-aligned
    rectangle of its horizontal faces at that height that nothing stands on lower than
    SURFACE_MIN_CLEAR above, inset by the margin; ``clear`` is the free height over it. None when
    nothing is left. Found on a 1 cm raster of the model's plan."""
    import shapely

    if z_top <= 0:
        return None
    tri = mesh.vertices.astype(np.float64)[mesh.faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    zmin, zmax = tri[:, :, 2].min(axis=1), tri[:, :, 2].max(axis=1)
    flat = (norm > 1e-10) & (np.abs(n[:, 2]) > 0.95 * norm) & (zmin >= z_top - 0.03) & (zmax <= z_top + 0.01)
    if not flat.any():
        return None
    res = 0.01
    lo = tri[:, :, :2].reshape(-1, 2).min(axis=0) - res
    shape = tuple(int(v) for v in np.ceil((tri[:, :, :2].reshape(-1, 2).max(axis=0) + res - lo) / res))
    xs = lo[0] + (np.arange(shape[0]) + 0.5) * res
    ys = lo[1] + (np.arange(shape[1]) + 0.5) * res
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    support = shapely.union_all(shapely.polygons(tri[flat][:, :, :2]))
    free = shapely.contains_xy(support.buffer(1e-9), gx, gy)
    above = zmax > z_top + 0.005
    low = above & (zmin < z_top + SURFACE_MIN_CLEAR)
    free &= ~_covered(tri[low][:, :, :2], lo, res, shape)
    cells = _largest_rectangle(free)
    if cells is None:
        return None
    i0, j0, i1, j1 = cells  # inclusive cell ranges
    m = SURFACE_MARGIN
    x0, y0 = lo[0] + i0 * res + m, lo[1] + j0 * res + m
    x1, y1 = lo[0] + (i1 + 1) * res - m, lo[1] + (j1 + 1) * res - m
    if x1 - x0 < 0.08 or y1 - y0 < 0.08:
        return None
    over = above & ~low & (tri[:, :, 0].min(axis=1) < x1) & (tri[:, :, 0].max(axis=1) > x0) \
        & (tri[:, :, 1].min(axis=1) < y1) & (tri[:, :, 1].max(axis=1) > y0)
    clear = min(float(zmin[over].min() - z_top), 9.0) if over.any() else 9.0
    return (float(z_top), tuple(round(float(v), 6) for v in (x0, y0, x1, y1)), clear)


def _covered(tri_xy: np.ndarray, lo: np.ndarray, res: float, shape: tuple[int, int]) -> np.ndarray:
    """(nx, ny) bool raster of the cells that the triangles' plan bounding boxes (grown by a cell) touch."""
    out = np.zeros((shape[0] + 1, shape[1] + 1), dtype=np.int64)
    if len(tri_xy):
        a = np.clip(np.floor((tri_xy.min(axis=1) - lo) / res).astype(np.int64) - 1, 0, None)
        b = np.minimum(np.floor((tri_xy.max(axis=1) - lo) / res).astype(np.int64) + 2, np.array(shape))
        np.add.at(out, (a[:, 0], a[:, 1]), 1)
        np.add.at(out, (b[:, 0], a[:, 1]), -1)
        np.add.at(out, (a[:, 0], b[:, 1]), -1)
        np.add.at(out, (b[:, 0], b[:, 1]), 1)
    return out.cumsum(axis=0).cumsum(axis=1)[:shape[0], :shape[1]] > 0


def _largest_rectangle(grid: np.ndarray) -> tuple[int, int, int, int] | None:
    """(i0, j0, i1, j1), inclusive, of the largest all-True axis-aligned block of a bool raster
    (the histogram-stack method, rows along the first axis); None when the raster is all False."""
    heights = np.zeros(grid.shape[1], dtype=np.int64)
    best, where = 0, None
    for i in range(grid.shape[0]):
        heights = np.where(grid[i], heights + 1, 0)
        stack: list[int] = []
        for j in range(grid.shape[1] + 1):
            h = int(heights[j]) if j < grid.shape[1] else 0
            while stack and int(heights[stack[-1]]) >= h:
                top = stack.pop()
                left = stack[-1] + 1 if stack else 0
                area = int(heights[top]) * (j - left)
                if area > best:
                    best, where = area, (i - int(heights[top]) + 1, left, i, j - 1)
            stack.append(j)
    return where


# ------------------------------------------------------------------------------------------------
# categories and the catalog
# ------------------------------------------------------------------------------------------------
class CatalogCategory(FurnitureType):
    """A registry entry for a category with catalog models: procedural params go to the procedural
    type (``base``, None for catalog-only categories), catalog params to the model they name."""

    def __init__(self, name: str, base: FurnitureType | None, semantic: str, placement: str,
                 rooms: tuple[str, ...], models: dict[str, AssetFurniture]):
        self.name, self.base, self.semantic, self.placement, self.rooms = name, base, semantic, placement, rooms
        self.slots = dict(base.slots) if base is not None else {}
        self.max_triangles = base.max_triangles if base is not None else 0
        self.models = models

    def __repr__(self) -> str:
        return f"<CatalogCategory {self.name}: {len(self.models)} models>"

    def model(self, params: dict) -> AssetFurniture:
        """The catalog model that catalog ``params`` name (UserError when this category has none)."""
        try:
            return self.models[params["asset"]]
        except KeyError:
            raise UserError(f"{self.name}: no catalog model {params.get('asset')!r} in the library") from None

    def _pick(self, params: dict) -> FurnitureType:
        if is_catalog(params):
            return self.model(params)
        if self.base is None:
            raise UserError(f"{self.name}: exists only in the catalog, got procedural params")
        return self.base

    def sample_params(self, rng: np.random.Generator, *, room_type: str) -> dict:
        """Procedural params (the catalog draws are the picker's)."""
        return self._pick({}).sample_params(rng, room_type=room_type)

    def build(self, params: dict) -> list[Part]:
        return self._pick(params).build(params)

    def footprint(self, params: dict) -> tuple[float, float, float]:
        return self._pick(params).footprint(params)

    def placement_for(self, params: dict) -> str:
        t = self._pick(params)
        return t.placement_for(params) if hasattr(t, "placement_for") else t.placement

    def surfaces(self, params: dict) -> list[Surface]:
        return self._pick(params).surfaces(params)

    def light(self, params: dict) -> dict | None:
        return self._pick(params).light(params)

    def chair_slots(self, params: dict, *, offset: float = 0.3) -> list[tuple[float, float, float]]:
        return self._pick(params).chair_slots(params, offset=offset)

    def hull(self, params: dict) -> np.ndarray:
        """(K, 2) local footprint hull of a catalog piece, metres."""
        return self.model(params).hull(params)

    def record(self, params: dict) -> dict:
        """The spec-record fields of a catalog piece: ``asset``, ``asset_sha256``, ``scale``."""
        m = self.model(params)
        s = float(params["scale"])
        return {"asset": m.id, "asset_sha256": m.sha256, "scale": [s, s, s]}


class Catalog:
    """The mapped furniture models of a library, by Lenscope category, and the scene registry."""

    def __init__(self, library, registry: dict, share: float):
        self.library, self.share = library, float(share)
        by_category: dict[str, dict[str, AssetFurniture]] = {}
        for e in library.furniture():
            cat = lenscope_category(e)
            if cat is None or e.size_m is None or (cat not in registry and cat not in CATALOG_ONLY):
                continue
            base = registry.get(cat)
            spec = CATALOG_ONLY.get(cat)
            semantic = base.semantic if base is not None else spec.semantic
            placement = model_placement(cat, base.placement if base is not None else spec.placement, e)
            rooms = tuple(base.rooms) if base is not None else (
                spec.rooms or MODEL_ROOMS.get(e.id) or CATALOG_ROOMS.get(e.category.lower(), ()))
            if rooms:
                by_category.setdefault(cat, {})[e.id] = AssetFurniture(library, e, cat, semantic, placement, rooms)
        self.by_category = {c: dict(sorted(m.items())) for c, m in sorted(by_category.items())}
        self.registry = self._scene_registry(registry)

    def _scene_registry(self, registry: dict) -> dict:
        out = dict(registry)
        for cat, models in self.by_category.items():
            base = registry.get(cat)
            if base is None and self.share <= 0.0:
                continue  # catalog-only categories appear only when the catalog is drawn from
            spec = CATALOG_ONLY.get(cat)
            rooms = tuple(base.rooms) if base is not None else tuple(
                sorted({r for m in models.values() for r in m.rooms}))
            out[cat] = CatalogCategory(cat, base, base.semantic if base is not None else spec.semantic,
                                       base.placement if base is not None else spec.placement, rooms, models)
        return {k: out[k] for k in sorted(out)}

    def models_for(self, category: str, room_type: str) -> list[AssetFurniture]:
        """Models of ``category`` that belong in a room of ``room_type``, sorted by id."""
        return [m for m in self.by_category.get(category, {}).values() if room_type in m.rooms]

    def model(self, asset_id: str) -> AssetFurniture:
        """The mapped model called ``asset_id`` (UserError when the library has no such mapped model)."""
        for models in self.by_category.values():
            if asset_id in models:
                return models[asset_id]
        raise UserError(f"{self.library.root}: no catalog furniture model {asset_id!r}")

    def picker(self, rng: np.random.Generator) -> "AssetPicker":
        """The catalog draws of one room, from ``rng`` (its own stream)."""
        return AssetPicker(self, rng)


class AssetPicker:
    """Decides, piece by piece, whether a room's piece comes from the catalog, and which model."""

    def __init__(self, catalog: Catalog, rng: np.random.Generator):
        self.catalog, self.rng = catalog, rng

    def pick(self, category: str, room: Room) -> tuple[dict, tuple[float, float, float]] | None:
        """Catalog params and size for a piece of ``category`` in ``room``, or None for a procedural
        piece: catalog-only categories always draw a model, the others with probability ``share``."""
        room_type = room.type
        models = self.catalog.models_for(category, room_type)
        if not models:
            return None
        if category not in CATALOG_ONLY and float(self.rng.uniform()) >= self.catalog.share:
            return None
        model = models[int(self.rng.integers(len(models)))]
        params = model.sample_params(self.rng, room_type=room_type, max_height=_max_height(model, room))
        if params is None:
            return None
        return params, catalog_size(params)


def _max_height(model: AssetFurniture, room: Room) -> float:
    """Tallest a model may be in ``room``: under the ceiling with the furnisher's margins (metres)."""
    if model.placement == "wall_hung":
        return room.height - 0.05 - model.elevation
    return room.height - 0.05


# ------------------------------------------------------------------------------------------------
# materials
# ------------------------------------------------------------------------------------------------
def asset_materials(objects: list[SceneObject], catalog: Catalog,
                    first_id: int) -> tuple[list[dict], list[dict]]:
    """Spec materials (family ``asset``) of the catalog objects, ids from ``first_id`` on, one per
    model material group (shared by every piece of that model); fills each catalog object's
    ``materials`` (slot ``g000``... -> id) in place. Returns (materials, provenance records of the
    files used: ``{"asset", "licence", "source", "sha256"}``)."""
    materials: list[dict] = []
    ids: dict[tuple[str, int], int] = {}
    provenance: dict[str, dict] = {}
    for ob in objects:
        if not is_catalog(ob.params):
            continue
        model = catalog.model(ob.params["asset"])
        files = {f.path: f for f in model.entry.files}
        mesh_rec = mesh_file(model.entry)
        provenance[mesh_rec.path] = _provenance(model.entry, mesh_rec)
        slots = {}
        for i, g in enumerate(model.mesh.groups):
            key = (model.id, i)
            if key not in ids:
                texture = None
                if g.texture is not None:
                    rel = f"furniture/{model.id}/{g.texture.name}"
                    if rel not in files:
                        raise IntegrityError(f"asset {model.id}: texture {rel} is not in the ledger")
                    texture = {"kind": "asset_image", "asset": model.id, "path": rel, "sha256": files[rel].sha256}
                    provenance[rel] = _provenance(model.entry, files[rel])
                ids[key] = first_id + len(materials)
                materials.append({"id": ids[key], "family": "asset", "texture": texture,
                                  "params": {"base_color": srgb_to_linear(g.diffuse), "opacity": float(g.opacity),
                                             "roughness": 0.5}})
            slots[f"g{i:03d}"] = ids[key]
        ob.materials = slots
    return materials, [provenance[k] for k in sorted(provenance)]


def _provenance(entry, file) -> dict:
    return {"asset": file.path, "licence": entry.licence, "source": entry.source, "sha256": file.sha256}


def catalog_semantic(category: str, registry: dict) -> str:
    """The semantic class of a category, procedural or catalog-only."""
    if category in registry:
        return registry[category].semantic or "otherfurniture"
    if category in CATALOG_ONLY:
        return CATALOG_ONLY[category].semantic
    return "otherfurniture"


def world_hull(hull: np.ndarray, center_xy, yaw_deg: float) -> np.ndarray:
    """(K, 2) local hull points -> world XY (rotation by ``yaw_deg`` about +Z, then translation)."""
    th = math.radians(yaw_deg)
    c, s = math.cos(th), math.sin(th)
    x, y = hull[:, 0], hull[:, 1]
    return np.stack([center_xy[0] + c * x - s * y, center_xy[1] + s * x + c * y], axis=1)


__all__ = ["ASSET_STREAM", "AssetFurniture", "AssetPicker", "Catalog", "CatalogCategory", "CatalogSurface",
           "asset_materials", "catalog_semantic", "catalog_size", "is_catalog", "lenscope_category",
           "library_record", "load_verified_mesh", "resolve_library", "world_hull"]
