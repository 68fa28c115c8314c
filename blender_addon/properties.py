"""The per-scene settings behind the panel (``scene.lenscope``)."""

from __future__ import annotations

import bpy


class LenscopeSettings(bpy.types.PropertyGroup):
    """What the Lenscope panel edits; stored in the .blend with the scene."""

    seed: bpy.props.IntProperty(name="Seed", default=0, min=0, description="Scene seed (a non-negative integer)")
    density: bpy.props.EnumProperty(name="Density", default="dense", items=[
        ("sparse", "Sparse", "Few pieces per room, like the paper's first generation"),
        ("dense", "Dense", "Furnished rooms, the second generation")])
    rooms: bpy.props.IntProperty(name="Rooms", default=0, min=0, max=6,
                                 description="Number of rooms (0: drawn from the seed)")
    preset: bpy.props.EnumProperty(name="Preset", default="preview", items=[
        ("test", "Test", "64x32 at 4 samples"),
        ("preview", "Preview", "768x384 at 16 samples, denoised"),
        ("final", "Final", "3072x1536, adaptive sampling to 16 samples + OpenImageDenoise"),
        ("final-plain", "Final (plain)", "3072x1536 at 128 samples, no denoiser"),
        ("gen1", "Gen1", "2160x1080, adaptive sampling to 8 samples + OpenImageDenoise"),
        ("gen1-plain", "Gen1 (plain)", "2160x1080 at 64 samples, no denoiser")])
    generation: bpy.props.EnumProperty(name="Generation", default="2", items=[
        ("2", "Panoramas", "Second generation: one panorama per pose"),
        ("1", "Render packs", "First generation: per pose the panorama, five pinhole and two fisheye views")])
    use_textures: bpy.props.BoolProperty(name="Textures", default=True,
                                         description="CC0 photo textures on texturable materials: the texture "
                                                     "folder's sets, else the asset library's catalog textures "
                                                     "(off: procedural materials only)")
    texture_library: bpy.props.StringProperty(name="Texture folder", subtype="DIR_PATH", default="",
                                              description="CC0 texture library (overrides the preferences; "
                                                          "empty: the asset library's catalog textures)")
    show_covisibility: bpy.props.BoolProperty(name="Covisibility overlay", default=True,
                                              description="Draw lines between poses with c >= 0.40")
    scene_dir: bpy.props.StringProperty(name="Scene folder", subtype="DIR_PATH", default="",
                                        description="Folder of the generated scene (set by Generate)")
    shard_path: bpy.props.StringProperty(name="Shard", subtype="FILE_PATH", default="",
                                         description="The scene's shard (set by Write shard)")
    render_progress: bpy.props.FloatProperty(name="Render progress", default=0.0, min=0.0, max=1.0,
                                             subtype="FACTOR")
    status: bpy.props.StringProperty(name="Status", default="")


def register() -> None:
    bpy.utils.register_class(LenscopeSettings)
    bpy.types.Scene.lenscope = bpy.props.PointerProperty(type=LenscopeSettings)


def unregister() -> None:
    if hasattr(bpy.types.Scene, "lenscope"):
        del bpy.types.Scene.lenscope
    if LenscopeSettings.is_registered:
        bpy.utils.unregister_class(LenscopeSettings)
