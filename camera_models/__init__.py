"""Lenscope camera models: seven central camera models, rotation helpers and the camera manifold.

Every model takes numpy or torch (CPU/CUDA, float32/float64) and returns the same type.
Conventions: docs/conventions.md; formulas and accuracy: docs/camera_models.md.
"""

from . import manifold, rotations
from .base import CameraModel, camera_from_dict
from .equirectangular import Equirectangular
from .eucm import EUCM
from .fisheye624 import Fisheye624
from .manifold import (
    CameraDraw,
    ManifoldConfig,
    camera_rotation,
    is_invertible,
    repair_step,
    sample_camera,
    with_resolution,
)
from .mei import Mei
from .opencv import OpenCV
from .pinhole import Pinhole
from .spherical_crop import SphericalCrop

MODELS = (Pinhole, OpenCV, Fisheye624, EUCM, Mei, SphericalCrop, Equirectangular)

__all__ = [
    "CameraModel",
    "camera_from_dict",
    "Pinhole",
    "OpenCV",
    "Fisheye624",
    "EUCM",
    "Mei",
    "SphericalCrop",
    "Equirectangular",
    "MODELS",
    "rotations",
    "manifold",
    "CameraDraw",
    "ManifoldConfig",
    "sample_camera",
    "camera_rotation",
    "repair_step",
    "with_resolution",
    "is_invertible",
]
