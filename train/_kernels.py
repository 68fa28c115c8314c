"""Fused per-pixel kernels of the tuple engine (numba; the numpy code they replace stays the reference).

- :func:`exact_map`: pixel -> camera ray (every camera model's ``unproject``, the Newton inverses
  included) -> rotation into the panorama frame -> equirect pixel, in one pass per point, the same
  arithmetic as :func:`lenscope.train.resample._exact_map` (tests/train/test_kernels.py compares
  them model by model);
- :func:`optics_tail`: white balance and exposure gains, Poisson-Gaussian noise from a normal
  quantile table indexed by 16-bit random draws, clip and the float32 sRGB curve, in one pass.

``AVAILABLE`` is False when numba does not import; callers then take the numpy path.
"""

from __future__ import annotations

import math

import numpy as np

try:  # numba is in the ``train`` extra; without it the numpy reference path runs
    import numba as _nb

    AVAILABLE = True
except Exception:  # pragma: no cover - exercised only without numba
    _nb = None
    AVAILABLE = False

#: model ids of :func:`exact_map`
PINHOLE, OPENCV, MEI, EUCM, FISHEYE624, SPHERICAL = range(6)
_EPS = float(np.finfo(np.float64).eps)
_TINY = float(np.finfo(np.float64).tiny)
#: newton_tolerance(numpy float64): 1e-2 sqrt(eps)
_NEWTON_TOL = 1e-2 * math.sqrt(_EPS)
NEWTON_ITERS = 20


def camera_params(camera) -> tuple[int, np.ndarray, np.ndarray, np.ndarray] | None:
    """(model id, float64 parameters, theta table, th_r table) of a camera, or None when the
    kernel does not know its model (the caller takes the numpy path)."""
    from lenscope import camera_models as cm
    from lenscope.camera_models.fisheye624 import THETA_TABLE
    from lenscope.camera_models.spherical_crop import SphericalModel

    empty = np.zeros(1)
    t = type(camera)
    if t is cm.Pinhole:
        return PINHOLE, np.array([camera.fx, camera.fy, camera.cx, camera.cy]), empty, empty
    if t is cm.OpenCV:
        return OPENCV, np.array([camera.fx, camera.fy, camera.cx, camera.cy, camera.k1, camera.k2, camera.p1,
                                 camera.p2, camera.k3, camera.fold_r2]), empty, empty
    if t is cm.Mei:
        return MEI, np.array([camera.fx, camera.fy, camera.cx, camera.cy, camera.k1, camera.k2, camera.p1,
                              camera.p2, 0.0, camera.fold_r2, camera.xi, camera.w,
                              math.cos(camera.theta_max) - 1e-12]), empty, empty
    if t is cm.EUCM:
        return EUCM, np.array([camera.fx, camera.fy, camera.cx, camera.cy, camera.alpha, camera.beta,
                               math.cos(camera.theta_max) - 1e-12]), empty, empty
    if t is cm.Fisheye624:
        lim = camera.theta_limit
        has_tan = float(any(c != 0.0 for c in (camera.p0, camera.p1, camera.s0, camera.s1, camera.s2, camera.s3)))
        no_radial = float(all(k == 0.0 for k in camera.radial))
        p = np.array([camera.fx, camera.fy, camera.cx, camera.cy, *camera.radial, camera.p0, camera.p1,
                      camera.s0, camera.s1, camera.s2, camera.s3, lim, camera.theta_max, has_tan, no_radial])
        tab = np.linspace(0.0, lim, THETA_TABLE + 1)
        r_tab, _ = camera._theta_poly(tab)
        return FISHEYE624, p, tab, np.asarray(r_tab, dtype=np.float64)
    if isinstance(camera, SphericalModel):
        lon_min, lon_max, lat_min, lat_max = camera._window()
        return SPHERICAL, np.array([float(camera.width), float(camera.height), lon_min, lon_max, lat_min, lat_max]), empty, empty
    return None


