"""Image files of a scene's texture records and HDRI: where they live, whether their bytes are right.

A texture record names its files relative to a folder: a CC0 texture library (``texture_root``, the
default) or the asset library (records with ``"root": "assets"``, catalog images of kind
``asset_image`` and the environment's HDRI). ``ImageFiles`` resolves those folders (the asset
library: the ``asset_root`` given to the build, else ``lenscope.generator.assets.default_library()``),
checks each file's sha256 once per build against what the spec recorded, and loads it into Blender
packed, so the saved .blend is self-contained.
"""

from __future__ import annotations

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
