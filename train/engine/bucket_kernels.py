"""The bucket resize of a view's geometry in compiled passes (numba), bit for bit :mod:`.buckets`'
OpenCV + numpy path: rays bilinear and renormalised, depth, mask and validity nearest.
"""

from __future__ import annotations

import math

import numpy as np

from lenscope.train.engine import _kernels

if _kernels.AVAILABLE:
    @_kernels.jit
    def _divide_rows_kernel(r):
        """r (N, 3) float32 in place: r / max(sqrt(x x + y y + z z), 1e-12) (``buckets.resize_rays``'s arithmetic)."""
        lo = np.float32(1e-12)
        for i in range(r.shape[0]):
            x, y, z = r[i, 0], r[i, 1], r[i, 2]
            n = max(np.float32(math.sqrt(np.float32(np.float32(x * x + y * y) + z * z))), lo)
            r[i, 0] = x / n
            r[i, 1] = y / n
            r[i, 2] = z / n


def divide_rows(r: np.ndarray) -> np.ndarray:
    """Unit rows of a C-contiguous float32 (..., 3) array, in place, by division (``r / max(|r|, 1e-12)``)."""
    _divide_rows_kernel(r.reshape(-1, 3))
    return r


if _kernels.AVAILABLE:
    @_kernels.jit
    def _bucket_kernel(rays, depth, mask, valid, ix, iy, ju, jv, o_rays, o_depth, o_mask, o_valid):
        """A native view's rays, depth, mask and validity in a bucket (h, w), in one pass.

        Rays: ``cv2.remap(INTER_LINEAR, BORDER_REPLICATE)`` at the bucket map's positions in its
        1/32 px fixed point (``ix`` per bucket column, ``iy`` per row; OpenCV's table weights, taps
        clamped into the image, products summed left to right in float32), then
        :func:`_divide_rows_kernel`'s renormalisation; depth, mask and validity at the nearest pixel
        (column ``ju``, row ``jv``), depth 0 outside the mask."""
        H, W = mask.shape
        h, w = o_mask.shape
        s32, lo, zero = np.float32(1.0 / 32.0), np.float32(1e-12), np.float32(0.0)
        cxa, cxb = np.empty(w, dtype=np.int64), np.empty(w, dtype=np.int64)
        cax = np.empty(w, dtype=np.float32)
        for j in range(w):  # the map is separable: each column's taps and fraction once
            sx = ix[j] >> 5
            cax[j] = np.float32(ix[j] & 31) * s32
            cxa[j], cxb[j] = min(max(sx, 0), W - 1), min(max(sx + 1, 0), W - 1)
        for i in range(h):
            sy = iy[i] >> 5
            ay = np.float32(iy[i] & 31) * s32
            ya, yb = min(max(sy, 0), H - 1), min(max(sy + 1, 0), H - 1)
            vi = jv[i]
            for j in range(w):
                xa, xb, ax = cxa[j], cxb[j], cax[j]
                w0, w1, w2, w3 = _kernels.table_weights(ax, ay)
                x = rays[ya, xa, 0] * w0 + rays[ya, xb, 0] * w1 + rays[yb, xa, 0] * w2 + rays[yb, xb, 0] * w3
                y = rays[ya, xa, 1] * w0 + rays[ya, xb, 1] * w1 + rays[yb, xa, 1] * w2 + rays[yb, xb, 1] * w3
                z = rays[ya, xa, 2] * w0 + rays[ya, xb, 2] * w1 + rays[yb, xa, 2] * w2 + rays[yb, xb, 2] * w3
                n = max(np.float32(math.sqrt(np.float32(np.float32(x * x + y * y) + z * z))), lo)
                o_rays[i, j, 0] = x / n
                o_rays[i, j, 1] = y / n
                o_rays[i, j, 2] = z / n
                uj = ju[j]
                m = mask[vi, uj]
                o_mask[i, j] = m
                o_depth[i, j] = depth[vi, uj] if m else zero
                o_valid[i, j] = valid[vi, uj]


def bucket_geometry(rays: np.ndarray, depth: np.ndarray, mask: np.ndarray, valid: np.ndarray, ix: np.ndarray,
                    iy: np.ndarray, ju: np.ndarray, jv: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(rays, depth, mask, valid)`` of a native view (float32 (H, W, 3), float32, bool, bool) in the
    bucket whose fixed-point bilinear positions are ``ix`` (w,), ``iy`` (h,) and nearest pixels
    ``ju`` (w,), ``jv`` (h,) (int64); see the kernel."""
    h, w = len(iy), len(ix)
    o_rays = np.empty((h, w, 3), dtype=np.float32)
    o_depth = np.empty((h, w), dtype=np.float32)
    o_mask = np.empty((h, w), dtype=np.bool_)
    o_valid = np.empty((h, w), dtype=np.bool_)
    _bucket_kernel(rays, depth, mask, valid, ix, iy, ju, jv, o_rays, o_depth, o_mask, o_valid)
    return o_rays, o_depth, o_mask, o_valid
