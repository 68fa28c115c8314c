"""Image files of a scene's texture records and HDRI: where they live, whether their bytes are right.

A texture record names its files relative to a folder: a CC0 texture library (``texture_root``, the
default) or the asset library (records with ``"root": "assets"``, catalog images of kind
``asset_image`` and the environment's HDRI). ``ImageFiles`` resolves those folders (the asset
library: the ``asset_root`` given to the build, else ``lenscope.generator.assets.default_library()``),
checks each file's sha256 once per build against what the spec recorded, and loads it into Blender
packed, so the saved .blend is self-contained. Procedural texture records (``"kind": "procedural"``)
have no files: ``ImageFiles.procedural`` renders their maps
(:mod:`lenscope.generator.procedural_textures`, cached per pattern, params and seed), encodes them
as PNG in memory and packs those bytes (the same bytes per seed, so the .blend stays reproducible).
"""

from __future__ import annotations

import hashlib
import io
import os
from pathlib import Path

import bpy

from lenscope.atomic import sha256_file
from lenscope.errors import UserError

#: ``root`` value of records whose paths are relative to the asset library.
ASSETS = "assets"


class ImageFiles:
    """The folders of one build's image files and the sha256 each file must have."""

    def __init__(self, texture_root: str | os.PathLike | None = None, asset_root: str | os.PathLike | None = None,
                 expected: dict[str, str] | None = None):
        self.texture_root = None if texture_root is None else Path(texture_root)
        self._asset_root = None if asset_root is None else Path(asset_root)
        self.expected = dict(expected or {})  #: relative path -> sha256 (from the spec's records)
        self._checked: dict[Path, str] = {}
        self._procedural: dict[str, dict[str, bpy.types.Image]] = {}

    @classmethod
    def for_spec(cls, spec: dict, texture_root=None, asset_root=None) -> "ImageFiles":
        """The resolver of one spec: expected hashes from its ``provenance`` (texture files by path)."""
        expected = {str(p["asset"]): str(p["sha256"]) for p in spec.get("provenance", [])
                    if p.get("asset") and p.get("sha256")}
        return cls(texture_root, asset_root, expected)

    def asset_root(self) -> Path:
        """The asset library folder (UserError when none is given or installed)."""
        if self._asset_root is None:
            from lenscope.generator.assets import default_library

            lib = default_library()
            if lib is None:
                raise UserError("asset library: none installed (run `lenscope assets fetch` or set $LENSCOPE_ASSETS); "
                                "the scene uses its images")
            self._asset_root = Path(lib.root)
        return self._asset_root

    def path(self, rel: str, root: str | None = None, sha256: str | None = None) -> Path:
        """The checked absolute path of ``rel`` (relative to the asset library when ``root`` is
        ``"assets"``, else to the texture library). UserError naming the file when it is missing or
        its sha256 differs from ``sha256`` (or from the spec's provenance record of ``rel``)."""
        if root == ASSETS:
            base = self.asset_root()
        elif self.texture_root is not None:
            base = self.texture_root
        else:
            raise UserError(f"{rel}: the scene uses a CC0 texture library, but the build got no texture_root")
        path = base / rel
        if path not in self._checked:  # hashed once per build; every record is compared with it
            if not path.is_file():
                raise UserError(f"{path}: image file missing")
            self._checked[path] = sha256_file(path)
        got, want = self._checked[path], sha256 or self.expected.get(rel)
        if want is not None and got != want:
            raise UserError(f"{path}: sha256 {got[:12]}... differs from the scene's record {want[:12]}...")
        return path

    def load(self, rel: str, root: str | None = None, sha256: str | None = None, *,
             colour_space: str = "sRGB") -> bpy.types.Image:
        """Load (once) and pack the checked image ``rel`` with ``colour_space``."""
        path = self.path(rel, root, sha256)
        img = bpy.data.images.load(str(path), check_existing=True)
        if tuple(img.size) == (0, 0):  # Blender renders an unreadable image pink, without an error
            raise UserError(f"{path}: Blender cannot read this image")
        img.colorspace_settings.name = colour_space
        if img.packed_file is None:
            img.pack()
        return img

    def procedural(self, record: dict) -> dict[str, bpy.types.Image]:
        """Packed images ``{"color", "roughness", "normal"}`` of a procedural texture record (made once
        per build and key; colour sRGB, the others Non-Color)."""
        from lenscope.generator.procedural_textures import maps_of, texture_key

        key = texture_key(record)
        if key not in self._procedural:
            maps = maps_of(record)
            tag = hashlib.sha256(key.encode("utf-8")).hexdigest()[:12]
            self._procedural[key] = {
                name: _packed_png(f"lenscope_{record['pattern']}_{tag}_{name}", arr, space)
                for name, arr, space in (("color", maps.color, "sRGB"), ("roughness", maps.roughness, "Non-Color"),
                                         ("normal", maps.normal, "Non-Color"))}
        return self._procedural[key]


def _packed_png(name: str, pixels, colour_space: str) -> bpy.types.Image:
    """A Blender image holding ``pixels`` (uint8, image order: row 0 at the top) packed as PNG bytes."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(pixels).save(buf, format="PNG", compress_level=1)
    data = buf.getvalue()
    h, w = pixels.shape[:2]
    img = bpy.data.images.new(name, w, h)
    img.pack(data=data, data_len=len(data))
    img.source = "FILE"
    img.filepath_raw = f"//textures/{name}.png"  # never written: the bytes live in the .blend
    img.colorspace_settings.name = colour_space
    return img
