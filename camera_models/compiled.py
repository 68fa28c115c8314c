"""Every camera model's compiled map: scalar numba kernels of the models' ``unproject`` and ``project``.

The same arithmetic as the numpy / torch models (each model's ``_from_plane`` / ``_to_plane``,
``CameraModel.unproject`` / ``project`` and the Newton inverses of ``base.newton2d``: the same
operations in the same order, no fast-math), one pixel or one block of pixels at a time, for the
tuple engine's passes (``lenscope.train.engine.resample.exact_map`` and
``lenscope.train.engine.projection``; tests/train/test_kernels.py and test_projection.py compare
them with the numpy models model by model). A model's parameters reach the kernels as
:meth:`~lenscope.camera_models.base.CameraModel.kernel_params`: ``(ModelId, params, table,
table_step)``, the layout each model documents there.

numba is optional (the ``train`` extra): ``AVAILABLE`` is False without it, and nothing here is
defined but the ids; ``import lenscope.camera_models`` never imports this module (the spherical
models' ``kernel_params`` import it when called). The kernels here are inlined into the engine's
passes, whose numba cache (``cache=True``) is keyed on the engine module's own file only: after an
edit here, clear numba's cache (the ``__pycache__/*.nbi``, ``*.nbc`` files) before timing or testing.
"""

from __future__ import annotations

import math

import numpy as np

from .fisheye624 import tangential
from .model_id import ModelId
from .opencv import radtan

try:  # numba is in the ``train`` extra; without it the numpy models are the only path
    import numba as _nb

    AVAILABLE = True
except Exception:  # pragma: no cover - exercised only without numba
    _nb = None
    AVAILABLE = False

#: the ids as the kernels compare them (plain ints: the kernels' signatures take an int64 model)
PINHOLE, OPENCV, MEI, EUCM, FISHEYE624, SPHERICAL = (int(m) for m in ModelId)
_EPS = float(np.finfo(np.float64).eps)
_TINY = float(np.finfo(np.float64).tiny)
#: newton_tolerance(numpy float64): 1e-2 sqrt(eps)
_NEWTON_TOL = 1e-2 * math.sqrt(_EPS)
NEWTON_ITERS = 20
_EPS_PI = 16.0 * _EPS * math.pi  #: spherical_crop's angular tolerance
#: quarter pixels the spherical models' trigonometric tables reach beyond each image edge
_TRIG_PAD = 16


def _quarters(n: int) -> int:
    """Entries of a spherical table for an image side of ``n`` px: quarter pixels in [-pad, n + pad)."""
    return 4 * (n + 2 * _TRIG_PAD)


