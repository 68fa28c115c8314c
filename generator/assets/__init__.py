"""The CC0 asset library: real furniture models (Sweet Home 3D's Blend Swap CC-0 catalog, from
Debian's ``sweethome3d-furniture`` package), Blender's CC0 studio-light HDRIs and the CC0 HDRIs of the
npm package ``@pmndrs/assets``, fetched, licence-checked, converted to numpy meshes in the furniture
frame and ledgered with sha256 (docs/assets.md).

Pure Python (numpy, trimesh, PIL); never imports bpy.
"""

from .library import AssetEntry, AssetFile, AssetLibrary, AssetMesh, MaterialGroup, default_library

__all__ = ["AssetEntry", "AssetFile", "AssetLibrary", "AssetMesh", "MaterialGroup", "default_library"]