if AVAILABLE:
    _jit = _nb.njit(cache=True, nogil=True, error_model="numpy")

    @_jit
    def _radtan(x, y, k1, k2, p1, p2, k3):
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

    @_jit
    def _undistort(tu, tv, k1, k2, p1, p2, k3, fold_r2, stop):
        """OpenCV's radial-tangential inverse by Newton, as ``opencv.undistort_radtan``: (x, y, ok)."""
        x, y = tu, tv
        clamp = math.isfinite(fold_r2)
        rmax2 = fold_r2 * (1.0 - 1e-9)
        res = 0.0
        for _ in range(NEWTON_ITERS):
            fu, fv, a, b, c, d = _radtan(x, y, k1, k2, p1, p2, k3)
            det = a * d - b * c
            if not abs(det) > _TINY:
                det = _TINY
            ru, rv = tu - fu, tv - fv
            x, y = x + (d * ru - b * rv) / det, y + (a * rv - c * ru) / det
            if clamp:
                r2 = x * x + y * y
                if r2 > rmax2:
                    s = math.sqrt(rmax2 / r2)
                    x, y = x * s, y * s
            res = abs(ru) + abs(rv)
            if res <= stop:
                break
        return x, y, res <= _NEWTON_TOL * (1.0 + abs(tu) + abs(tv))

    @_jit
    def _tangential(p0, p1, s0, s1, s2, s3, xr, yr):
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

    @_jit
    def _theta_poly(p, th):
        t2 = th * th
        poly = 0.0 * t2 + p[9]
        dpoly = 0.0 * t2 + 13.0 * p[9]
        for i in range(4, -1, -1):
            poly = poly * t2 + p[4 + i]
            dpoly = dpoly * t2 + (2 * i + 3) * p[4 + i]
        return th * (1.0 + t2 * poly), 1.0 + t2 * dpoly

    @_jit
    def _interp(r, xs, ys):
        """np.interp(r, xs, ys) for increasing xs (clamped at the ends)."""
        n = xs.shape[0]
        if r <= xs[0]:
            return ys[0]
        if r >= xs[n - 1]:
            return ys[n - 1]
        lo, hi = 0, n - 1
        while hi - lo > 1:
            mid = (lo + hi) >> 1
            if xs[mid] <= r:
                lo = mid
            else:
                hi = mid
        t = (r - xs[lo]) / (xs[hi] - xs[lo])
        return ys[lo] + t * (ys[hi] - ys[lo])

    @_jit
    def _unproject(model, p, tab, r_tab, u, v, stop, stop_t):
        """One pixel -> (rx, ry, rz, valid), the camera models' ``unproject`` (base.py and the model files)."""
        if model == SPHERICAL:
            lon = p[2] + (u + 0.5) / p[0] * (p[3] - p[2])
            lat = p[5] - (v + 0.5) / p[1] * (p[5] - p[4])
            cl = math.cos(lat)
            ok = lat >= -math.pi / 2 - 1e-12 and lat <= math.pi / 2 + 1e-12
            return cl * math.sin(lon), -math.sin(lat), cl * math.cos(lon), ok
        mx = (u - p[2]) / p[0]
        my = (v - p[3]) / p[1]
        if model == PINHOLE:
            n = math.sqrt(max(mx * mx + my * my + 1.0, _TINY))
            return mx / n, my / n, 1.0 / n, math.isfinite(mx)
        if model == OPENCV or model == MEI:
            x, y, ok = _undistort(mx, my, p[4], p[5], p[6], p[7], p[8], p[9], stop)
            r2 = x * x + y * y
            if model == OPENCV:
                ok = ok and r2 < p[9]
                n = math.sqrt(max(r2 + 1.0, _TINY))
                return x / n, y / n, 1.0 / n, ok
            xi = p[10]
            disc = 1.0 + (1.0 - xi * xi) * r2
            ok = ok and disc >= 0 and r2 < p[9]
            factor = (xi + math.sqrt(max(max(disc, 0.0), _TINY))) / (1.0 + r2)
            rz = factor - xi
            ok = ok and rz > -p[11] and rz >= p[12]
            return factor * x, factor * y, rz, ok
        if model == EUCM:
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
        # FISHEYE624
        if p[18] != 0.0:
            xr, yr = mx, my
            res = 0.0
            for _ in range(NEWTON_ITERS):
                fu, fv, a, b, c, d = _tangential(p[10], p[11], p[12], p[13], p[14], p[15], xr, yr)
                det = a * d - b * c
                if not abs(det) > _TINY:
                    det = _TINY
                ru, rv = mx - fu, my - fv
                xr, yr = xr + (d * ru - b * rv) / det, yr + (a * rv - c * ru) / det
                res = abs(ru) + abs(rv)
                if res <= stop:
                    break
            ok = res <= _NEWTON_TOL * (1.0 + abs(mx) + abs(my))
        else:
            xr, yr, ok = mx, my, math.isfinite(mx)
        rd = math.sqrt(max(xr * xr + yr * yr, _TINY))
        lim = p[16]
        if p[19] != 0.0:
            th = rd
            ok_t = math.isfinite(rd)
        else:
            th = _interp(rd, r_tab, tab)
            res = 0.0
            for _ in range(NEWTON_ITERS):
                f, df = _theta_poly(p, th)
                res = abs(f - rd)
                ta = th
                th = min(max(th - (f - rd) / df, 0.0), lim)
                if res <= stop_t or (ta >= lim and f < rd):
                    break
            ok_t = res <= _NEWTON_TOL * (1.0 + rd)
        s = math.sin(th) / rd
        return xr * s, yr * s, math.cos(th), ok and ok_t and th <= p[17] + 1e-9

    @_jit
    def _exact_map_kernel(model, p, tab, r_tab, R, pix, W, H, ue, ve, valid, rays):
        n = pix.shape[0]
        stop = 0.0
        stop_t = 0.0
        if model == OPENCV or model == MEI or model == FISHEYE624:
            # the batch's Newton stop (newton2d: 4 eps (1 + max |tu| + |tv|); the theta solve: 4 eps (1 + max rd))
            mxs = 0.0
            for i in range(n):
                s = abs((pix[i, 0] - p[2]) / p[0]) + abs((pix[i, 1] - p[3]) / p[1])
                if s > mxs:
                    mxs = s
            stop = 4.0 * _EPS * (1.0 + mxs)
            stop_t = stop  # |(xr, yr)| <= |xr| + |yr| ~ the same bound
        for i in range(n):
            rx, ry, rz, ok = _unproject(model, p, tab, r_tab, pix[i, 0], pix[i, 1], stop, stop_t)
            ok = ok and math.isfinite(rx) and math.isfinite(ry) and math.isfinite(rz)
            if not ok:
                rx, ry, rz = 0.0, 0.0, 1.0
            valid[i] = ok
            rays[i, 0] = rx
            rays[i, 1] = ry
            rays[i, 2] = rz
            x = R[0, 0] * rx + R[0, 1] * ry + R[0, 2] * rz
            y = R[1, 0] * rx + R[1, 1] * ry + R[1, 2] * rz
            z = R[2, 0] * rx + R[2, 1] * ry + R[2, 2] * rz
            nn = max(math.sqrt(x * x + y * y + z * z), 1e-12)
            x, y, z = x / nn, y / nn, z / nn
            ue[i] = W * (math.atan2(x, z) / (2.0 * math.pi) + 0.5) - 0.5
            ve[i] = H * (0.5 - math.asin(min(max(-y, -1.0), 1.0)) / math.pi) - 0.5

    @_jit
    def _optics_tail_kernel(x, gains, shot, read, draws, lut, lin_limit, fix):
        """x (N, 3) float32 in place: times gains, plus noise lut[draws] sqrt(shot max(x, 0) + read),
        then clip to [0, 1] and the sRGB curve of lenscope.colour.srgb_oetf (float32 throughout)."""
        n = x.shape[0]
        zero = np.float32(0.0)
        one = np.float32(1.0)
        expo = np.float32(1.0 / 2.4)
        a = np.float32(1.055)
        b = np.float32(0.055)
        c = np.float32(12.92)
        k = 0
        for i in range(n):
            for ch in range(3):
                y = x[i, ch] * gains[ch]
                sig = max(y, zero) * shot + read
                y = lut[draws[k]] * math.sqrt(sig) + y
                k += 1
                y = min(max(y, zero), one)
                if y <= lin_limit:
                    out = y * c
                else:
                    out = a * (y ** expo) - b
                if y >= one:
                    out = out + fix
                x[i, ch] = out


