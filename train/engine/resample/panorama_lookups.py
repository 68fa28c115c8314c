"""The resampler's compiled panorama lookups (numba), bit for bit OpenCV's.

- :func:`nearest`, :func:`nearest_flat`: ``cv2.remap``'s INTER_NEAREST of float32 maps (the depth
  and the nearest labels);
- :func:`gather_rows`: a row range of a view's RGB, each pixel the box mean of its four 2x samples'
  bilinear lookups (``cv2.remap`` INTER_LINEAR, BORDER_CONSTANT 0, of the fixed-point maps, then
  ``cv2.resize`` INTER_AREA), the taps of a sparse view's pixels prefetched a few pixels ahead;
- :func:`gather_centres`: one bilinear lookup per pixel (the albedo at its centre);
- :func:`lookup2`: the 2x lookup and box mean of whole maps (the view pass's RGB, tested alone).

:mod:`.view_pass` computes the maps these read. ``lenscope.train.engine._kernels.AVAILABLE`` is
False without numba; the callers then take the numpy + OpenCV path.
"""

from __future__ import annotations

import numpy as np

from lenscope.train.engine import _kernels

#: pixels ahead whose panorama taps the lookups prefetch (of all four 2x samples in a sparse view's
#: RGB, of the centre in the albedo's) (measured: 8 takes a 518 px Fisheye624 view's lookups from
#: 12 to 8.6 ms, 4 to 16 do as well; the four samples rather than the two of one column, a rotated
#: equirect view's 10 % faster)
AHEAD = 8

if _kernels.AVAILABLE:
    from llvmlite import ir as _ir
    from numba.core import cgutils as _cgutils
    from numba.core import types as _types
    from numba.core.extending import intrinsic as _intrinsic

    @_intrinsic
    def _prefetch(typingctx, arr, i, j):
        """A hint that ``arr[i, j]`` (its first channel when 3-D) will be read soon (LLVM's prefetch,
        read, high locality); it changes no value. The wide views' panorama lookups are scattered
        along curves that the hardware prefetcher does not follow."""
        def codegen(context, builder, signature, args):
            aryty = signature.args[0]
            ary = context.make_array(aryty)(context, builder, args[0])
            idx = [args[1], args[2]] + [context.get_constant(_types.intp, 0)] * (aryty.ndim - 2)
            ptr = _cgutils.get_item_pointer(context, builder, aryty, ary, idx, wraparound=False)
            i8p, i32 = _ir.IntType(8).as_pointer(), _ir.IntType(32)
            fn = _cgutils.get_or_insert_function(builder.module, _ir.FunctionType(_ir.VoidType(), [i8p, i32, i32, i32]),
                                                 "llvm.prefetch.p0i8")
            builder.call(fn, [builder.bitcast(ptr, i8p), i32(0), i32(3), i32(1)])
            return context.get_dummy_value()
        return _types.void(arr, _types.intp, _types.intp), codegen


