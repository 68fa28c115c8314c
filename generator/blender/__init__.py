"""Lenscope generator/blender."""
