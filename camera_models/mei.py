"""Mei: the unified omnidirectional model with radial-tangential distortion (Mei and Rives 2007),
as OpenCV's ``cv2.omnidir`` without skew."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .base import FisheyeModel, safe_sqrt
from .model_id import KernelParams, ModelId, no_table
from .opencv import radial_fold_r2, radtan, undistort_radtan


@dataclasses.dataclass(frozen=True)
class Mei(FisheyeModel):
    """Unified model (fx, fy, cx, cy, xi, k1, k2, p1, p2).

    The point is put on the unit sphere, ``(xs, ys, zs) = X / |X|``, projected from ``(0, 0, -xi)``:
    ``m = (xs, ys) / (zs + xi)``, distorted with OpenCV's radial-tangential terms (k1, k2, p1, p2) and
    mapped by ``u = fx md_x + cx``, ``v = fy md_y + cy``. Valid where ``zs > -w`` with
    ``w = min(xi, 1/xi)`` (beyond it the sphere projection folds back), inside the radial fold of the
    distortion and within the image-circle cone. Inverse: Newton on the distortion (at most 20 steps,
    as for OpenCV), then the closed-form lift ``factor = (xi + sqrt(1 + (1 - xi^2) r^2)) / (1 + r^2)``.
    """

    xi: float = 1.0
    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    max_fov_deg: float = 360.0

    model_name = "mei"

    def _validate(self) -> None:
        if self.xi < 0.0:
            raise ValueError(f"xi must be non-negative, got {self.xi}")
        super()._validate()

    @property
    def w(self) -> float:
        return min(self.xi, 1.0 / self.xi) if self.xi > 0 else 0.0

    @property
    def fold_r2(self) -> float:
        cached = self.__dict__.get("_fold_r2")
        if cached is None:
            cached = radial_fold_r2(self.k1, self.k2, 0.0)
            object.__setattr__(self, "_fold_r2", cached)
        return cached

    def _coeffs(self):
        return self.k1, self.k2, self.p1, self.p2, 0.0

    def _radial_numpy(self, theta: np.ndarray):
        s, c = np.sin(theta), np.cos(theta)
        den = c + self.xi
        ok = (c > -self.w) & (den > 0)
        m = s / np.where(den > 0, den, 1.0)
        ok &= m * m < self.fold_r2
        return m * (1.0 + self.k1 * m * m + self.k2 * m**4), ok

    def _to_plane(self, xp, x, y, z):
        n = safe_sqrt(xp, x * x + y * y + z * z)
        xs, ys, zs = x / n, y / n, z / n
        den = zs + self.xi
        valid = xp.logical_and(zs > -self.w, den > 0)
        den = xp.where(den > 0, den, 1.0)
        mx, my = xs / den, ys / den
        valid = xp.logical_and(valid, mx * mx + my * my < self.fold_r2)
        valid = xp.logical_and(valid, zs >= math.cos(self.theta_max) - 1e-12)
        xd, yd, *_ = radtan(mx, my, *self._coeffs())
        return xd, yd, valid

    def _from_plane(self, xp, mx, my):
        xi = self.xi
        x, y, ok = undistort_radtan(xp, mx, my, *self._coeffs(), self.fold_r2)
        r2 = x * x + y * y
        disc = 1.0 + (1.0 - xi * xi) * r2
        ok = xp.logical_and(ok, xp.logical_and(disc >= 0, r2 < self.fold_r2))
        factor = (xi + safe_sqrt(xp, xp.maximum(disc, 0.0))) / (1.0 + r2)
        rx, ry, rz = factor * x, factor * y, factor - xi
        ok = xp.logical_and(ok, rz > -self.w)
        return rx, ry, rz, xp.logical_and(ok, self._cone_valid(xp, rz))

    def kernel_params(self) -> KernelParams:
        """``(MEI, [fx, fy, cx, cy, k1, k2, p1, p2, 0, fold_r2, xi, w, cos(theta_max) - 1e-12], -, -)``:
        OpenCV's layout (k3 = 0), then the lift's xi, the sphere fold w and the cone's bound on rz."""
        p = np.array([self.fx, self.fy, self.cx, self.cy, self.k1, self.k2, self.p1, self.p2, 0.0, self.fold_r2,
                      self.xi, self.w, math.cos(self.theta_max) - 1e-12])
        return ModelId.MEI, p, no_table(), no_table()

    @classmethod
    def from_fov(cls, fov_deg: float, width: int, height: int, **params) -> "Mei":
        """Mei camera whose focal length at the axis equals the equidistant focal
        ``f = (min(W, H) / 2) / (fov / 2)``: ``fx = fy = (1 + xi) f`` (before distortion), and
        ``max_fov_deg = fov``. ``params``: xi, k1, k2, p1, p2, cx, cy."""
        return cls._from_equidistant_fov(fov_deg, width, height, 1.0 + float(params.get("xi", 1.0)), **params)
