"""Read access to a fetched asset library: entries, converted meshes, HDRIs.

```python
from lenscope.generator.assets import AssetLibrary, default_library
lib = default_library()                  # None when no library is installed
lib = AssetLibrary.open("/data/assets")  # UserError when there is none
chairs = lib.furniture("Living room")    # list[AssetEntry], sorted by id
mesh = lib.load_mesh(chairs[0].id)       # AssetMesh in the furniture frame, metres
```
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lenscope.errors import IntegrityError, UserError

from .convert import MESH_FILE
from .fetch import default_dir
from .ledger import LEDGER_FILE, ledger_files, read_ledger, verify_files


@dataclass(frozen=True)
class AssetFile:
    """One file of an asset."""

    path: str  #: relative to the library folder (POSIX separators)
    sha256: str  #: hex sha256 of its bytes
    bytes: int  #: its size


@dataclass(frozen=True)
class AssetEntry:
    """One ledger entry."""

    id: str  #: unique in the library (``armchair``, ``hdri_courtyard``)
    kind: str  #: ``furniture`` or ``hdri``
    name: str  #: display name (the catalog's for furniture, the file stem for HDRIs)
    title: str  #: the work's title on its source site
    creator: str  #: its author
    licence: str  #: SPDX id, always ``CC0-1.0``
    source: str  #: the work's page (Blend Swap) or ``Poly Haven via Blender``
    category: str  #: the catalog's category (``Kitchen``, ``Bedroom``...), ``world`` for HDRIs
    size_m: tuple[float, float, float] | None  #: catalog width (x), depth (y), height (z), metres; None for HDRIs
    files: tuple[AssetFile, ...]  #: every file of the asset
    record: dict = field(compare=False, repr=False)  #: the full ledger entry (elevation_m, light_sources_m...)

    @classmethod
    def from_dict(cls, d: dict) -> "AssetEntry":
        return cls(id=d["id"], kind=d["kind"], name=d.get("name", d["id"]), title=d.get("title", ""),
                   creator=d.get("creator", ""), licence=d["licence"], source=d.get("source", ""),
                   category=d.get("category", ""),
                   size_m=None if d.get("size_m") is None else tuple(float(v) for v in d["size_m"]),
                   files=tuple(AssetFile(f["path"], f["sha256"], int(f["bytes"])) for f in d["files"]),
                   record=d)


@dataclass(frozen=True, eq=False)
class MaterialGroup:
    """The triangles of one material of a converted model (furniture frame, metres)."""

    name: str  #: MTL material name
    vertices: np.ndarray  #: (V, 3) float32
    faces: np.ndarray  #: (F, 3) int32, indices into ``vertices``
    uvs: np.ndarray | None  #: (V, 2) float32 texture coordinates, None when the OBJ has none
    diffuse: tuple[float, float, float]  #: MTL ``Kd``, [0, 1]
    texture: Path | None  #: absolute path of the ``map_Kd`` image, None if none
    texture_mean: tuple[float, float, float] | None  #: mean RGB of that image, [0, 1]
    opacity: float  #: MTL ``d``; below 1 marks glass and other transparent materials

    @property
    def transparent(self) -> bool:
        """True for see-through materials (opacity below 1)."""
        return self.opacity < 1.0

    @property
    def colour(self) -> tuple[float, float, float]:
        """A representative RGB: the texture's mean where there is a texture, else ``Kd``."""
        return self.texture_mean if self.texture_mean is not None else self.diffuse


@dataclass(frozen=True, eq=False)
class AssetMesh:
    """A converted furniture model: origin at the footprint centre on the floor, +Y front, +Z up, metres."""

    id: str  #: the asset id
    groups: tuple[MaterialGroup, ...]  #: one per material, sorted by name
    footprint: np.ndarray  #: (K, 2) float32 convex hull of the vertices in XY, counter-clockwise
    bounds: np.ndarray  #: (2, 3) float32 min and max corner

    @property
    def vertices(self) -> np.ndarray:
        """(V, 3) float32: every group's vertices, concatenated in group order."""
        return np.concatenate([g.vertices for g in self.groups])

    @property
    def faces(self) -> np.ndarray:
        """(F, 3) int32 faces into :attr:`vertices`."""
        starts = np.cumsum([0] + [len(g.vertices) for g in self.groups[:-1]])
        return np.concatenate([g.faces + np.int32(s) for g, s in zip(self.groups, starts)]).astype(np.int32)

    @property
    def face_group(self) -> np.ndarray:
        """(F,) int32: the group index of each face of :attr:`faces`."""
        return np.concatenate([np.full(len(g.faces), i, dtype=np.int32) for i, g in enumerate(self.groups)])