if _kernels.AVAILABLE:
    @_kernels.jit
    def nearest(img, X, Y):
        """The padded panorama's value at the pixel nearest (X, Y), rounded to float32 first (the
        maps' precision) and then to even, as cv2.remap's INTER_NEAREST with float32 maps (an exact
        tie, e.g. an unrotated equirect view, picks the same pixel), edges replicated."""
        yi, xi = _nearest_pix(img.shape[0], img.shape[1], X, Y)
        return img[yi, xi]

    @_kernels.jit
    def nearest_flat(hp, wp, X, Y):
        """The row-major index of :func:`nearest`'s pixel in an (hp, wp) image."""
        yi, xi = _nearest_pix(hp, wp, X, Y)
        return yi * wp + xi

    @_kernels.jit
    def _nearest_pix(hp, wp, X, Y):
        """(row, column) of :func:`nearest`'s pixel in an (hp, wp) image."""
        xi = min(max(int(np.rint(np.float32(X))), 0), wp - 1)
        yi = min(max(int(np.rint(np.float32(Y))), 0), hp - 1)
        return yi, xi

    @_kernels.jit
    def to_fixed(X):
        """A map value in cv2.convertMaps(float32 map, CV_16SC2)'s 1/32 px fixed point: rounded to
        float32, times 32, rounded to even."""
        return int(np.rint(np.float32(X) * np.float32(32.0)))

    @_kernels.jit_inline
    def _tap(img, x, y, c):
        """``img[y, x, c]``, 0 outside the image (cv2's BORDER_CONSTANT with value 0)."""
        if 0 <= x < img.shape[1] and 0 <= y < img.shape[0]:
            return img[y, x, c]
        return np.float32(0.0)

    @_kernels.jit_inline
    def _bilinear3_edge(img, ix, iy):
        """:func:`_bilinear3` where a tap falls outside the image (taps outside read 0)."""
        sx, sy = ix >> 5, iy >> 5
        z = np.float32(0.0)
        if sx >= img.shape[1] or sx + 1 < 0 or sy >= img.shape[0] or sy + 1 < 0:
            return z, z, z
        s32 = np.float32(1.0 / 32.0)
        w0, w1, w2, w3 = _kernels.table_weights(np.float32(ix & 31) * s32, np.float32(iy & 31) * s32)
        t0 = (_tap(img, sx, sy, 0) * w0 + _tap(img, sx + 1, sy, 0) * w1 + _tap(img, sx, sy + 1, 0) * w2
              + _tap(img, sx + 1, sy + 1, 0) * w3)
        t1 = (_tap(img, sx, sy, 1) * w0 + _tap(img, sx + 1, sy, 1) * w1 + _tap(img, sx, sy + 1, 1) * w2
              + _tap(img, sx + 1, sy + 1, 1) * w3)
        t2 = (_tap(img, sx, sy, 2) * w0 + _tap(img, sx + 1, sy, 2) * w1 + _tap(img, sx, sy + 1, 2) * w2
              + _tap(img, sx + 1, sy + 1, 2) * w3)
        return t0, t1, t2

    @_kernels.jit_inline
    def _prefetch_samples(img, qix, qiy, r, x):
        """Prefetch the bilinear taps of output pixel ``x``'s four 2x samples (rows ``r``, ``r + 1`` of
        ``qix``, ``qiy``) that lie inside ``img``."""
        hp, wp = img.shape[0], img.shape[1]
        for s in range(4):
            rs, cs = r + (s >> 1), 2 * x + (s & 1)
            sx, sy = qix[rs, cs] >> 5, qiy[rs, cs] >> 5
            if 0 <= sx < wp - 1 and 0 <= sy < hp - 1:
                _prefetch(img, sy, sx)
                _prefetch(img, sy + 1, sx)

    @_kernels.jit_inline
    def _bilinear3(img, ix, iy):
        """cv2.remap's INTER_LINEAR of a float32 (H, W, 3) image at the fixed-point position (ix, iy)
        (1/32 px) with BORDER_CONSTANT 0, bit for bit: OpenCV's table weights
        (``_kernels.table_weights``), the four products summed left to right in float32."""
        sx, sy = ix >> 5, iy >> 5
        if sx < 0 or sy < 0 or sx + 1 >= img.shape[1] or sy + 1 >= img.shape[0]:
            return _bilinear3_edge(img, ix, iy)
        s32 = np.float32(1.0 / 32.0)
        w0, w1, w2, w3 = _kernels.table_weights(np.float32(ix & 31) * s32, np.float32(iy & 31) * s32)
        t0 = img[sy, sx, 0] * w0 + img[sy, sx + 1, 0] * w1 + img[sy + 1, sx, 0] * w2 + img[sy + 1, sx + 1, 0] * w3
        t1 = img[sy, sx, 1] * w0 + img[sy, sx + 1, 1] * w1 + img[sy + 1, sx, 1] * w2 + img[sy + 1, sx + 1, 1] * w3
        t2 = img[sy, sx, 2] * w0 + img[sy, sx + 1, 2] * w1 + img[sy + 1, sx, 2] * w2 + img[sy + 1, sx + 1, 2] * w3
        return t0, t1, t2

    @_kernels.jit
    def gather_rows(img, qix, qiy, y0, y1, out, ahead):
        """out[y0:y1] (float32, 3 channels): each pixel the box mean of its four 2x samples' bilinear
        lookups (:func:`_bilinear3`), the samples' fixed-point positions in ``qix``, ``qiy`` (row
        ``2 (y - y0) + dy``, column ``2 x + dx``); summed in cv2.resize(INTER_AREA)'s order. Row by row,
        as cv2.remap walks its maps (the panorama is read along its rows), the taps of the pixel
        ``ahead`` to the right prefetched (0: none)."""
        z, q = np.float32(0.0), np.float32(0.25)
        w = out.shape[1]
        for y in range(y0, y1):
            r = 2 * (y - y0)
            for x in range(w):
                if ahead and x + ahead < w:  # the taps of a pixel a few ahead, all four samples
                    _prefetch_samples(img, qix, qiy, r, x + ahead)
                a0, a1, a2 = _bilinear3(img, qix[r, 2 * x], qiy[r, 2 * x])
                t0, t1, t2 = _bilinear3(img, qix[r, 2 * x + 1], qiy[r, 2 * x + 1])
                a0, a1, a2 = a0 + t0, a1 + t1, a2 + t2
                t0, t1, t2 = _bilinear3(img, qix[r + 1, 2 * x], qiy[r + 1, 2 * x])
                a0, a1, a2 = a0 + t0, a1 + t1, a2 + t2
                t0, t1, t2 = _bilinear3(img, qix[r + 1, 2 * x + 1], qiy[r + 1, 2 * x + 1])
                out[y, x, 0] = (z + (a0 + t0)) * q
                out[y, x, 1] = (z + (a1 + t1)) * q
                out[y, x, 2] = (z + (a2 + t2)) * q

    @_kernels.jit
    def gather_centres(img, qix, qiy, y0, y1, out):
        """One bilinear lookup per pixel of a float32 (H, W, 3) image at the fixed-point (1/32 px)
        positions ``qix``, ``qiy`` (y1 - y0, w) of rows ``y0 .. y1`` of ``out`` (h, w, 3): the
        albedo at each pixel's centre, bit for bit ``cv2.remap`` of that map."""
        w = out.shape[1]
        hp, wp = img.shape[0], img.shape[1]
        for y in range(y0, y1):
            r = y - y0
            for x in range(w):
                if x + AHEAD < w:  # a pixel a few ahead: its taps, two rows of the panorama
                    sx, sy = qix[r, x + AHEAD] >> 5, qiy[r, x + AHEAD] >> 5
                    if 0 <= sx < wp - 1 and 0 <= sy < hp - 1:
                        _prefetch(img, sy, sx)
                        _prefetch(img, sy + 1, sx)
                out[y, x, 0], out[y, x, 1], out[y, x, 2] = _bilinear3(img, qix[r, x], qiy[r, x])


