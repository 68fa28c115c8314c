"""OpenCV: pinhole with OpenCV's radial-tangential distortion (k1, k2, p1, p2, k3)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .base import IntrinsicModel, _check_fov, centred, newton2d, newton_tolerance, normalize3
from .model_id import KernelParams, ModelId, no_table

NEWTON_ITERS = 20


def radtan(x, y, k1, k2, p1, p2, k3):
    """OpenCV's distortion of normalised coordinates and its Jacobian: plain arithmetic on numpy or
    torch arrays or floats (``camera_models.compiled`` compiles this very function for the kernels).

    ``xd = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)``,
    ``yd = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y``.
    Returns ``(xd, yd, dxd/dx, dxd/dy, dyd/dx, dyd/dy)``.
    """
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    g = 2.0 * k1 + r2 * (4.0 * k2 + 6.0 * k3 * r2)
    xy = x * y
    xd = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * xy
    j11 = radial + g * x * x + 2.0 * p1 * y + 6.0 * p2 * x
    j12 = g * xy + 2.0 * p1 * x + 2.0 * p2 * y
    j22 = radial + g * y * y + 6.0 * p1 * y + 2.0 * p2 * x
    return xd, yd, j11, j12, j12, j22


def radial_fold_r2(k1: float, k2: float, k3: float) -> float:
    """Squared undistorted radius where ``r (1 + k1 r^2 + k2 r^4 + k3 r^6)`` stops increasing.

    The smallest positive root s of ``1 + 3 k1 s + 5 k2 s^2 + 7 k3 s^3``; inf when there is none.
    """
    coeffs = [7.0 * k3, 5.0 * k2, 3.0 * k1, 1.0]
    while coeffs and coeffs[0] == 0.0:
        coeffs = coeffs[1:]
    if len(coeffs) <= 1:
        return math.inf
    roots = np.roots(coeffs)
    real = [r.real for r in roots if abs(r.imag) <= 1e-12 * max(1.0, abs(r.real)) and r.real > 0]
    return min(real) if real else math.inf


def undistort_radtan(xp, xd, yd, k1, k2, p1, p2, k3, fold_r2: float):
    """Invert ``radtan`` by Newton (initial guess: the distorted point), keeping iterates inside the
    radial fold. Returns ``(x, y, converged)``."""

    def fun(x, y):
        return radtan(x, y, k1, k2, p1, p2, k3)

    clamp = None
    if math.isfinite(fold_r2):
        rmax2 = fold_r2 * (1.0 - 1e-9)

        def clamp(x, y):
            r2 = x * x + y * y
            if xp.max(r2) <= rmax2:
                return x, y
            s = xp.sqrt(rmax2 / xp.maximum(r2, rmax2))
            return x * s, y * s

    x, y, res = newton2d(xp, fun, xd, yd, xd, yd, NEWTON_ITERS, clamp)
    ok = res <= newton_tolerance(xp, xd) * (1.0 + xp.abs(xd) + xp.abs(yd))
    return x, y, ok


@dataclasses.dataclass(frozen=True)
class OpenCV(IntrinsicModel):
    """OpenCV's pinhole + radial-tangential model (``cv2.projectPoints`` with 5 coefficients).

    Valid where z > 0 and the undistorted radius is below the radial fold (``radial_fold_r2``), the
    radius beyond which ``r (1 + k1 r^2 + k2 r^4 + k3 r^6)`` folds back and the model is not invertible.
    The inverse is Newton's method on the 2-D distortion map (at most 20 steps, stopping at a few
    ulps; a pixel counts as valid when the residual is below 1e-2 sqrt(eps) in normalised units).
    """

    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0

    model_name = "opencv"

    @property
    def fold_r2(self) -> float:
        """Squared undistorted radius (normalised units) of the radial fold (inf if none)."""
        cached = self.__dict__.get("_fold_r2")
        if cached is None:
            cached = radial_fold_r2(self.k1, self.k2, self.k3)
            object.__setattr__(self, "_fold_r2", cached)
        return cached

    def _coeffs(self):
        return self.k1, self.k2, self.p1, self.p2, self.k3

    def _to_plane(self, xp, x, y, z):
        front = z > 0
        zs = xp.where(front, z, 1.0)
        mx, my = x / zs, y / zs
        valid = xp.logical_and(front, mx * mx + my * my < self.fold_r2)
        xd, yd, *_ = radtan(mx, my, *self._coeffs())
        return xd, yd, valid

    def _from_plane(self, xp, mx, my):
        x, y, ok = undistort_radtan(xp, mx, my, *self._coeffs(), self.fold_r2)
        ok = xp.logical_and(ok, x * x + y * y < self.fold_r2)
        rx, ry, rz = normalize3(xp, x, y, xp.ones_like(x))
        return rx, ry, rz, ok

    def kernel_params(self) -> KernelParams:
        """``(OPENCV, [fx, fy, cx, cy, k1, k2, p1, p2, k3, fold_r2], -, -)`` (px, normalised units)."""
        p = np.array([self.fx, self.fy, self.cx, self.cy, self.k1, self.k2, self.p1, self.p2, self.k3, self.fold_r2])
        return ModelId.OPENCV, p, no_table(), no_table()

    @property
    def fov_deg(self) -> float:
        """Diagonal FoV (deg) between the rays through opposite image corners, distortion included."""
        return self._corner_angle_deg()

    @classmethod
    def from_fov(cls, fov_deg: float, width: int, height: int, **params) -> "OpenCV":
        """Square-pixel camera whose diagonal FoV with radial distortion (centred principal point,
        tangential terms aside) is ``fov_deg``: the corner's undistorted radius is tan(fov/2).

        ``params``: k1, k2, p1, p2, k3 and optionally cx, cy. Raises ValueError if the radial map
        folds back inside that radius.
        """
        _check_fov(cls.__name__, fov_deg, 0.0, 180.0)
        k1, k2, k3 = (float(params.get(k, 0.0)) for k in ("k1", "k2", "k3"))
        r = math.tan(math.radians(fov_deg) / 2.0)
        if r * r >= radial_fold_r2(k1, k2, k3):
            raise ValueError(f"k1/k2/k3 ({k1}, {k2}, {k3}): the radial distortion folds back inside fov_deg={fov_deg}")
        rd = r * (1.0 + k1 * r**2 + k2 * r**4 + k3 * r**6)
        f = (math.hypot(width, height) / 2.0) / rd
        cx, cy = centred(width, height)
        kw = {"cx": cx, "cy": cy, **params}
        return cls(width=width, height=height, fx=f, fy=f, **kw)