class AssetLibrary:
    """A library folder written by ``lenscope assets fetch``."""

    def __init__(self, root: Path, entries: list[AssetEntry]):
        self.root = root
        self.entries = tuple(sorted(entries, key=lambda e: (e.kind, e.id)))
        self._by_id = {e.id: e for e in self.entries}

    @classmethod
    def open(cls, root: str | os.PathLike) -> "AssetLibrary":
        """Open the library in ``root`` (UserError when it has no ledger; files are not hashed:
        :meth:`verify` does that)."""
        root = Path(root)
        ledger = read_ledger(root)
        return cls(root, [AssetEntry.from_dict(a) for a in ledger.get("assets", [])])

    def __len__(self) -> int:
        return len(self.entries)

    def entry(self, asset_id: str) -> AssetEntry:
        """The entry called ``asset_id`` (UserError when unknown)."""
        try:
            return self._by_id[asset_id]
        except KeyError:
            raise UserError(f"{self.root}: no asset {asset_id!r}") from None

    def furniture(self, category: str | None = None) -> list[AssetEntry]:
        """Furniture entries, sorted by id; only those of ``category`` (the catalog's, case-insensitive)
        when given."""
        return [e for e in self.entries if e.kind == "furniture"
                and (category is None or e.category.lower() == category.lower())]

    def categories(self) -> list[str]:
        """The furniture categories present, sorted."""
        return sorted({e.category for e in self.furniture()})

    def hdris(self) -> list[AssetEntry]:
        """HDRI entries, sorted by id."""
        return [e for e in self.entries if e.kind == "hdri"]

    def path(self, file: AssetFile | str) -> Path:
        """Absolute path of one of the library's files."""
        return self.root / (file.path if isinstance(file, AssetFile) else file)

    def hdri_path(self, asset_id: str) -> Path:
        """The .exr of an HDRI entry."""
        e = self.entry(asset_id)
        return self.path(next(f for f in e.files if f.path.endswith(".exr")))

    def load_mesh(self, asset_id: str) -> AssetMesh:
        """Read a furniture model's ``mesh.npz`` (UserError for an unknown id or a non-furniture
        entry, IntegrityError for a missing or unreadable file)."""
        e = self.entry(asset_id)
        if e.kind != "furniture":
            raise UserError(f"{asset_id}: a {e.kind}, not furniture")
        folder = self.root / "furniture" / asset_id
        path = folder / MESH_FILE
        if not path.is_file():
            raise IntegrityError(f"{path}: missing (run `lenscope assets fetch --dir {self.root}`)")
        try:
            with np.load(path, allow_pickle=False) as z:
                materials = json.loads(z["materials"].item())
                groups = tuple(
                    MaterialGroup(
                        name=m["name"], vertices=z[f"g{i:03d}_vertices"], faces=z[f"g{i:03d}_faces"],
                        uvs=z[f"g{i:03d}_uvs"] if f"g{i:03d}_uvs" in z.files else None,
                        diffuse=tuple(m["diffuse"]),
                        texture=None if m["texture"] is None else folder / m["texture"],
                        texture_mean=None if m["texture_mean"] is None else tuple(m["texture_mean"]),
                        opacity=float(m["opacity"]))
                    for i, m in enumerate(materials))
                return AssetMesh(id=asset_id, groups=groups, footprint=z["footprint"], bounds=z["bounds"])
        except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
            raise IntegrityError(f"{path}: unreadable ({exc})") from None

    def verify(self) -> list[tuple[str, str]]:
        """Hash every file the ledger lists: ``[(relative path, "missing" | "sha256 mismatch")]``."""
        return verify_files(self.root, ledger_files(read_ledger(self.root)))


def default_library() -> AssetLibrary | None:
    """The library in ``$LENSCOPE_ASSETS`` (else ``${XDG_CACHE_HOME:-~/.cache}/lenscope/assets``), or None
    when none is installed there."""
    root = default_dir()
    if not (root / LEDGER_FILE).is_file():
        return None
    return AssetLibrary.open(root)
