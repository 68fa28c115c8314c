"""An optional CC0 texture library: PBR texture sets in the ambientCG / Poly Haven layout.

Layout of a library folder::

    <root>/inventory.json
    <root>/<Set>/<Set>_Color.jpg        (or .png)   base colour, sRGB
    <root>/<Set>/<Set>_Roughness.jpg                roughness, non-colour
    <root>/<Set>/<Set>_NormalGL.png                 OpenGL-convention normal map, non-colour
    <root>/<Set>/<Set>_Displacement.png             height, non-colour (optional)
    <root>/<Set>/<Set>_Metalness.png                metalness, non-colour (optional)

``inventory.json`` (schema ``lenscope.textures/1``)::

    {"schema": "lenscope.textures/1",
     "sets": {"<Set>": {"families": ["wood_oak", ...], "scale_m": 1.0}},
     "files": [{"path": "<Set>/<Set>_Color.jpg", "licence": "CC0-1.0",
                "source": "https://ambientcg.com/view?id=<Set>", "sha256": "<hex>"}]}

``TextureLibrary.open(root)`` verifies every listed file's sha256 and refuses (UserError naming the
file) any file whose licence is not CC0 or public domain. ``pick(family, rng)`` draws a set for a
material family; ``provenance(texture)`` gives the records a SceneSpec stores for what it used.

``TextureLibrary.from_assets(library)`` makes sets from the photo textures of the asset library's CC0
furniture models (``lenscope.generator.assets``): wood, fabric, stone, metal and mat images, named
by their file and material names, that the models repeat across their surfaces. Their records say
``"root": "assets"`` (paths relative to the asset library); ``scene_textures`` picks the library a
scene draws from.
"""

from __future__ import annotations

import io
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lenscope.atomic import sha256_bytes, sha256_file, write_bytes, write_json
from lenscope.errors import IntegrityError, UserError
from lenscope.generator.materials import FAMILIES, TEXTURABLE

SCHEMA = "lenscope.textures/1"
INVENTORY = "inventory.json"
#: Map suffix (ambientCG naming) -> key in a texture record.
MAP_SUFFIXES: dict[str, str] = {"Color": "color", "Roughness": "roughness", "NormalGL": "normal",
                                "Displacement": "displacement", "Metalness": "metalness"}
#: Licences accepted (compared lower-case, spaces/underscores as hyphens).
ACCEPTED_LICENCES = frozenset({"cc0", "cc0-1.0", "cc0-1", "public-domain", "publicdomain", "pd"})
IMAGE_EXTS = (".jpg", ".jpeg", ".png", ".exr", ".tif", ".tiff")
#: ``root`` of texture records whose paths are relative to the asset library.
ASSET_ROOT = "assets"
#: Words of a catalog image's file name or its material's name -> the families it may texture
#: (the first rule that matches wins; woods are split by lightness below).
CATALOG_WORDS: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...] = (
    (("wood", "oak", "cherry", "beech", "walnut", "venge", "madeira", "legno"), ("parquet", "wood_oak")),
    (("leather",), ("leather",)),
    (("fabric", "cloth", "tecido", "denim", "linen", "cotton", "pillow", "cushion", "couch", "sofa"), ("fabric",)),
    (("marble",), ("marble",)),
    (("tile",), ("tiles",)),
    (("stone", "rock", "concrete"), ("concrete",)),
    (("metal", "steel", "alumin"), ("metal_brushed",)),
    (("carpet", "rug", "tatami"), ("carpet",)),
)
#: Woods darker than this mean CIE L* texture walnut instead of oak.
DARK_WOOD_L = 44.0
#: File names of texture-library images (``Wood_013_COLOR``, ``Metal009_2K_Color``, ``...-diffuse``):
#: made to repeat, even where no model repeats them.
LIBRARY_NAME = re.compile(r"(_col(or|our)?|[-_]diffuse|[-_]albedo)$|^[a-z]+_?\d{3}$", re.IGNORECASE)
#: A model repeats an image when its texture coordinates span more than this many repeats.
REPEAT_SPAN = 1.05
#: Range (metres) of the physical size of one repeat, as measured on the models.
SCALE_RANGE_M = (0.25, 2.0)


def licence_ok(licence: str) -> bool:
    """Whether a licence string names CC0 or the public domain."""
    key = str(licence).strip().lower().replace(" ", "-").replace("_", "-")
    return key in ACCEPTED_LICENCES


