"""Lenscope: a data engine for mixed-camera 3D reconstruction.

The subpackages live under one namespace: ``lenscope.camera_models``, ``lenscope.generator``,
``lenscope.shards``, ``lenscope.train`` and ``lenscope.blender_addon``. This root package holds only
what every part shares: the version, user-facing errors, atomic file writes and hashes, the colour
conversions (``lenscope.colour``) and the ``lenscope`` command line.
"""

__version__ = "0.1.0"