if AVAILABLE:
    @_jit
    def _scale_rows_kernel(r):
        """r (N, 3) float32 in place: r * (1 / max(|r|, 1e-12)) (the lattice rays' renormalisation)."""
        one = np.float32(1.0)
        lo = np.float32(1e-12)
        for i in range(r.shape[0]):
            x, y, z = r[i, 0], r[i, 1], r[i, 2]
            inv = one / max(np.float32(math.sqrt(x * x + y * y + z * z)), lo)
            r[i, 0] = x * inv
            r[i, 1] = y * inv
            r[i, 2] = z * inv

    @_jit
    def _normalise_chw_kernel(rgb, mean, std, out):
        """out[c, i, j] = (rgb[i, j, c] - mean[c]) / std[c] (float32)."""
        h, w = rgb.shape[0], rgb.shape[1]
        for c in range(3):
            m, s = mean[c], std[c]
            for i in range(h):
                for j in range(w):
                    out[c, i, j] = (rgb[i, j, c] - m) / s


def normalise_rows(r: np.ndarray) -> np.ndarray:
    """Unit rows of a float32 (..., 3) array, in place (``r * (1 / max(|r|, 1e-12))``)."""
    _scale_rows_kernel(r.reshape(-1, 3))
    return r


def normalise_chw(rgb: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``((rgb - mean) / std).transpose(2, 0, 1)`` as a contiguous float32 (3, h, w) array."""
    out = np.empty((3,) + rgb.shape[:2], dtype=np.float32)
    _normalise_chw_kernel(np.ascontiguousarray(rgb, dtype=np.float32), mean, std, out)
    return out


def exact_map(camera, R: np.ndarray, pix: np.ndarray, W: int, H: int):
    """The fused twin of ``resample._exact_map``: ``(ue, ve, valid, cam_rays)`` (float64, bool,
    float64 (N, 3) with (0, 0, 1) where invalid) at pixel coordinates ``pix`` (..., 2); None when
    numba is missing or the camera's model is not one of the kernel's."""
    if not AVAILABLE:
        return None
    spec = camera_params(camera)
    if spec is None:
        return None
    model, p, tab, r_tab = spec
    shape = pix.shape[:-1]
    flat = np.ascontiguousarray(pix, dtype=np.float64).reshape(-1, 2)
    n = flat.shape[0]
    ue, ve = np.empty(n), np.empty(n)
    valid = np.empty(n, dtype=np.bool_)
    rays = np.empty((n, 3))
    _exact_map_kernel(model, p, tab, r_tab, np.ascontiguousarray(R, dtype=np.float64), flat, float(W), float(H),
                      ue, ve, valid, rays)
    return ue.reshape(shape), ve.reshape(shape), valid.reshape(shape), rays.reshape(*shape, 3)


def optics_tail(x: np.ndarray, gains: np.ndarray, shot: float, read: float, draws: np.ndarray, lut: np.ndarray,
                lin_limit: np.float32, fix: np.float32) -> np.ndarray:
    """In place on the float32 (H, W, 3) ``x``; see the kernel. Returns ``x``."""
    _optics_tail_kernel(x.reshape(-1, 3), np.ascontiguousarray(gains, dtype=np.float32), np.float32(shot),
                        np.float32(read), draws, lut, np.float32(lin_limit), np.float32(fix))
    return x