@dataclass(frozen=True)
class TextureSet:
    """One PBR texture set: its maps (paths relative to the library root) and the families it suits."""

    name: str  #: set name, e.g. "Wood049"
    families: tuple[str, ...]  #: material families it may replace
    maps: dict[str, str]  #: map key (color, roughness, normal, ...) -> relative path
    scale_m: float = 1.0  #: physical size in metres that one texture repeat covers


@dataclass
class TextureLibrary:
    """A verified CC0 texture library (open it with :meth:`open` or :meth:`from_assets`)."""

    root: Path
    sets: dict[str, TextureSet]
    files: dict[str, dict] = field(default_factory=dict)  #: relative path -> inventory record
    origin: str | None = None  #: ``"assets"`` for the asset library's images (records say ``"root"``)

    @classmethod
    def open(cls, root: str | os.PathLike) -> "TextureLibrary":
        """Read and verify ``root/inventory.json``: sha256 of every file, CC0/public-domain licences only."""
        root = Path(root)
        inv_path = root / INVENTORY
        if not inv_path.is_file():
            raise UserError(f"{inv_path}: texture library inventory not found")
        try:
            inv = json.loads(inv_path.read_text("utf-8"))
        except (OSError, ValueError) as exc:
            raise UserError(f"{inv_path}: not a readable JSON inventory ({exc})") from None
        if not isinstance(inv, dict) or inv.get("schema") != SCHEMA:
            raise UserError(f"{inv_path}: schema must be {SCHEMA!r}")
        files: dict[str, dict] = {}
        for rec in inv.get("files", []):
            rel = str(rec.get("path", ""))
            for key in ("licence", "source", "sha256"):
                if not rec.get(key):
                    raise UserError(f"{inv_path}: file {rel!r} lacks {key!r}")
            if not licence_ok(rec["licence"]):
                raise UserError(f"{root / rel}: licence {rec['licence']!r} is not CC0 or public domain; refused")
            path = root / rel
            if ".." in Path(rel).parts or Path(rel).is_absolute():
                raise UserError(f"{inv_path}: file path {rel!r} must be relative inside the library")
            if not path.is_file():
                raise IntegrityError(f"{path}: listed in the texture inventory but missing")
            if sha256_file(path) != rec["sha256"]:
                raise IntegrityError(f"{path}: sha256 does not match the texture inventory")
            files[rel] = {"path": rel, "licence": rec["licence"], "source": rec["source"], "sha256": rec["sha256"]}
        sets: dict[str, TextureSet] = {}
        for name in sorted(inv.get("sets", {})):
            meta = inv["sets"][name]
            fams = tuple(sorted(meta.get("families", [])))
            for fam in fams:
                if fam not in FAMILIES:
                    raise UserError(f"{inv_path}: set {name!r} names unknown material family {fam!r}")
            maps = {}
            for rel in sorted(files):
                p = Path(rel)
                if p.parts[0] != name or p.suffix.lower() not in IMAGE_EXTS:
                    continue
                stem = p.stem
                for suffix, key in MAP_SUFFIXES.items():
                    if stem == f"{name}_{suffix}":
                        maps[key] = rel
            if "color" not in maps:
                raise UserError(f"{inv_path}: set {name!r} has no verified {name}_Color map")
            sets[name] = TextureSet(name=name, families=fams, maps=maps, scale_m=float(meta.get("scale_m", 1.0)))
        return cls(root=root, sets=sets, files=files)

    @classmethod
    def from_assets(cls, library) -> "TextureLibrary | None":
        """Texture sets from the photo textures of an asset library's CC0 furniture models.

        ``library`` is a :class:`lenscope.generator.assets.AssetLibrary`. An image becomes a set
        (named ``<ledger id>/<file stem>``) when its file name or its material's name says what it is
        (``CATALOG_WORDS``) and it is made to repeat (a model repeats it, or its file name is a
        texture library's). Its ``scale_m`` is its size on the models: metres per repeat, the median
        over the material groups that use it, in ``SCALE_RANGE_M`` (1 m where no group has UVs). The
        same bytes in several models make one set, owned by the first entry in id order. Each image's
        sha256 is checked against the ledger (IntegrityError naming it); provenance records carry the
        ledger id and the creator. None when no image qualifies.
        """
        found: dict[str, dict] = {}  # sha256 -> the image's path, owner and per-group observations
        for entry in library.furniture():
            if not licence_ok(entry.licence):
                continue
            shas = {f.path: f.sha256 for f in entry.files}
            images = {rel: sha for rel, sha in shas.items() if Path(rel).suffix.lower() in IMAGE_EXTS}
            if not images:
                continue
            for group in library.load_mesh(entry.id).groups:
                if group.texture is None:
                    continue
                rel = f"furniture/{entry.id}/{group.texture.name}"
                if rel not in images:
                    continue
                rec = found.setdefault(images[rel], {"path": rel, "entry": entry, "words": set(), "groups": []})
                rec["words"].update({group.texture.stem.lower(), group.name.lower()})
                rec["groups"].append(group)
        sets: dict[str, TextureSet] = {}
        files: dict[str, dict] = {}
        for sha in sorted(found, key=lambda k: found[k]["path"]):
            rec = found[sha]
            families = _catalog_families(rec["words"])
            repeats = LIBRARY_NAME.search(Path(rec["path"]).stem) is not None or any(
                _uv_span(g) > REPEAT_SPAN for g in rec["groups"])
            if not families or not repeats:
                continue
            path = library.path(rec["path"])
            if not path.is_file() or sha256_file(path) != sha:
                raise IntegrityError(f"{path}: missing or its sha256 does not match the asset ledger")
            if "wood_oak" in families and _mean_lightness(path) < DARK_WOOD_L:
                families = ("parquet", "wood_walnut")
            e = rec["entry"]
            name = f"{e.id}/{Path(rec['path']).stem}"
            sets[name] = TextureSet(name=name, families=tuple(sorted(families)), maps={"color": rec["path"]},
                                    scale_m=_repeat_size_m(rec["groups"]))
            files[rec["path"]] = {"path": rec["path"], "licence": e.licence, "source": e.source, "sha256": sha,
                                  "ledger_id": e.id, "creator": e.creator}
        if not sets:
            return None
        return cls(root=Path(library.root), sets=dict(sorted(sets.items())), files=files, origin=ASSET_ROOT)

    def candidates(self, family: str) -> list[str]:
        """Names of the sets that suit ``family`` (sorted)."""
        return [n for n, s in self.sets.items() if family in s.families and family in TEXTURABLE]

    def pick(self, family: str, rng: np.random.Generator) -> dict | None:
        """Draw a texture set for ``family``: a JSON-safe record for a spec material's ``texture``, or None.

        No rng draw happens when no set suits the family.
        """
        names = self.candidates(family)
        if not names:
            return None
        s = self.sets[names[int(rng.integers(len(names)))]]
        record = {"kind": "photo", "set": s.name, "maps": dict(sorted(s.maps.items())), "scale_m": round(s.scale_m, 6),
                  "rotation_deg": round(float(rng.choice([0.0, 90.0])), 1)}
        if self.origin is not None:
            record["root"] = self.origin
        return record

    def provenance(self, texture: dict) -> list[dict]:
        """Provenance records ``{"asset", "licence", "source", "sha256"}`` of the files a texture uses
        (``asset`` is the file's path; catalog images add ``ledger_id`` and ``creator``)."""
        out = []
        for rel in sorted(texture["maps"].values()):
            rec = self.files[rel]
            out.append({"asset": rel, **{k: rec[k] for k in ("licence", "source", "sha256", "ledger_id", "creator")
                                         if k in rec}})
        return out


