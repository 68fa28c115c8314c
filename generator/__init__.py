"""Lenscope generator."""
