"""Lateral chromatic aberration and vignetting in one compiled pass (numba), bit for bit :mod:`.optics`'s
``lateral_ca`` (OpenCV 4.10's fixed-point ``warpAffine``) followed by ``vignetting``.
"""

from __future__ import annotations

import math

import numpy as np

from lenscope.train.engine import _kernels

if _kernels.AVAILABLE:
    @_kernels.jit_inline
    def _warp_sample(x, c, i, j, ya, yb, wy, xa, xb, wx):
        """cv2.warpAffine's INTER_LINEAR sample of channel c of x for output pixel (i, j) of a
        separable warp: source rows ``ya[i]``, ``yb[i]`` and columns ``xa[j]``, ``xb[j]`` (reflected
        into the image), fractions ``wy[i]``, ``wx[j]`` (k / 32); OpenCV's table weights
        (:func:`._kernels.table_weights`), the four products summed left to right in float32."""
        w0, w1, w2, w3 = _kernels.table_weights(wx[j], wy[i])
        return x[ya[i], xa[j], c] * w0 + x[ya[i], xb[j], c] * w1 + x[yb[i], xa[j], c] * w2 + x[yb[i], xb[j], c] * w3

    @_kernels.jit
    def _ca_vignette_kernel(x, rya, ryb, rwy, rxa, rxb, rwx, bya, byb, bwy, bxa, bxb, bwx, rz, strength, one_minus,
                            lo, hi, gain, out):
        """out (H, W, 3) float32: red and blue of x warped as cv2.warpAffine does (``r*``, ``b*``:
        each plane's source rows, row fractions, columns and column fractions, :func:`_warp_taps`),
        green as it is, times the cos^4 vignetting gain of ``rz`` (the rays' z) when ``gain``:
        ``optics.lateral_ca`` and ``optics.vignetting``'s float32 arithmetic (clip to [lo, hi], c^2,
        (c^2 s) c^2 + (1 - s)) in one pass. ``out`` must not be ``x``. (The taps are separate
        arguments: numba types a tuple of arrays in Python, ~0.2 ms a call.)"""
        h, w = rz.shape
        for i in range(h):
            for j in range(w):
                r = _warp_sample(x, 0, i, j, rya, ryb, rwy, rxa, rxb, rwx)
                b = _warp_sample(x, 2, i, j, bya, byb, bwy, bxa, bxb, bwx)
                g = x[i, j, 1]
                if gain:
                    c = rz[i, j]
                    if c < lo:
                        c = lo
                    if c > hi:
                        c = hi
                    c = c * c
                    f = c * strength
                    f = f * c
                    f = f + one_minus
                    r, g, b = r * f, g * f, b * f
                out[i, j, 0] = r
                out[i, j, 1] = g
                out[i, j, 2] = b


if _kernels.AVAILABLE:
    @_kernels.jit_inline
    def _reflect(k, n):
        """cv2's BORDER_REFLECT of an index into [0, n) (``-1 -> 0``, ``n -> n - 1``)."""
        if k < 0:
            k = -k - 1
        elif k >= n:
            k = 2 * n - k - 1
        return min(max(k, 0), n - 1)

    @_kernels.jit
    def _warp_taps_kernel(m0, m2, m4, m5, ya, yb, wy, xa, xb, wx):
        """The taps of :func:`_warp_taps` from the inverse's scale ``m0``, ``m4`` and shift ``m2``, ``m5``."""
        f = np.float32(1.0 / 32.0)
        H, W = ya.shape[0], xa.shape[0]
        x0 = np.int64(np.rint(m2 * 1024.0))
        for j in range(W):
            X = (x0 + 16 + np.int64(np.rint(m0 * np.float64(j) * 1024.0))) >> 5
            xa[j], xb[j], wx[j] = _reflect(X >> 5, W), _reflect((X >> 5) + 1, W), np.float32(X & 31) * f
        for i in range(H):
            Y = (np.int64(np.rint((m4 * np.float64(i) + m5) * 1024.0)) + 16) >> 5
            ya[i], yb[i], wy[i] = _reflect(Y >> 5, H), _reflect((Y >> 5) + 1, H), np.float32(Y & 31) * f


def _warp_taps(scale: float, H: int, W: int) -> tuple[np.ndarray, ...]:
    """cv2.warpAffine's taps for ``getRotationMatrix2D(centre, 0, scale)`` as (rows, rows + 1, row
    fractions, columns, columns + 1, column fractions): its inverse as warpAffine computes it, the
    fixed-point positions ``(round(X0 2^10) + 16 + round(dx x 2^10)) >> 5`` (1/32 px, rounded half
    to even as ``saturate_cast<int>``), split into pixel and fraction; taps reflected. The warp is
    separable (no rotation), so a row's and a column's positions are shared by all its pixels."""
    import cv2

    m = [float(v) for v in cv2.getRotationMatrix2D(((W - 1) / 2.0, (H - 1) / 2.0), 0.0, scale).ravel()]
    d = m[0] * m[4] - m[1] * m[3]
    d = 1.0 / d if d != 0 else 0.0
    a11, a22 = m[4] * d, m[0] * d
    m[0], m[1], m[3], m[4] = a11, m[1] * -d, m[3] * -d, a22
    m[2], m[5] = -m[0] * m[2] - m[1] * m[5], -m[3] * m[2] - m[4] * m[5]
    if m[1] != 0.0 or m[3] != 0.0:
        raise ValueError("the CA warp must be a pure scale")
    ya, yb, xa, xb = (np.empty(n, dtype=np.int64) for n in (H, H, W, W))
    wy, wx = np.empty(H, dtype=np.float32), np.empty(W, dtype=np.float32)
    _warp_taps_kernel(m[0], m[2], m[4], m[5], ya, yb, wy, xa, xb, wx)
    return ya, yb, wy, xa, xb, wx


def ca_vignette(x: np.ndarray, ca: float, rays: np.ndarray, strength: float) -> np.ndarray:
    """``optics.vignetting(optics.lateral_ca(x, ca), rays, strength)`` of a float32 (H, W, 3) C array in
    one pass, bit-identical (OpenCV 4.10's fixed-point warpAffine; tests/train/test_kernels.py);
    ``ca > 0``, ``strength <= 0``: the CA alone. A new array."""
    H, W = x.shape[:2]
    f32 = np.float32
    rz = rays[..., 2]
    if rz.dtype != f32:  # float32 first, as optics.vignetting
        rz = rz.astype(f32)
    out = np.empty(x.shape, dtype=f32)
    _ca_vignette_kernel(x, *_warp_taps(1.0 + ca, H, W), *_warp_taps(1.0 - ca, H, W), rz, f32(strength),
                        f32(1.0 - strength), f32(math.cos(math.radians(80.0))), f32(1.0), bool(strength > 0), out)
    return out
