"""Lenscope shards."""