def spherical_tables(p: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """The spherical models' kernel tables for the parameters ``p`` (:meth:`SphericalModel.kernel_params`):
    (sin, cos) pairs of each column's longitude and each row's latitude at quarter pixels, the
    positions every kernel's samples take, computed by the kernels' own angles and libm (so an
    entry is bit for bit what a kernel computes at its position). Needs numba."""
    lon_t, lat_t = np.empty(2 * _quarters(width)), np.empty(2 * _quarters(height))
    _spherical_tables(p, lon_t, lat_t)
    return lon_t, lat_t


if AVAILABLE:
    _jit = _nb.njit(cache=True, nogil=True, error_model="numpy")
    _jit_inline = _nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")

    @_jit_inline
    def _spherical_angles(p, u, v):
        """A spherical model's (longitude, latitude) of pixel (u, v), radians (spherical_crop.py)."""
        return p[2] + (u + 0.5) / p[0] * (p[3] - p[2]), p[5] - (v + 0.5) / p[1] * (p[5] - p[4])

    @_jit
    def _spherical_tables(p, lon_t, lat_t):
        """(sin, cos) pairs of the longitude of every quarter-pixel column and the latitude of every
        quarter-pixel row in [-pad, side + pad), by the kernels' own angles and libm, so a table entry
        is bit for bit what the kernels compute at that position."""
        for k in range(lon_t.shape[0] // 2):
            lon, _ = _spherical_angles(p, k * 0.25 - _TRIG_PAD, 0.0)
            lon_t[2 * k], lon_t[2 * k + 1] = math.sin(lon), math.cos(lon)
        for k in range(lat_t.shape[0] // 2):
            _, lat = _spherical_angles(p, 0.0, k * 0.25 - _TRIG_PAD)
            lat_t[2 * k], lat_t[2 * k + 1] = math.sin(lat), math.cos(lat)

    @_jit_inline
    def _sin_cos(t, x, a):
        """(sin a, cos a) of the angle ``a`` at pixel position ``x``: the table ``t``'s entry where x
        is one of its quarter pixels (the same bits), else from libm."""
        q = (x + _TRIG_PAD) * 4.0
        if 0.0 <= q < t.shape[0] // 2:
            k = int(q)
            if k == q:
                return t[2 * k], t[2 * k + 1]
        return math.sin(a), math.cos(a)

    _radtan = _jit_inline(radtan)  # the numpy models' own function

    @_jit_inline
    def _newton_step(tu, tv, x, y, fu, fv, a, b, c, d):
        """One Newton step of ``f(x, y) = (tu, tv)`` from ``f = (fu, fv)`` and its Jacobian
        ``[[a, b], [c, d]]`` at (x, y): the new (x, y) and the residual ``|tu - fu| + |tv - fv|``."""
        det = a * d - b * c
        if not abs(det) > _TINY:
            det = _TINY
        ru, rv = tu - fu, tv - fv
        inv = 1.0 / det
        return x + (d * ru - b * rv) * inv, y + (a * rv - c * ru) * inv, abs(ru) + abs(rv)

    @_jit_inline
    def _undistort_block(tu, tv, m, k1, k2, p1, p2, k3, fold_r2, stop, x, y, ok, res, act):
        """OpenCV's radial-tangential inverse by Newton, as ``opencv.undistort_radtan``, for the
        first ``m`` points of a block side by side: (``x``, ``y``, ``ok``) from (``tu``, ``tv``)."""
        clamp = math.isfinite(fold_r2)
        rmax2 = fold_r2 * (1.0 - 1e-9)
        for l in range(m):
            x[l], y[l], res[l], act[l] = tu[l], tv[l], 0.0, True
        for _ in range(NEWTON_ITERS):
            more = False
            for l in range(m):
                if act[l]:
                    fu, fv, a, b, c, d = _radtan(x[l], y[l], k1, k2, p1, p2, k3)
                    xl, yl, res[l] = _newton_step(tu[l], tv[l], x[l], y[l], fu, fv, a, b, c, d)
                    if clamp:
                        r2 = xl * xl + yl * yl
                        if r2 > rmax2:
                            sc = math.sqrt(rmax2 / r2)
                            xl, yl = xl * sc, yl * sc
                    x[l], y[l] = xl, yl
                    act[l] = not res[l] <= stop
                    more = more or act[l]
            if not more:
                break
        for l in range(m):
            ok[l] = res[l] <= _NEWTON_TOL * (1.0 + abs(tu[l]) + abs(tv[l]))

    _tangential = _jit_inline(tangential)  # the numpy model's own function

    @_jit_inline
    def _theta_poly(p, th):
        t2 = th * th
        poly = 0.0 * t2 + p[9]
        dpoly = 0.0 * t2 + 13.0 * p[9]
        for i in range(4, -1, -1):
            poly = poly * t2 + p[4 + i]
            dpoly = dpoly * t2 + (2 * i + 3) * p[4 + i]
        return th * (1.0 + t2 * poly), 1.0 + t2 * dpoly

    @_jit_inline
    def _theta_start(rd, th_uni, dr):
        """theta at r_d, linear in the table of theta at uniform r_d steps ``dr`` (clamped at its end)."""
        t = rd / dr[0]
        n = th_uni.shape[0] - 1
        if not t < n:
            return th_uni[n]
        k = int(t)
        return th_uni[k] + (t - k) * (th_uni[k + 1] - th_uni[k])

    @_jit_inline
    def _closed_form(model, p, tab, r_tab, u, v):
        """One pixel -> (rx, ry, rz, valid) for the models without an iterative inverse (pinhole,
        EUCM, spherical: its sines and cosines from the tables ``tab``, ``r_tab`` where they hold
        the pixel), their ``unproject`` (base.py and the model files)."""
        if model == SPHERICAL:
            lon, lat = _spherical_angles(p, u, v)
            sl, cl = _sin_cos(r_tab, v, lat)
            so, co = _sin_cos(tab, u, lon)
            ok = lat >= -math.pi / 2 - 1e-12 and lat <= math.pi / 2 + 1e-12
            return cl * so, -sl, cl * co, ok
        mx = (u - p[2]) / p[0]
        my = (v - p[3]) / p[1]
        if model == PINHOLE:
            n = 1.0 / math.sqrt(max(mx * mx + my * my + 1.0, _TINY))
            return mx * n, my * n, n, math.isfinite(mx)
        # EUCM
        a, b = p[4], p[5]
        r2 = mx * mx + my * my
        if a > 0.5:
            ok = r2 < 1.0 / ((2.0 * a - 1.0) * b)
        else:
            ok = math.isfinite(r2)
        disc = max(1.0 - (2.0 * a - 1.0) * b * r2, 0.0)
        k = (1.0 - a * a * b * r2) / (a * math.sqrt(max(disc, _TINY)) + (1.0 - a))
        n = math.sqrt(max(r2 + k * k, _TINY))
        rz = k / n
        return mx / n, my / n, rz, ok and rz >= p[6]

    @_jit_inline
    def unproject_block(model, p, tab, r_tab, u, v, m, stop, rx, ry, rz, ok, f, act):
        """The block's first ``m`` pixels (``u``, ``v``) -> camera rays (``rx``, ``ry``, ``rz``) and
        validity ``ok``, the camera models' ``unproject`` (base.py and the model files). The Newton
        inverses step all points side by side, each point stopping on its own test, so every point
        meets the arithmetic of a one-point solve; ``f`` (5, block) and ``act`` are scratch."""
        if model == PINHOLE or model == EUCM or model == SPHERICAL:
            for l in range(m):
                rx[l], ry[l], rz[l], ok[l] = _closed_form(model, p, tab, r_tab, u[l], v[l])
            return
        mx, my, x, y, res = f[0], f[1], f[2], f[3], f[4]
        for l in range(m):
            mx[l] = (u[l] - p[2]) / p[0]
            my[l] = (v[l] - p[3]) / p[1]
        if model == OPENCV or model == MEI:
            _undistort_block(mx, my, m, p[4], p[5], p[6], p[7], p[8], p[9], stop, x, y, ok, res, act)
            for l in range(m):
                r2 = x[l] * x[l] + y[l] * y[l]
                if model == OPENCV:
                    n = math.sqrt(max(r2 + 1.0, _TINY))
                    rx[l], ry[l], rz[l], ok[l] = x[l] / n, y[l] / n, 1.0 / n, ok[l] and r2 < p[9]
                    continue
                xi = p[10]
                disc = 1.0 + (1.0 - xi * xi) * r2
                factor = (xi + math.sqrt(max(max(disc, 0.0), _TINY))) / (1.0 + r2)
                z = factor - xi
                rx[l], ry[l], rz[l] = factor * x[l], factor * y[l], z
                ok[l] = ok[l] and disc >= 0 and r2 < p[9] and z > -p[11] and z >= p[12]
            return
        # FISHEYE624: the tangential / thin-prism inverse, then theta from r_d
        for l in range(m):
            x[l], y[l], res[l], act[l] = mx[l], my[l], 0.0, True
        if p[18] != 0.0:
            for _ in range(NEWTON_ITERS):
                more = False
                for l in range(m):
                    if act[l]:
                        fu, fv, a, b, c, d = _tangential(p[10], p[11], p[12], p[13], p[14], p[15], x[l], y[l])
                        x[l], y[l], res[l] = _newton_step(mx[l], my[l], x[l], y[l], fu, fv, a, b, c, d)
                        act[l] = not res[l] <= stop
                        more = more or act[l]
                if not more:
                    break
            for l in range(m):
                ok[l] = res[l] <= _NEWTON_TOL * (1.0 + abs(mx[l]) + abs(my[l]))
        else:
            for l in range(m):
                ok[l] = math.isfinite(mx[l])
        rd = mx  # (mx, my are spent: r_d and theta take their rows)
        th = my
        lim = p[16]
        for l in range(m):
            rd[l] = math.sqrt(max(x[l] * x[l] + y[l] * y[l], _TINY))
            th[l] = rd[l] if p[19] != 0.0 else _theta_start(rd[l], tab, r_tab)
            res[l], act[l] = 0.0, True
        if p[19] == 0.0:
            for _ in range(NEWTON_ITERS):
                more = False
                for l in range(m):
                    if act[l]:
                        fr, df = _theta_poly(p, th[l])
                        res[l] = abs(fr - rd[l])
                        ta = th[l]
                        th[l] = min(max(ta - (fr - rd[l]) / df, 0.0), lim)
                        act[l] = not (res[l] <= stop or (ta >= lim and fr < rd[l]))
                        more = more or act[l]
                if not more:
                    break
        for l in range(m):
            ok_t = math.isfinite(rd[l]) if p[19] != 0.0 else res[l] <= _NEWTON_TOL * (1.0 + rd[l])
            sc = math.sin(th[l]) / rd[l]
            rx[l], ry[l], rz[l] = x[l] * sc, y[l] * sc, math.cos(th[l])
            ok[l] = ok[l] and ok_t and th[l] <= p[17] + 1e-9

    @_jit
    def newton_stop(model, p, umin, umax, vmin, vmax):
        """The Newton stop of a batch whose pixels lie in [umin, umax] x [vmin, vmax] (newton2d:
        4 eps (1 + max |tu| + |tv|); the theta solve uses the same bound): |mx| + |my| is convex, so
        its maximum is at a corner."""
        if not (model == OPENCV or model == MEI or model == FISHEYE624):
            return 0.0
        mxs = 0.0
        for u in (umin, umax):
            for v in (vmin, vmax):
                s = abs((u - p[2]) / p[0]) + abs((v - p[3]) / p[1])
                if s > mxs:
                    mxs = s
        return 4.0 * _EPS * (1.0 + mxs)

    @_jit_inline
    def _safe_sqrt(x):
        """``sqrt(np.maximum(x, tiny))`` (NaN stays NaN, as np.maximum keeps it)."""
        return math.sqrt(x if (x >= _TINY or x != x) else _TINY)

    @_jit_inline
    def project_point(model, p, x, y, z):
        """Camera-frame point -> (u, v, valid) before the finiteness test of ``CameraModel.project``."""
        if model == SPHERICAL:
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
        if model == PINHOLE or model == OPENCV:
            ok = z > 0
            zs = z if ok else 1.0
            mx, my = x / zs, y / zs
            if model == OPENCV:
                ok = ok and mx * mx + my * my < p[9]
                mx, my, _, _, _, _ = _radtan(mx, my, p[4], p[5], p[6], p[7], p[8])
        elif model == MEI:
            n = _safe_sqrt(x * x + y * y + z * z)
            xs, ys, zs = x / n, y / n, z / n
            den = zs + p[10]
            ok = zs > -p[11] and den > 0
            if not den > 0:
                den = 1.0
            mx, my = xs / den, ys / den
            ok = ok and mx * mx + my * my < p[9] and zs >= p[12]
            mx, my, _, _, _, _ = _radtan(mx, my, p[4], p[5], p[6], p[7], p[8])
        elif model == EUCM:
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
            th_r, _ = _theta_poly(p, theta)
            xr, yr = th_r * x / rho, th_r * y / rho
            mx, my, _, _, _, _ = _tangential(p[10], p[11], p[12], p[13], p[14], p[15], xr, yr)
            ok = theta <= p[17] + 1e-12
        return p[0] * mx + p[2], p[1] * my + p[3], ok
