"""Lenscope blender_addon."""
