"""The exact map of the resampler, compiled: pixel -> camera ray -> panorama frame -> equirect pixel.

:func:`exact_map` evaluates every camera model's ``unproject`` (the scalar kernels of
:mod:`lenscope.camera_models.compiled`, the Newton inverses included), rotates the rays into the
panorama frame and maps them to equirect pixel coordinates, in blocks of points: the same arithmetic
as :func:`lenscope.train.engine.resample.lattice._exact_map_numpy` (tests/train/test_kernels.py
compares them model by model). :func:`eval_batch` is the one compiled copy of these maps that the
lattice and view passes (:mod:`.lattice_pass`, :mod:`.view_pass`) call; :func:`camera_params` gives them a camera's kernel
parameters.

``lenscope.train.engine._kernels.AVAILABLE`` is False when numba does not import; callers then
take the numpy path.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from lenscope.train.engine import _kernels

#: points :func:`eval_batch` takes through each stage together
_BLOCK = 16
_EPS = float(np.finfo(np.float64).eps)


def camera_params(camera) -> tuple[int, np.ndarray, np.ndarray, np.ndarray] | None:
    """(model id, float64 parameters, table, table step) of a camera (its ``kernel_params``, the id
    as the kernels' int), or None when numba is missing or the kernels do not know its model (the
    caller takes the numpy path).

    The arrays are shared between calls for equal cameras (read them, never write them): a view's
    camera meets every kernel several times, and a Fisheye624's table costs a few hundred us."""
    if not _kernels.AVAILABLE:
        return None
    if type(camera).__hash__ is None:  # an unhashable camera type: no cache
        return _camera_params(camera)
    return _cached_params(camera)


@functools.lru_cache(maxsize=64)
def _cached_params(camera):
    spec = _camera_params(camera)
    if spec is not None:
        for a in spec[1:]:
            a.setflags(write=False)
    return spec


def _camera_params(camera):
    kernel_params = getattr(camera, "kernel_params", None)  # (an object that is no camera model: None)
    spec = kernel_params() if kernel_params is not None else None
    if spec is None:
        return None
    model, p, tab, tab_step = spec
    return int(model), p, tab, tab_step


