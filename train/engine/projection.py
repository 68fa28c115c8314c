"""Compiled camera projections: every camera model's ``project`` as one numba pass over the points.

The same arithmetic as the camera models' numpy ``project`` (``camera_models``, each model's
``_project`` / ``_to_plane`` and ``CameraModel.project``: the same operations in the same order, no
fast-math), so the pixels and validity flags are bit for bit numpy's (tests/train/test_projection.py
compares them model by model). The online covisibility check (:mod:`.covis_online`) projects every
valid pixel of a view into each other view of the tuple; there the numpy chain's temporaries cost
several times the arithmetic.
"""

from __future__ import annotations

import math

import numpy as np

from lenscope.train.engine import _kernels
from lenscope.train.engine.resample import fused

if _kernels.AVAILABLE:
    _EPS_PI = 16.0 * float(np.finfo(np.float64).eps) * math.pi  #: spherical_crop's angular tolerance
    _TINY = float(np.finfo(np.float64).tiny)

    @_kernels._jit_inline
    def _safe_sqrt(x):
        """``sqrt(np.maximum(x, tiny))`` (NaN stays NaN, as np.maximum keeps it)."""
        return math.sqrt(x if (x >= _TINY or x != x) else _TINY)

    @_kernels._jit_inline
    def _project_point(model, p, x, y, z):
        """Camera-frame point -> (u, v, valid) before the finiteness test of ``CameraModel.project``."""
        if model == fused.SPHERICAL:
            width, height, lon_min, lon_max, lat_min, lat_max = p[0], p[1], p[2], p[3], p[4], p[5]
            dlon, dlat = lon_max - lon_min, lat_max - lat_min
            centre = 0.5 * (lon_min + lon_max)
            lon = math.atan2(x, z)
            lat = math.atan2(-y, _safe_sqrt(x * x + z * z))
            if centre != 0.0:
                d = lon - centre
                lon = math.atan2(math.sin(d), math.cos(d)) + centre
            u = (lon - lon_min) / dlon * width - 0.5
            v = (lat_max - lat) / dlat * height - 0.5
            n2 = x * x + y * y + z * z
            ok = n2 > 0 and abs(lon - centre) <= dlon / 2 + _EPS_PI and lat >= lat_min - _EPS_PI \
                and lat <= lat_max + _EPS_PI
            return u, v, ok
        if model == fused.PINHOLE or model == fused.OPENCV:
            ok = z > 0
            zs = z if ok else 1.0
            mx, my = x / zs, y / zs
            if model == fused.OPENCV:
                ok = ok and mx * mx + my * my < p[9]
                mx, my, _, _, _, _ = fused._radtan(mx, my, p[4], p[5], p[6], p[7], p[8])
        elif model == fused.MEI:
            n = _safe_sqrt(x * x + y * y + z * z)
            xs, ys, zs = x / n, y / n, z / n
            den = zs + p[10]
            ok = zs > -p[11] and den > 0
            if not den > 0:
                den = 1.0
            mx, my = xs / den, ys / den
            ok = ok and mx * mx + my * my < p[9] and zs >= p[12]
            mx, my, _, _, _, _ = fused._radtan(mx, my, p[4], p[5], p[6], p[7], p[8])
        elif model == fused.EUCM:
            alpha, beta = p[4], p[5]
            rho = _safe_sqrt(beta * (x * x + y * y) + z * z)
            den = alpha * rho + (1.0 - alpha) * z
            ok = z > -p[7] * rho and den > 0
            n = _safe_sqrt(x * x + y * y + z * z)
            ok = ok and z / n >= p[6]
            if not den > 0:
                den = 1.0
            mx, my = x / den, y / den
        else:  # FISHEYE624
            rho = _safe_sqrt(x * x + y * y)
            theta = math.atan2(rho, z)
            th_r, _ = fused._theta_poly(p, theta)
            xr, yr = th_r * x / rho, th_r * y / rho
            mx, my, _, _, _, _ = fused._tangential(p[10], p[11], p[12], p[13], p[14], p[15], xr, yr)
            ok = theta <= p[17] + 1e-12
        return p[0] * mx + p[2], p[1] * my + p[3], ok

    @_kernels._jit
    def _project_kernel(model, p, pts, pix, valid):
        """``CameraModel.project`` of every row of ``pts`` (N, 3) into ``pix`` (N, 2), ``valid`` (N,)."""
        for i in range(pts.shape[0]):
            u, v, ok = _project_point(model, p, pts[i, 0], pts[i, 1], pts[i, 2])
            ok = ok and math.isfinite(u) and math.isfinite(v)
            valid[i] = ok
            pix[i, 0] = u if ok else 0.0
            pix[i, 1] = v if ok else 0.0


def project_points(camera, points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``camera.project(points)`` for float64 camera-frame points (N, 3): pixels (N, 2) float64 and
    validity (N,) bool, bit for bit the numpy model's; None when numba is missing or the camera's
    model is not one of the kernel's (the caller then calls ``camera.project``)."""
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got {points.shape}")
    spec = fused.camera_params(camera)
    if spec is None:
        return None
    model, p, _, _ = spec
    n = points.shape[0]
    pix = np.empty((n, 2))
    valid = np.empty(n, dtype=np.bool_)
    _project_kernel(model, p, np.ascontiguousarray(points, dtype=np.float64), pix, valid)
    return pix, valid
