"""Lenscope train."""
