"""Add-on preferences: output folder, render device and texture library path."""

from __future__ import annotations

import bpy

from lenscope.generator.presets import DEVICES

ADDON_ID = __package__ or "lenscope"


class LENSCOPE_AP_preferences(bpy.types.AddonPreferences):
    """Lenscope's preferences (Edit > Preferences > Add-ons > Lenscope)."""

    bl_idname = ADDON_ID

    output_dir: bpy.props.StringProperty(name="Output folder", subtype="DIR_PATH", default="//lenscope_out",
                                         description="Where scenes, renders and shards are written")
    device: bpy.props.EnumProperty(name="Render device", default="auto",
                                   items=[(d, d, f"Render with {d}") for d in DEVICES])
    texture_library: bpy.props.StringProperty(name="CC0 texture library", subtype="DIR_PATH", default="",
                                              description="Folder of CC0 PBR texture sets with inventory.json")

    def draw(self, context: bpy.types.Context) -> None:
        col = self.layout.column()
        col.prop(self, "output_dir")
        col.prop(self, "device")
        col.prop(self, "texture_library")


def get(context: bpy.types.Context) -> LENSCOPE_AP_preferences | None:
    """The add-on preferences, or None when the add-on runs unregistered as a module (tests)."""
    addon = context.preferences.addons.get(ADDON_ID)
    return addon.preferences if addon else None


CLASSES = [LENSCOPE_AP_preferences]
