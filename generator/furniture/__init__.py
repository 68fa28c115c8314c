"""Lenscope generator/furniture."""
