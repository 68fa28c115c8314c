"""Lenscope: a data engine for mixed-camera 3D reconstruction.

The subpackages live under one namespace: ``lenscope.camera_models``, ``lenscope.generator``,
``lenscope.shards``, ``lenscope.train`` and ``lenscope.blender_addon``. This root package holds only
what every part shares: the version, user-facing errors and atomic file writes.
"""

__version__ = "0.1.0"
