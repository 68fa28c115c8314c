"""The per-view finishing passes (numba), bit for bit their numpy twins: Eq. 2's solid-angle weights,
the rays' and the ImageNet normalisations, the zeroing outside the valid area and the tuple
scale's centre distances (tests/train/test_kernels.py).
"""

from __future__ import annotations

import math

import numpy as np

from lenscope.train.engine import _kernels

if _kernels.AVAILABLE:
    @_kernels.jit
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

    @_kernels.jit
    def _normalise_chw_kernel(rgb, mean, std, out):
        """out[c, i, j] = (rgb[i, j, c] - mean[c]) / std[c] (float32)."""
        h, w = rgb.shape[0], rgb.shape[1]
        m0, m1, m2 = mean[0], mean[1], mean[2]
        s0, s1, s2 = std[0], std[1], std[2]
        for i in range(h):  # one pass over the interleaved input, three planes out
            for j in range(w):
                out[0, i, j] = (rgb[i, j, 0] - m0) / s0
                out[1, i, j] = (rgb[i, j, 1] - m1) / s1
                out[2, i, j] = (rgb[i, j, 2] - m2) / s2


def normalise_rows(r: np.ndarray) -> np.ndarray:
    """Unit rows of a float32 (..., 3) array, in place (``r * (1 / max(|r|, 1e-12))``)."""
    _scale_rows_kernel(r.reshape(-1, 3))
    return r