def scene_textures(texture_root: str | os.PathLike | None = None, library=None) -> TextureLibrary | None:
    """The texture library a scene draws from: the CC0 folder ``texture_root`` when given
    (:meth:`TextureLibrary.open`), else the photo textures of the asset ``library``
    (:meth:`TextureLibrary.from_assets`), else None."""
    if texture_root:
        return TextureLibrary.open(texture_root)
    if library is not None:
        return TextureLibrary.from_assets(library)
    return None


# ----------------------------------------------------------------------------------------------
# catalog images: what they show, how large one repeat is
# ----------------------------------------------------------------------------------------------
def _catalog_families(words: set[str]) -> tuple[str, ...]:
    """Families of the first CATALOG_WORDS rule that a word (file stem, material name) contains."""
    for keys, families in CATALOG_WORDS:
        if any(k in w for w in words for k in keys):
            return families
    return ()


def _uv_span(group) -> float:
    """The larger side of a material group's texture-coordinate bounding box (0 without UVs)."""
    if group.uvs is None or len(group.uvs) == 0:
        return 0.0
    return float((group.uvs.max(axis=0) - group.uvs.min(axis=0)).max())


def _repeat_size_m(groups) -> float:
    """Metres that one texture repeat covers on the models: per group sqrt(triangle area in metres^2
    / area in UV), median over the groups with UVs, clipped to SCALE_RANGE_M; 1 m without UVs."""
    sizes = []
    for g in groups:
        if g.uvs is None:
            continue
        v = g.vertices.astype(np.float64)[g.faces]
        t = g.uvs.astype(np.float64)[g.faces]
        area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
        uv_area = 0.5 * np.abs(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]))
        if uv_area.sum() > 1e-9:
            sizes.append(float(np.sqrt(area.sum() / uv_area.sum())))
    if not sizes:
        return 1.0
    return round(float(np.clip(np.median(sizes), *SCALE_RANGE_M)), 2)


