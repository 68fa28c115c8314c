"""Lenscope shards: EXR I/O, offline covisibility, the shard writer, reader, verifier and manifest.

Format: docs/shard_format.md. The public names below load their module on first use, so that
``import lenscope.shards`` stays cheap.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "offline_covisibility": "covisibility", "load_scene_mesh": "covisibility", "sphere_directions": "covisibility",
    "view_covisibility": "covisibility",
    "write_shard": "writer", "ShardInfo": "writer", "scene_key": "writer",
    "ShardReader": "reader", "SkippedScene": "reader",
    "open_dataset": "manifest", "Dataset": "manifest", "build_manifest": "manifest",
    "write_manifest": "manifest", "fingerprint": "manifest",
    "verify_shard": "verify", "inspect_shard": "inspect",
    "VERSION": "format",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"lenscope.shards.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'lenscope.shards' has no attribute {name!r}")