def lookup2(img: np.ndarray, map_xy: np.ndarray, map_frac: np.ndarray) -> np.ndarray:
    """The 2x lookup of a float32 (H, W, 3) image through fixed-point maps (``map_xy`` (2h, 2w, 2)
    int16, ``map_frac`` (2h, 2w) uint16, ``cv2.convertMaps``' CV_16SC2 pair), reduced by its 2x2
    box mean: (h, w, 3) float32, bit for bit ``cv2.resize(cv2.remap(img, map_xy, map_frac,
    INTER_LINEAR, BORDER_CONSTANT 0), (w, h), INTER_AREA)`` in one pass without the 2x image."""
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.float32:
        raise ValueError(f"img must be float32 (H, W, 3), got {img.dtype} {img.shape}")
    if map_xy.shape[:2] != map_frac.shape or map_xy.shape[2:] != (2,) or map_frac.shape[0] % 2 or map_frac.shape[1] % 2:
        raise ValueError(f"maps must be (2h, 2w, 2) and (2h, 2w), got {map_xy.shape} and {map_frac.shape}")
    out = np.empty((map_frac.shape[0] // 2, map_frac.shape[1] // 2, 3), dtype=np.float32)
    frac = map_frac.astype(np.int64)
    qix = map_xy[..., 0].astype(np.int64) * 32 + (frac & 31)
    qiy = map_xy[..., 1].astype(np.int64) * 32 + (frac >> 5)
    gather_rows(np.ascontiguousarray(img), qix, qiy, 0, out.shape[0], out, 0)
    return out
