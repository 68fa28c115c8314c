"""Pinhole: the ideal rectilinear camera."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .base import IntrinsicModel, _check_fov, centred, normalize3
from .model_id import KernelParams, ModelId, no_table


@dataclasses.dataclass(frozen=True)
class Pinhole(IntrinsicModel):
    """Ideal perspective camera: ``u = fx x/z + cx``, ``v = fy y/z + cy``.

    Valid for points with z > 0 (FoV < 180 deg); every pixel unprojects.
    """

    model_name = "pinhole"

    def _to_plane(self, xp, x, y, z):
        valid = z > 0
        zs = xp.where(valid, z, 1.0)
        return x / zs, y / zs, valid

    def _from_plane(self, xp, mx, my):
        rx, ry, rz = normalize3(xp, mx, my, xp.ones_like(mx))
        return rx, ry, rz, xp.isfinite(mx)

    def kernel_params(self) -> KernelParams:
        """``(PINHOLE, [fx, fy, cx, cy], -, -)`` (px)."""
        return ModelId.PINHOLE, np.array([self.fx, self.fy, self.cx, self.cy]), no_table(), no_table()

    @property
    def fov_deg(self) -> float:
        """Diagonal FoV (deg): the largest angle between the rays through opposite image corners."""
        return self._corner_angle_deg()

    @classmethod
    def from_fov(cls, fov_deg: float, width: int, height: int, **params) -> "Pinhole":
        """Square-pixel pinhole whose diagonal FoV (corner to corner, centred principal point) is
        ``fov_deg``; ``cx``/``cy`` may be given in ``params``."""
        _check_fov(cls.__name__, fov_deg, 0.0, 180.0)
        f = (math.hypot(width, height) / 2.0) / math.tan(math.radians(fov_deg) / 2.0)
        cx, cy = centred(width, height)
        kw = {"cx": cx, "cy": cy, **params}
        return cls(width=width, height=height, fx=f, fy=f, **kw)
