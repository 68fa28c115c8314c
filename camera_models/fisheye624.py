"""Fisheye624: Project Aria's FisheyeRadTanThinPrism model, extended to theta up to 180 degrees.

Parameters (Aria's order): fx, fy, cx, cy, k0..k5 (radial, odd powers of theta), p0, p1 (tangential),
s0..s3 (thin prism). With ``a, b`` the direction of the point in the image plane and
``theta = atan2(sqrt(x^2 + y^2), z)`` its angle from the optical axis:

    th_r = theta (1 + k0 theta^2 + k1 theta^4 + ... + k5 theta^12)
    (xr, yr) = th_r * (x, y) / sqrt(x^2 + y^2)
    r2 = xr^2 + yr^2
    xd = xr (1 + 2 (p0 xr + p1 yr)) + p0 r2 + s0 r2 + s1 r2^2
    yd = yr (1 + 2 (p0 xr + p1 yr)) + p1 r2 + s2 r2 + s3 r2^2
    u = fx xd + cx,  v = fy yd + cy

Tangential ordering: expanding, ``xd = xr + p0 (3 xr^2 + yr^2) + 2 p1 xr yr``, so Aria's p0 plays the
role of OpenCV's p2 and Aria's p1 that of OpenCV's p1 (OpenCV: ``x + 2 p1 x y + p2 (r^2 + 2 x^2)``).
Aria takes ``theta = atan(r)`` with r = |(x, y)| / z, identical for z > 0 (FoV < 180 deg); atan2 lets
the model cover the manifold's fisheyes up to 210 deg and beyond.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .base import FisheyeModel, needs_grad, newton2d, newton_tolerance, safe_sqrt
from .model_id import KernelParams, ModelId

NEWTON_ITERS = 20
#: intervals of the th_r table that seeds the numpy theta solve (and the size above which it is used)
THETA_TABLE = 4096
#: Fisheye624's radial coefficients k0..k5 of the equisolid projection ``2 sin(theta / 2) = theta (1 +
#: k0 theta^2 + ... + k5 theta^12 + ...)``: its Taylor series, ``(-1)^n / (4^n (2n + 1)!)``; the first
#: term left out is below 1e-12 of the radius up to theta = 110 degrees.
EQUISOLID_K: tuple[float, ...] = tuple((-1.0) ** n / (4.0 ** n * math.factorial(2 * n + 1)) for n in range(1, 7))


def tangential(p0, p1, s0, s1, s2, s3, xr, yr):
    """Fisheye624's tangential and thin-prism terms of the radially distorted point (xr, yr) and their
    Jacobian ``(xd, yd, dxd/dxr, dxd/dyr, dyd/dxr, dyd/dyr)``: plain arithmetic on numpy or torch
    arrays or floats (``camera_models.compiled`` compiles this very function for the kernels)."""
    r2 = xr * xr + yr * yr
    t = 2.0 * (p0 * xr + p1 * yr)
    xd = xr * (1.0 + t) + p0 * r2 + s0 * r2 + s1 * r2 * r2
    yd = yr * (1.0 + t) + p1 * r2 + s2 * r2 + s3 * r2 * r2
    gx = 2.0 * (s0 + 2.0 * s1 * r2)
    gy = 2.0 * (s2 + 2.0 * s3 * r2)
    j11 = 1.0 + t + 4.0 * p0 * xr + gx * xr
    j12 = 2.0 * p1 * xr + 2.0 * p0 * yr + gx * yr
    j21 = 2.0 * p0 * yr + 2.0 * p1 * xr + gy * xr
    j22 = 1.0 + t + 4.0 * p1 * yr + gy * yr
    return xd, yd, j11, j12, j21, j22


@dataclasses.dataclass(frozen=True)
class Fisheye624(FisheyeModel):
    """Aria's FisheyeRadTanThinPrism (6 radial, 2 tangential, 4 thin-prism coefficients).

    Valid inside the cone ``theta <= theta_max`` (``max_fov_deg / 2`` and the first angle where
    ``th_r(theta)`` stops increasing). Inverse: Newton on the 2-D tangential/thin-prism map (at most 20
    steps), then Newton on the 1-D radial polynomial (at most 20 steps), as Aria does.
    """

    k0: float = 0.0
    k1: float = 0.0
    k2: float = 0.0
    k3: float = 0.0
    k4: float = 0.0
    k5: float = 0.0
    p0: float = 0.0
    p1: float = 0.0
    s0: float = 0.0
    s1: float = 0.0
    s2: float = 0.0
    s3: float = 0.0
    max_fov_deg: float = 360.0

    model_name = "fisheye624"

    @property
    def radial(self) -> tuple[float, ...]:
        return (self.k0, self.k1, self.k2, self.k3, self.k4, self.k5)

    def _theta_poly(self, theta):
        """(th_r, d th_r / d theta) by Horner's rule in theta^2 (works for numpy and torch)."""
        t2 = theta * theta
        ks = self.radial
        poly = 0.0 * t2 + ks[5]
        dpoly = 0.0 * t2 + 13.0 * ks[5]
        for i in range(4, -1, -1):
            poly = poly * t2 + ks[i]
            dpoly = dpoly * t2 + (2 * i + 3) * ks[i]
        return theta * (1.0 + t2 * poly), 1.0 + t2 * dpoly

    def _radial_numpy(self, theta: np.ndarray):
        m, _ = self._theta_poly(theta)
        return m, np.ones_like(theta, dtype=bool)

    def _tangential(self, xp, xr, yr):
        return tangential(self.p0, self.p1, self.s0, self.s1, self.s2, self.s3, xr, yr)

    def _to_plane(self, xp, x, y, z):
        rho = safe_sqrt(xp, x * x + y * y)
        theta = xp.atan2(rho, z)
        th_r, _ = self._theta_poly(theta)
        xr, yr = th_r * x / rho, th_r * y / rho
        xd, yd, *_ = self._tangential(xp, xr, yr)
        return xd, yd, theta <= self.theta_max + 1e-12

    def _from_plane(self, xp, mx, my):
        has_tangential = any(c != 0.0 for c in (self.p0, self.p1, self.s0, self.s1, self.s2, self.s3))
        if has_tangential:
            xr, yr, res = newton2d(xp, lambda a, b: self._tangential(xp, a, b), mx, my, mx, my, NEWTON_ITERS)
            ok = res <= newton_tolerance(xp, mx) * (1.0 + xp.abs(mx) + xp.abs(my))
        else:
            xr, yr, ok = mx, my, xp.isfinite(mx)
        rd = safe_sqrt(xp, xr * xr + yr * yr)
        theta, ok_t = self._solve_theta(xp, rd)
        ok = xp.logical_and(ok, ok_t)
        s = xp.sin(theta) / rd
        rx, ry, rz = xr * s, yr * s, xp.cos(theta)
        return rx, ry, rz, xp.logical_and(ok, theta <= self.theta_max + 1e-9)

    def _solve_theta(self, xp, rd):
        """theta with th_r(theta) = rd by Newton, kept in [0, theta_limit]; returns (theta, converged)."""
        if all(k == 0.0 for k in self.radial):
            return rd, xp.isfinite(rd)
        lim = self.theta_limit
        rd_d = xp.detach(rd)
        stop = 4.0 * xp.eps(rd)
        if isinstance(rd_d, np.ndarray) and rd_d.dtype == np.float64 and rd_d.size > THETA_TABLE:
            th, res = self._solve_theta_table(rd_d, lim, stop * (1.0 + float(np.max(rd_d))))
            return th, res <= newton_tolerance(xp, rd) * (1.0 + rd_d)
        th = xp.clip(rd_d, 0.0, lim)
        for _ in range(NEWTON_ITERS):
            f, df = self._theta_poly(th)
            th = xp.clip(th - (f - rd_d) / df, 0.0, lim)
            res = xp.abs(f - rd_d)
            if xp.max(res) <= stop * (1.0 + xp.max(rd_d)):
                break
        if needs_grad(rd):
            f, df = self._theta_poly(th)
            th = th - (f - rd) / df  # one step with gradients attached
            f, _ = self._theta_poly(xp.detach(th))
            res = xp.abs(f - rd_d)
        return th, res <= newton_tolerance(xp, rd) * (1.0 + rd_d)

    def _solve_theta_table(self, rd: np.ndarray, lim: float, stop: float) -> tuple[np.ndarray, np.ndarray]:
        """The numpy path of :meth:`_solve_theta` for many points: the guess interpolates a table of
        ``th_r`` over [0, theta_limit] (within ~1e-7 rad), then Newton runs per point until its
        residual is below ``stop`` (one step more, as the batch loop) or it is pinned beyond the
        fold (no solution). Returns ``(theta, residual before the last step)``."""
        tab = np.linspace(0.0, lim, THETA_TABLE + 1)
        r_tab, _ = self._theta_poly(tab)  # increasing on [0, theta_limit]
        r = rd.reshape(-1)
        th = np.interp(r, r_tab, tab)
        res = np.zeros_like(th)
        act = np.arange(r.size)
        for _ in range(NEWTON_ITERS):
            ta, ra = th[act], r[act]
            f, df = self._theta_poly(ta)
            ra_res = np.abs(f - ra)
            th[act] = np.clip(ta - (f - ra) / df, 0.0, lim)
            res[act] = ra_res
            keep = ~(ra_res <= stop) & ~((ta >= lim) & (f < ra))  # pinned at the fold: stays unconverged
            act = act[keep]
            if act.size == 0:
                break
        return th.reshape(rd.shape), res.reshape(rd.shape)

    def kernel_params(self) -> KernelParams:
        """``(FISHEYE624, p, theta table, [r step])``: ``p`` = [fx, fy, cx, cy, k0..k5, p0, p1, s0..s3,
        theta_limit, theta_max, has tangential / thin-prism terms, has no radial terms] (the flags 1.0
        or 0.0); the table is theta at uniform r_d steps over [0, th_r(theta_limit)] (the inverse of
        the increasing th_r), the start of the kernels' theta solve, read in O(1): one Newton step
        from it is already converged."""
        lim = self.theta_limit
        has_tan = float(any(c != 0.0 for c in (self.p0, self.p1, self.s0, self.s1, self.s2, self.s3)))
        no_radial = float(all(k == 0.0 for k in self.radial))
        p = np.array([self.fx, self.fy, self.cx, self.cy, *self.radial, self.p0, self.p1,
                      self.s0, self.s1, self.s2, self.s3, lim, self.theta_max, has_tan, no_radial])
        th = np.linspace(0.0, lim, THETA_TABLE + 1)
        r_of_th, _ = self._theta_poly(th)
        r_max = float(r_of_th[-1])
        r_uni = np.linspace(0.0, r_max, THETA_TABLE + 1)
        th_uni = np.interp(r_uni, np.asarray(r_of_th, dtype=np.float64), th)
        return ModelId.FISHEYE624, p, th_uni, np.array([r_max / THETA_TABLE])

    @classmethod
    def equisolid(cls, fov_deg: float, width: int, height: int) -> "Fisheye624":
        """The equisolid (equal-area) fisheye ``r = 2 f sin(theta / 2)`` (Cycles' ``FISHEYE_EQUISOLID``)
        whose image circle, inscribed in the short side, spans ``fov_deg``: ``f = (min(W, H) / 2) /
        (2 sin(fov / 4))``, centred, the radial coefficients :data:`EQUISOLID_K`; ``max_fov_deg = fov``."""
        quarter = math.radians(fov_deg) / 4.0
        return cls._from_equidistant_fov(fov_deg, width, height, focal_scale=quarter / math.sin(quarter),
                                         **dict(zip(("k0", "k1", "k2", "k3", "k4", "k5"), EQUISOLID_K)))

    @classmethod
    def from_fov(cls, fov_deg: float, width: int, height: int, **params) -> "Fisheye624":
        """Fisheye whose image circle, inscribed in the short side, spans ``fov_deg`` for the
        equidistant part: ``f = (min(W, H) / 2) / (fov / 2)`` (before distortion); ``max_fov_deg = fov``.

        ``params``: any of k0..k5, p0, p1, s0..s3, cx, cy. Raises ValueError if the radial
        polynomial folds back inside the FoV.
        """
        return cls._from_equidistant_fov(fov_deg, width, height, **params)