def _mean_lightness(path: Path) -> float:
    """CIE L* of an sRGB image's mean linear colour."""
    from PIL import Image

    with Image.open(path) as im:
        rgb = np.asarray(im.convert("RGB"), dtype=np.float64) / 255.0
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4).reshape(-1, 3).mean(axis=0)
    y = float(lin @ np.array([0.2126, 0.7152, 0.0722]))
    return 116.0 * y ** (1.0 / 3.0) - 16.0 if y > 0.008856 else 903.3 * y


# ----------------------------------------------------------------------------------------------
# a tiny self-made library for tests
# ----------------------------------------------------------------------------------------------
def _png_bytes(img: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def _u8(x: np.ndarray) -> np.ndarray:
    return np.clip(np.round(x * 255.0), 0, 255).astype(np.uint8)


def _normal_from_height(h: np.ndarray, strength: float = 2.0) -> np.ndarray:
    gy, gx = np.gradient(h)
    n = np.stack([-gx * strength, gy * strength, np.ones_like(h)], axis=-1)  # OpenGL: +y up
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return n * 0.5 + 0.5


def make_test_library(root: str | os.PathLike, size: int = 64, seed: int = 0) -> Path:
    """Write a tiny CC0 library of two 64x64 PBR sets (wood planks, square tiles) with its inventory.

    The images are generated here (numpy + Pillow), so the licence is CC0 by construction.
    """
    root = Path(root)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7243]))
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64) / size
    sets = {}
    # wood: stretched rings with noise
    noise = rng.normal(0.0, 1.0, (size, size)).cumsum(axis=1) / np.sqrt(size)
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * (8 * yy + 0.6 * noise))
    wood_h = rings
    wood_c = np.stack([0.45 + 0.2 * rings, 0.28 + 0.12 * rings, 0.14 + 0.06 * rings], -1)
    sets["LenscopeTestWood001"] = ({"families": ["parquet", "wood_oak", "wood_painted", "wood_walnut"], "scale_m": 1.0},
                                   wood_c, 0.4 + 0.3 * (1 - rings), wood_h)
    # tiles: a 4x4 grid with grout lines
    g = ((np.mod(xx * 4, 1.0) < 0.06) | (np.mod(yy * 4, 1.0) < 0.06)).astype(np.float64)
    shade = 0.85 + 0.1 * rng.uniform(size=(4, 4))[np.minimum((yy * 4).astype(int), 3), np.minimum((xx * 4).astype(int), 3)]
    tile_c = np.stack([shade, shade, shade * 0.97], -1) * (1 - g[..., None]) + 0.45 * g[..., None]
    sets["LenscopeTestTiles001"] = ({"families": ["concrete", "marble", "tiles"], "scale_m": 0.8},
                                    tile_c, 0.15 + 0.7 * g, 1.0 - g)
    files = []
    for name, (meta, color, rough, height) in sets.items():
        maps = {"Color": np.clip(color, 0, 1), "Roughness": rough, "NormalGL": _normal_from_height(height),
                "Displacement": height}
        for suffix, arr in maps.items():
            rel = f"{name}/{name}_{suffix}.png"
            data = _png_bytes(_u8(arr))
            write_bytes(root / rel, data)
            files.append({"path": rel, "licence": "CC0-1.0", "sha256": sha256_bytes(data),
                          "source": "generated by lenscope.generator.textures.make_test_library"})
    write_json(root / INVENTORY, {"schema": SCHEMA, "sets": {n: m for n, (m, *_r) in sets.items()},
                                  "files": sorted(files, key=lambda r: r["path"])})
    return root