def normalise_chw(rgb: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``((rgb - mean) / std).transpose(2, 0, 1)`` as a contiguous float32 (3, h, w) array."""
    out = np.empty((3,) + rgb.shape[:2], dtype=np.float32)
    _normalise_chw_kernel(np.ascontiguousarray(rgb, dtype=np.float32), mean, std, out)
    return out


if _kernels.AVAILABLE:
    @_kernels.jit
    def _masked_diff(r, i0, j0, i1, j1, i2, j2, c, ok_hi, ok_lo, has_hi, has_lo, n):
        """``((r[1] - r[0]) ok_hi + (r[0] - r[2]) ok_lo) / n`` of channel c at the pixel ``(i0, j0)``, its
        next ``(i1, j1)`` and previous ``(i2, j2)`` neighbours along one axis, the terms present at
        the image's edge only (the numpy reference's masked differences, its operation order)."""
        acc = np.float32(0.0)
        if has_hi:
            acc = acc + (r[i1, j1, c] - r[i0, j0, c]) * ok_hi
        if has_lo:
            acc = acc + (r[i0, j0, c] - r[i2, j2, c]) * ok_lo
        return acc / n

    @_kernels.jit
    def _solid_angle_kernel(r, v, all_valid, area, good):
        """|d_u r x d_v r| per pixel of float32 rays r (h, w, 3) (``tuples.solid_angle_weights``'s
        arithmetic, float32, the same operation order: np.gradient when every pixel is valid, else
        the masked one-sided/central differences); area 0 where not ``good`` (valid, area > 0).
        Returns the count of good pixels."""
        h, w = v.shape
        zero = np.float32(0.0)
        one = np.float32(1.0)
        half = np.float32(0.5)  # np.gradient's central difference / 2, the same value as * 0.5
        ng = 0
        for i in range(h):
            # np.gradient's neighbours and scale along the rows
            iu, idn, sv = (i - 1, i + 1, half) if 0 < i < h - 1 else ((0, 1, one) if i == 0 else (h - 2, h - 1, one))
            if all_valid and 0 < i < h - 1:
                # the row's inner pixels: central differences both ways, a branch-free loop
                for j in range(1, w - 1):
                    a0 = (r[i, j + 1, 0] - r[i, j - 1, 0]) * half
                    a1 = (r[i, j + 1, 1] - r[i, j - 1, 1]) * half
                    a2 = (r[i, j + 1, 2] - r[i, j - 1, 2]) * half
                    b0 = (r[i + 1, j, 0] - r[i - 1, j, 0]) * half
                    b1 = (r[i + 1, j, 1] - r[i - 1, j, 1]) * half
                    b2 = (r[i + 1, j, 2] - r[i - 1, j, 2]) * half
                    cx = a1 * b2 - a2 * b1
                    cy = a2 * b0 - a0 * b2
                    cz = a0 * b1 - a1 * b0
                    # float32 sqrt: the same correctly rounded value as math.sqrt's via float64
                    sq = np.sqrt(np.float32(np.float32(cx * cx + cy * cy) + cz * cz))
                    ok = sq > zero
                    good[i, j] = ok
                    area[i, j] = sq if ok else zero
                    ng += np.int64(ok)
            for j in range(w):
                inner = 0 < j < w - 1 and 0 < i < h - 1
                if all_valid and inner:
                    continue
                if all_valid:
                    jl, jr, su = (j - 1, j + 1, half) if 0 < j < w - 1 else ((0, 1, one) if j == 0 else (w - 2, w - 1, one))
                    a0 = (r[i, jr, 0] - r[i, jl, 0]) * su
                    a1 = (r[i, jr, 1] - r[i, jl, 1]) * su
                    a2 = (r[i, jr, 2] - r[i, jl, 2]) * su
                    b0 = (r[idn, j, 0] - r[iu, j, 0]) * sv
                    b1 = (r[idn, j, 1] - r[iu, j, 1]) * sv
                    b2 = (r[idn, j, 2] - r[iu, j, 2]) * sv
                elif inner and v[i, j] and v[i, j - 1] and v[i, j + 1] and v[i - 1, j] and v[i + 1, j]:
                    # every neighbour valid: both masked terms, weight 1 each, over 2 (the reference's
                    # sum of one-sided differences; the sign of a zero never reaches the area, a square)
                    a0 = ((r[i, j + 1, 0] - r[i, j, 0]) + (r[i, j, 0] - r[i, j - 1, 0])) * half
                    a1 = ((r[i, j + 1, 1] - r[i, j, 1]) + (r[i, j, 1] - r[i, j - 1, 1])) * half
                    a2 = ((r[i, j + 1, 2] - r[i, j, 2]) + (r[i, j, 2] - r[i, j - 1, 2])) * half
                    b0 = ((r[i + 1, j, 0] - r[i, j, 0]) + (r[i, j, 0] - r[i - 1, j, 0])) * half
                    b1 = ((r[i + 1, j, 1] - r[i, j, 1]) + (r[i, j, 1] - r[i - 1, j, 1])) * half
                    b2 = ((r[i + 1, j, 2] - r[i, j, 2]) + (r[i, j, 2] - r[i - 1, j, 2])) * half
                else:
                    vij = v[i, j]
                    hr, hl, hd, hu = j < w - 1, j > 0, i < h - 1, i > 0
                    okr = one if (hr and vij and v[i, j + 1]) else zero
                    okl = one if (hl and v[i, j - 1] and vij) else zero
                    okd = one if (hd and vij and v[i + 1, j]) else zero
                    oku = one if (hu and v[i - 1, j] and vij) else zero
                    nu = max(okr + okl, one)
                    nv = max(okd + oku, one)
                    a0 = _masked_diff(r, i, j, i, j + 1, i, j - 1, 0, okr, okl, hr, hl, nu)
                    a1 = _masked_diff(r, i, j, i, j + 1, i, j - 1, 1, okr, okl, hr, hl, nu)
                    a2 = _masked_diff(r, i, j, i, j + 1, i, j - 1, 2, okr, okl, hr, hl, nu)
                    b0 = _masked_diff(r, i, j, i + 1, j, i - 1, j, 0, okd, oku, hd, hu, nv)
                    b1 = _masked_diff(r, i, j, i + 1, j, i - 1, j, 1, okd, oku, hd, hu, nv)
                    b2 = _masked_diff(r, i, j, i + 1, j, i - 1, j, 2, okd, oku, hd, hu, nv)
                cx = a1 * b2 - a2 * b1
                cy = a2 * b0 - a0 * b2
                cz = a0 * b1 - a1 * b0
                s = np.float32(math.sqrt(np.float32(np.float32(cx * cx + cy * cy) + cz * cz)))
                ok = v[i, j] and s > zero
                good[i, j] = ok
                if ok:
                    area[i, j] = s
                    ng += 1
                else:
                    area[i, j] = zero
        return ng

    @_kernels.jit
    def _weights_scale_kernel(area, good, scale, lo, hi):
        """In place: area * scale where good, else lo; then clipped to [lo, hi] (float32)."""
        h, w = area.shape
        for i in range(h):
            for j in range(w):
                x = area[i, j] * scale if good[i, j] else lo
                area[i, j] = min(max(x, lo), hi)


def solid_angle_area(rays: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """``(area, good, n_good)`` of :func:`lenscope.train.engine.tuples.solid_angle_weights`: |d_u r x d_v r|
    per pixel of the rays (h, w, 3) (float32, 0 where not good), ``good`` (valid and area > 0) and
    its count; see the kernel."""
    r = np.ascontiguousarray(rays, dtype=np.float32)
    v = np.ascontiguousarray(valid, dtype=np.bool_)
    area = np.empty(v.shape, dtype=np.float32)
    good = np.empty(v.shape, dtype=np.bool_)
    n_good = _solid_angle_kernel(r, v, bool(v.all()), area, good)
    return area, good, int(n_good)


def normalise_weights(area: np.ndarray, good: np.ndarray, clip: tuple[float, float]) -> np.ndarray:
    """:func:`solid_angle_area`'s area normalised to mean 1 over all pixels, the pixels not ``good`` at
    the lower clip, clipped to ``clip`` (float32, in place; needs a good pixel)."""
    scale = np.float32(area.size / float(area.sum(dtype=np.float64)))
    _weights_scale_kernel(area, good, scale, np.float32(clip[0]), np.float32(clip[1]))
    return area


if _kernels.AVAILABLE:
    @_kernels.jit
    def _centre_distance_kernel(rays, depth, mask, a, tt, out):
        """``sqrt(max(d (d + 2 <r, a>) + tt, 0))`` of the masked pixels, row-major into ``out``
        (``tuples.tuple_scale``'s float32 arithmetic and order). Returns their count."""
        h, w = mask.shape
        two, zero = np.float32(2.0), np.float32(0.0)
        n = 0
        for i in range(h):
            for j in range(w):
                if mask[i, j]:
                    d = depth[i, j]
                    q = rays[i, j, 0] * a[0] + rays[i, j, 1] * a[1] + rays[i, j, 2] * a[2]
                    out[n] = np.sqrt(max(d * (d + two * q) + tt, zero))
                    n += 1
        return n


def centre_distances(rays: np.ndarray, depth: np.ndarray, mask: np.ndarray, a: np.ndarray, tt: np.float32) -> np.ndarray:
    """float32 distances of a view's masked points to the tuple origin (see the kernel), row-major."""
    out = np.empty(mask.size, dtype=np.float32)
    n = _centre_distance_kernel(np.ascontiguousarray(rays, dtype=np.float32), np.ascontiguousarray(depth, dtype=np.float32),
                                np.ascontiguousarray(mask, dtype=np.bool_), a, np.float32(tt), out)
    return out[:n]


if _kernels.AVAILABLE:
    @_kernels.jit
    def _zero_outside_kernel(x, valid):
        """x (N, C) in place: rows where not valid set to 0."""
        for i in range(valid.shape[0]):
            if not valid[i]:
                for c in range(x.shape[1]):
                    x[i, c] = 0


def zero_outside(x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``x[~valid] = 0`` in place (x (h, w[, C]) C-contiguous, valid (h, w) bool): one pass, no index arrays."""
    if _kernels.AVAILABLE and x.flags.c_contiguous:
        _zero_outside_kernel(x.reshape(valid.size, -1), np.ascontiguousarray(valid, dtype=np.bool_).reshape(-1))
    else:
        x[~valid] = 0
    return x
