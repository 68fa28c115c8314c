"""Equirectangular: the full sphere, exactly the mapping of docs/conventions.md."""

from __future__ import annotations

import dataclasses
import math

from .base import _check_fov
from .spherical_crop import SphericalModel


@dataclasses.dataclass(frozen=True)
class Equirectangular(SphericalModel):
    """Full panorama: ``lon = 2 pi ((u + 0.5)/W - 0.5)``, ``lat = pi (0.5 - (v + 0.5)/H)``,
    ``ray = (cos lat sin lon, -sin lat, cos lat cos lon)``; every direction is valid. The seam
    (lon = +-pi) is behind the camera; the centre column looks along +z."""

    model_name = "equirectangular"

    def _window(self):
        return -math.pi, math.pi, -math.pi / 2, math.pi / 2

    @classmethod
    def from_fov(cls, fov_deg: float, width: int, height: int) -> "Equirectangular":
        """The full panorama (``fov_deg`` must be 360)."""
        _check_fov(cls.__name__, fov_deg, 359.999999, 360.0, hi_inclusive=True)
        return cls(width=width, height=height)
