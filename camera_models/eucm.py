"""EUCM: the enhanced unified camera model (Khomenko et al. 2016) as implemented in Basalt."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .base import FisheyeModel, safe_sqrt
from .model_id import KernelParams, ModelId, no_table


@dataclasses.dataclass(frozen=True)
class EUCM(FisheyeModel):
    """Enhanced unified camera model (fx, fy, cx, cy, alpha, beta); closed-form in both directions.

    ``rho = sqrt(beta (x^2 + y^2) + z^2)``, ``u = fx x / (alpha rho + (1 - alpha) z) + cx`` (same for v).
    Projection is valid where ``z > -w rho`` with ``w = (1 - alpha)/alpha`` if alpha > 0.5 else
    ``alpha/(1 - alpha)``; unprojection where ``r^2 < 1/((2 alpha - 1) beta)`` when alpha > 0.5
    (Basalt's conditions), and both within the image-circle cone ``theta <= theta_max``.
    """

    alpha: float = 0.5
    beta: float = 1.0
    max_fov_deg: float = 360.0

    model_name = "eucm"

    def _validate(self) -> None:
        if not 0.0 <= self.alpha <= 1.0:
            raise ValueError(f"alpha must be in [0, 1], got {self.alpha}")
        if self.beta <= 0.0:
            raise ValueError(f"beta must be positive, got {self.beta}")
        super()._validate()

    @property
    def w(self) -> float:
        a = self.alpha
        return (1.0 - a) / a if a > 0.5 else a / (1.0 - a)

    def _radial_numpy(self, theta: np.ndarray):
        s, c = np.sin(theta), np.cos(theta)
        rho = np.sqrt(self.beta * s * s + c * c)
        den = self.alpha * rho + (1.0 - self.alpha) * c
        ok = (c > -self.w * rho) & (den > 0)
        return s / np.where(den > 0, den, 1.0), ok

    def _to_plane(self, xp, x, y, z):
        rho = safe_sqrt(xp, self.beta * (x * x + y * y) + z * z)
        den = self.alpha * rho + (1.0 - self.alpha) * z
        valid = xp.logical_and(z > -self.w * rho, den > 0)
        n = safe_sqrt(xp, x * x + y * y + z * z)
        valid = xp.logical_and(valid, z / n >= math.cos(self.theta_max) - 1e-12)
        den = xp.where(den > 0, den, 1.0)
        return x / den, y / den, valid

    def _from_plane(self, xp, mx, my):
        a, b = self.alpha, self.beta
        r2 = mx * mx + my * my
        if a > 0.5:
            valid = r2 < 1.0 / ((2.0 * a - 1.0) * b)
        else:
            valid = xp.isfinite(r2)
        disc = xp.maximum(1.0 - (2.0 * a - 1.0) * b * r2, 0.0)
        k = (1.0 - a * a * b * r2) / (a * safe_sqrt(xp, disc) + (1.0 - a))
        n = safe_sqrt(xp, r2 + k * k)
        rx, ry, rz = mx / n, my / n, k / n
        return rx, ry, rz, xp.logical_and(valid, self._cone_valid(xp, rz))

    def kernel_params(self) -> KernelParams:
        """``(EUCM, [fx, fy, cx, cy, alpha, beta, cos(theta_max) - 1e-12, w], -, -)``."""
        p = np.array([self.fx, self.fy, self.cx, self.cy, self.alpha, self.beta,
                      math.cos(self.theta_max) - 1e-12, self.w])
        return ModelId.EUCM, p, no_table(), no_table()

    @classmethod
    def from_fov(cls, fov_deg: float, width: int, height: int, **params) -> "EUCM":
        """EUCM with the equidistant focal ``f = (min(W, H) / 2) / (fov / 2)`` (EUCM's focal at the
        axis) and ``max_fov_deg = fov``; ``params``: alpha, beta, cx, cy."""
        return cls._from_equidistant_fov(fov_deg, width, height, **params)