if _kernels.AVAILABLE:
    from lenscope.camera_models.compiled import FISHEYE624, MEI, OPENCV, unproject_block
    from lenscope.train.engine._kernels import jit, jit_inline

    # Cephes' atan (S. L. Moshier): range reduction to |x| <= 0.66 and a (4, 5) rational, relative
    # error ~2e-16; with the division of atan2 a few ulp, ~3x cheaper than libm's atan2 and asin
    _AP = (-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
           -1.228866684490136173410e2, -6.485021904942025371773e1)
    _AQ = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
           4.853903996359136964868e2, 1.945506571482613964425e2)
    _MOREBITS = 6.123233995736765886130e-17
    _INV_2PI = 0.5 / math.pi
    _INV_PI = 1.0 / math.pi
    _T3P8 = 2.41421356237309504880

    @jit_inline
    def _atan_pos(x):
        """atan(x) for x >= 0 (Cephes' reduction and rational)."""
        if x > _T3P8:
            y0, more, x = 0.5 * math.pi, _MOREBITS, -1.0 / x
        elif x > 0.66:
            y0, more, x = 0.25 * math.pi, 0.5 * _MOREBITS, (x - 1.0) / (x + 1.0)
        else:
            y0, more = 0.0, 0.0
        z = x * x
        num = (((_AP[0] * z + _AP[1]) * z + _AP[2]) * z + _AP[3]) * z + _AP[4]
        den = ((((z + _AQ[0]) * z + _AQ[1]) * z + _AQ[2]) * z + _AQ[3]) * z + _AQ[4]
        return y0 + ((x * (z * num / den) + x) + more)

    @jit_inline
    def _atan2(y, x):
        """atan2(y, x) in (-pi, pi] from :func:`_atan_pos` (finite inputs; atan2(0, 0) = 0)."""
        ay, ax = abs(y), abs(x)
        if ax == 0.0 and ay == 0.0:
            t = 0.0
        elif ay <= ax:
            t = _atan_pos(ay / ax)
        else:
            t = 0.5 * math.pi - _atan_pos(ax / ay)
        if x < 0.0:
            t = math.pi - t
        return -t if y < 0.0 else t

    @jit
    def eval_batch(model, p, tab, r_tab, R, W, H, px, py, n, stop, ue, ve, valid, rays):
        """The exact map at the first ``n`` pixels (``px``, ``py``): the camera ray ((0, 0, 1) where
        invalid), rotated by R into the panorama frame, as equirect pixel coordinates (``ue``, ``ve``),
        with ``valid`` and the camera-frame ``rays``. The one compiled copy of the camera maps every
        kernel calls. Points go in blocks of ``_BLOCK``, each stage (the unprojection and each of its
        Newton steps, the rotation, each atan2) over the whole block before the next: independent
        chains the core overlaps, where one point's chain alone is latency-bound (a Fisheye624 point
        1.7x faster, OpenCV and Mei 1.4x, the others 1.1-1.2x); every point's arithmetic is a
        one-point evaluation's, op for op."""
        B = _BLOCK
        u, v = np.empty(B), np.empty(B)
        rx, ry, rz = np.empty(B), np.empty(B), np.empty(B)
        ok = np.empty(B, dtype=np.bool_)
        act = np.empty(B, dtype=np.bool_)
        f = np.empty((5, B))
        X, Y, Z, A = f[0], f[1], f[2], f[3]  # (the unprojection's scratch rows, free again after it)
        for b0 in range(0, n, B):
            m = min(B, n - b0)
            for l in range(m):
                u[l], v[l] = px[b0 + l], py[b0 + l]
            unproject_block(model, p, tab, r_tab, u, v, m, stop, rx, ry, rz, ok, f, act)
            for l in range(m):
                o = ok[l] and math.isfinite(rx[l]) and math.isfinite(ry[l]) and math.isfinite(rz[l])
                if not o:
                    rx[l], ry[l], rz[l] = 0.0, 0.0, 1.0
                k = b0 + l
                valid[k] = o
                rays[k, 0], rays[k, 1], rays[k, 2] = rx[l], ry[l], rz[l]
                X[l] = R[0, 0] * rx[l] + R[0, 1] * ry[l] + R[0, 2] * rz[l]
                Y[l] = R[1, 0] * rx[l] + R[1, 1] * ry[l] + R[1, 2] * rz[l]
                Z[l] = R[2, 0] * rx[l] + R[2, 1] * ry[l] + R[2, 2] * rz[l]
            for l in range(m):
                A[l] = _atan2(X[l], Z[l])
            for l in range(m):
                ue[b0 + l] = W * (A[l] * _INV_2PI + 0.5) - 0.5
            # (atan2 is scale-free: the rotated ray needs no normalising; asin(-y) of the unit ray
            # is atan2(-y, |(x, z)|), better conditioned near the poles)
            for l in range(m):
                A[l] = _atan2(-Y[l], math.sqrt(X[l] * X[l] + Z[l] * Z[l]))
            for l in range(m):
                ve[b0 + l] = H * (0.5 - A[l] * _INV_PI) - 0.5

    @jit
    def _exact_map_kernel(model, p, tab, r_tab, R, pix, W, H, ue, ve, valid, rays):
        n = pix.shape[0]
        stop = 0.0
        if model == OPENCV or model == MEI or model == FISHEYE624:
            # the batch's Newton stop (newton2d: 4 eps (1 + max |tu| + |tv|); the theta solve: 4 eps (1 + max rd))
            mxs = 0.0
            for i in range(n):
                s = abs((pix[i, 0] - p[2]) / p[0]) + abs((pix[i, 1] - p[3]) / p[1])
                if s > mxs:
                    mxs = s
            stop = 4.0 * _EPS * (1.0 + mxs)
        eval_batch(model, p, tab, r_tab, R, W, H, pix[:, 0], pix[:, 1], n, stop, ue, ve, valid, rays)


def exact_map(camera, R: np.ndarray, pix: np.ndarray, W: int, H: int):
    """The fused twin of ``resample.lattice._exact_map``: ``(ue, ve, valid, cam_rays)`` (float64, bool,
    float64 (N, 3) with (0, 0, 1) where invalid) at pixel coordinates ``pix`` (..., 2); None when
    numba is missing or the camera's model is not one of the kernel's."""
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

