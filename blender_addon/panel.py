"""The sidebar panel: 3D Viewport > N panel > Lenscope."""

from __future__ import annotations

import bpy


class LENSCOPE_PT_main(bpy.types.Panel):
    """Generate, pose, render and shard a seeded scene."""

    bl_label = "Lenscope"
    bl_idname = "LENSCOPE_PT_main"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Lenscope"

    def draw(self, context: bpy.types.Context) -> None:
        s = context.scene.lenscope
        layout = self.layout
        row = layout.row(align=True)
        row.prop(s, "seed")
        row.operator("lenscope.reroll", text="", icon="FILE_REFRESH")
        layout.prop(s, "density")
        layout.prop(s, "rooms")
        layout.prop(s, "generation")
        layout.prop(s, "use_textures")
        row = layout.row()
        row.enabled = s.use_textures
        row.prop(s, "texture_library")
        layout.operator("lenscope.generate", icon="HOME")
        layout.separator()
        layout.operator("lenscope.place_poses", icon="EMPTY_AXIS")
        layout.operator("lenscope.look_through", icon="CAMERA_DATA")
        layout.prop(s, "preset")
        if s.render_progress > 0.0 and s.render_progress < 1.0:
            layout.prop(s, "render_progress", text="Rendering", slider=True)
        layout.operator("lenscope.render_poses", icon="RENDER_STILL")
        layout.operator("lenscope.write_shard", icon="PACKAGE")
        layout.prop(s, "show_covisibility")
        if s.scene_dir:
            layout.label(text=f"Scene: {s.scene_dir}", icon="FILE_FOLDER")
        if s.shard_path:
            layout.label(text=f"Shard: {s.shard_path}", icon="PACKAGE")
        if s.status:
            layout.label(text=s.status, icon="INFO")


CLASSES = [LENSCOPE_PT_main]
