"""Fused per-pixel kernels of the tuple engine (numba; the numpy code they replace stays the reference).

- :func:`optics_tail`: white balance and exposure gains, Poisson-Gaussian noise from a normal
  quantile table indexed by 16-bit random draws, clip and the float32 sRGB curve;
- the solid-angle weights, the row and ImageNet normalisations, the zeroing outside the valid area,
  Eq. 1's covisibility passes and the optics' CA + vignetting merge, bit-identical to numpy.

The camera maps and the whole-view pass of the resampler are in
:mod:`lenscope.train.engine.resample.fused`. ``AVAILABLE`` is False when numba does not import;
callers then take the numpy path.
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


#: the sRGB exponent as the float32 curve uses it (``np.float32(1 / 2.4)``), in float64
SRGB_EXPO = float(np.float32(1.0 / 2.4))
_POW_BITS = 12  #: mantissa bits indexing the pow table (2 x 32 KiB of float64)
_POW_MID = 0.5 + (np.arange(1 << _POW_BITS) + 0.5) / (2 << _POW_BITS)  #: bin centres of m in [0.5, 1)
#: tables of :func:`_srgb_pow`: 1 / centre, centre^a, 2^(a e) for e = -30..1, the binomial series of
#: (1 + t)^a to t^3 (|t| <= 2^-13: the next term is below 1e-17 relative)
POW_INV = 1.0 / _POW_MID
POW_C = _POW_MID ** SRGB_EXPO
POW_E2 = np.array([2.0 ** (SRGB_EXPO * e) for e in range(-30, 2)])
_co = [1.0]
for _k in range(1, 4):
    _co.append(_co[-1] * (SRGB_EXPO - (_k - 1)) / _k)
POW_SERIES = np.array(_co)
del _co, _k

if AVAILABLE:
    _jit = _nb.njit(cache=True, nogil=True, error_model="numpy")
    _jit_inline = _nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")

    @_jit_inline
    def table_weights(ax, ay):
        """OpenCV's INTER_LINEAR table weights ``(1 - a_y)(1 - a_x), (1 - a_y) a_x, a_y (1 - a_x),
        a_y a_x`` for float32 fractions in 1/32 steps (exact in float32): the bilinear weights of
        every lookup here that reproduces cv2.remap / cv2.warpAffine."""
        one = np.float32(1.0)
        return (one - ay) * (one - ax), (one - ay) * ax, ay * (one - ax), ay * ax

    from numba.core import types as _types
    from numba.core.extending import intrinsic as _intrinsic

    @_intrinsic
    def _f32_bits(typingctx, x):
        """The IEEE bits of a float32 as uint32 (a bitcast)."""
        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], context.get_value_type(_types.uint32))
        return _types.uint32(_types.float32), codegen

    @_intrinsic
    def _bits_f32(typingctx, x):
        """The float32 of IEEE bits (a bitcast)."""
        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], context.get_value_type(_types.float32))
        return _types.float32(_types.uint32), codegen

    @_jit
    def _srgb_pow(y, inv, c, e2, co):
        """``y ** float32(1 / 2.4)`` for a float32 y in [2^-30, 1], correctly rounded to float32.

        y = m 2^e (m in [0.5, 1)); m^a = c_j (1 + t)^a with c_j the a-th power of the centre of m's
        bin of width 2^-13 and |t| <= 2^-13 (binomial series to t^3), times 2^(a e); float64
        throughout (relative error < 1e-15) and one rounding to float32. Checked exhaustively over
        every float32 of the sRGB curve's power branch against the correctly rounded float64 pow
        (tests/train/test_kernels.py). libm's ``powf`` (the numpy / previous kernel's power) is
        within 1 ulp and off the correctly rounded value on 0.065 % of them; ~3x cheaper."""
        m, j, e = _pow_split(y)
        return _pow_finish(m, inv[j], e2[e + 30] * c[j], co[0], co[1], co[2], co[3])

    @_jit_inline
    def _pow_split(y):
        """:func:`_srgb_pow`'s split of y: (m in [0.5, 1) as float64, the table index j, the exponent e)."""
        b = _f32_bits(y)
        e = np.int64(b >> np.uint32(23)) - 126
        j = np.int64((b >> np.uint32(11)) & np.uint32(4095))  # the top _POW_BITS mantissa bits
        return np.float64(_bits_f32((b & np.uint32(0x7FFFFF)) | np.uint32(0x3F000000))), j, e

    @_jit_inline
    def _pow_finish(m, inv_j, scale, c0, c1, c2, c3):
        """:func:`_srgb_pow` from m, ``inv[j]`` and ``e2[e + 30] c[j]``: the series and one rounding."""
        t = m * inv_j - 1.0
        p = ((c3 * t + c2) * t + c1) * t + c0
        return np.float32(scale * p)

    @_jit_inline
    def _noise_block(v, d, o, g, z, lut, shot, read):
        """Values ``v[o:o + 24]`` in place: times the gains ``g`` (24, the channels' pattern), plus the
        noise ``lut[d[o + t]] sqrt(shot max(x, 0) + read)``, clipped to [0, 1]; ``z`` scratch (24)."""
        zero = np.float32(0.0)
        one = np.float32(1.0)
        for t in range(24):
            z[t] = lut[d[o + t]]
        for t in range(24):
            y = v[o + t] * g[t]
            sig = max(y, zero) * shot + read
            y = z[t] * math.sqrt(sig) + y
            v[o + t] = min(max(y, zero), one)

    @_jit_inline
    def _srgb_block(v, o, mm, ti, sc, lin_limit, fix, pinv, pc, pe2, c0, c1, c2, c3):
        """Values ``v[o:o + 24]`` (in [0, 1]) in place: the sRGB curve, the power by :func:`_srgb_pow`'s
        two halves (the table reads of the block first, into the scratch ``mm``, ``ti``, ``sc``)."""
        one = np.float32(1.0)
        a = np.float32(1.055)
        b = np.float32(0.055)
        c = np.float32(12.92)
        for t in range(24):
            y = v[o + t]
            m, j, e = _pow_split(y if y > lin_limit else lin_limit)  # (the linear branch's values unused)
            mm[t], ti[t], sc[t] = m, pinv[j], pe2[e + 30] * pc[j]
        for t in range(24):
            y = v[o + t]
            out = a * _pow_finish(mm[t], ti[t], sc[t], c0, c1, c2, c3) - b
            if y <= lin_limit:
                out = y * c
            if y >= one:
                out = out + fix
            v[o + t] = out

    @_jit
    def _optics_tail_kernel(x, gains, shot, read, draws, lut, lin_limit, fix, pinv, pc, pe2, pco):
        """x (N, 3) float32 in place: times gains, plus noise lut[draws] sqrt(shot max(x, 0) + read),
        then clip to [0, 1] and the sRGB curve of lenscope.colour.srgb_oetf (float32 throughout; the
        power by :func:`_srgb_pow`, correctly rounded).

        Two passes over the flat values in blocks of 24 (8 pixels; the last values padded into one
        more block): a block's table reads first (the noise variates; the power's split and tables),
        then its arithmetic in fixed-length branch-free loops the compiler vectorises, ~30 % faster
        than value by value and the same operations on every value."""
        f = x.reshape(-1)
        n = f.shape[0]
        nblk, r = n // 24, n % 24
        g = np.empty(24, dtype=np.float32)
        for t in range(24):
            g[t] = gains[t % 3]
        z = np.empty(24, dtype=np.float32)
        last = np.zeros(24, dtype=np.float32)  # the values past the whole blocks, padded
        last_d = np.zeros(24, dtype=draws.dtype)
        for t in range(r):
            last[t], last_d[t] = f[24 * nblk + t], draws[24 * nblk + t]
        for blk in range(nblk):
            _noise_block(f, draws, 24 * blk, g, z, lut, shot, read)
        _noise_block(last, last_d, 0, g, z, lut, shot, read)
        mm, ti, sc = np.empty(24), np.empty(24), np.empty(24)
        c0, c1, c2, c3 = pco[0], pco[1], pco[2], pco[3]
        for blk in range(nblk):
            _srgb_block(f, 24 * blk, mm, ti, sc, lin_limit, fix, pinv, pc, pe2, c0, c1, c2, c3)
        _srgb_block(last, 0, mm, ti, sc, lin_limit, fix, pinv, pc, pe2, c0, c1, c2, c3)
        for t in range(r):
            f[24 * nblk + t] = last[t]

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


def optics_tail(x: np.ndarray, gains: np.ndarray, shot: float, read: float, draws: np.ndarray, lut: np.ndarray,
                lin_limit: np.float32, fix: np.float32) -> np.ndarray:
    """In place on the float32 (H, W, 3) ``x``; see the kernel. Returns ``x``."""
    _optics_tail_kernel(x.reshape(-1, 3), np.ascontiguousarray(gains, dtype=np.float32), np.float32(shot),
                        np.float32(read), draws, lut, np.float32(lin_limit), np.float32(fix),
                        POW_INV, POW_C, POW_E2, POW_SERIES)
    return x


if AVAILABLE:
    @_jit
    def _pow_reference_mismatches(bits_lo, bits_hi, expo, inv, c, e2, co):
        """Over the float32s with bits in [bits_lo, bits_hi]: how many :func:`_srgb_pow` values and
        how many libm ``powf`` values differ from the correctly rounded ``float32(float64(y) ** expo)``."""
        mine = 0
        libm = 0
        e32 = np.float32(expo)
        for bb in range(bits_lo, bits_hi + 1):
            y = _bits_f32(np.uint32(bb))
            ref = np.float32(np.float64(y) ** expo)
            if _srgb_pow(y, inv, c, e2, co) != ref:
                mine += 1
            if y ** e32 != ref:
                libm += 1
        return mine, libm


if AVAILABLE:
    @_jit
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

    @_jit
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

    @_jit
    def _weights_scale_kernel(area, good, scale, lo, hi):
        """In place: area * scale where good, else lo; then clipped to [lo, hi] (float32)."""
        h, w = area.shape
        for i in range(h):
            for j in range(w):
                x = area[i, j] * scale if good[i, j] else lo
                area[i, j] = min(max(x, lo), hi)


def solid_angle_weights(rays: np.ndarray, valid: np.ndarray, clip: tuple[float, float]) -> np.ndarray:
    """The fused twin of ``tuples.solid_angle_weights`` (bit-identical; tests/train/test_kernels.py)."""
    r = np.ascontiguousarray(rays, dtype=np.float32)
    v = np.ascontiguousarray(valid, dtype=np.bool_)
    h, w = v.shape
    area = np.empty((h, w), dtype=np.float32)
    good = np.empty((h, w), dtype=np.bool_)
    ng = _solid_angle_kernel(r, v, bool(v.all()), area, good)
    if ng == 0:
        return np.ones((h, w), dtype=np.float32)
    scale = np.float32(area.size / float(area.sum(dtype=np.float64)))
    _weights_scale_kernel(area, good, scale, np.float32(clip[0]), np.float32(clip[1]))
    return area


if AVAILABLE:
    @_jit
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


if AVAILABLE:
    @_jit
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
                w0, w1, w2, w3 = table_weights(ax, ay)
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


if AVAILABLE:
    @_jit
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


if AVAILABLE:
    @_jit
    def _zero_outside_kernel(x, valid):
        """x (N, C) in place: rows where not valid set to 0."""
        for i in range(valid.shape[0]):
            if not valid[i]:
                for c in range(x.shape[1]):
                    x[i, c] = 0


def zero_outside(x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``x[~valid] = 0`` in place (x (h, w[, C]) C-contiguous, valid (h, w) bool): one pass, no index arrays."""
    if AVAILABLE and x.flags.c_contiguous:
        _zero_outside_kernel(x.reshape(valid.size, -1), np.ascontiguousarray(valid, dtype=np.bool_).reshape(-1))
    else:
        x[~valid] = 0
    return x


if AVAILABLE:
    @_jit
    def _covis_points_kernel(rays, depth, mask, Ri, ti, Rj, tj, Y, ny):
        """The valid pixels of view i (row-major, as ``rays[mask]``) in view j's frame:
        ``Y = R_j^T ((R_i (d r) + t_i) - t_j)`` and ``|Y|`` (float64; ``covis_online``'s arithmetic,
        ``rotate_rows``'s operation order). Returns the number of points."""
        h, w = mask.shape
        k = 0
        for a in range(h):
            for b in range(w):
                if not mask[a, b]:
                    continue
                d = np.float64(depth[a, b])
                p0 = np.float64(rays[a, b, 0]) * d
                p1 = np.float64(rays[a, b, 1]) * d
                p2 = np.float64(rays[a, b, 2]) * d
                x0 = (Ri[0, 0] * p0 + Ri[0, 1] * p1 + Ri[0, 2] * p2) + ti[0]
                x1 = (Ri[1, 0] * p0 + Ri[1, 1] * p1 + Ri[1, 2] * p2) + ti[1]
                x2 = (Ri[2, 0] * p0 + Ri[2, 1] * p1 + Ri[2, 2] * p2) + ti[2]
                x0 = x0 - tj[0]
                x1 = x1 - tj[1]
                x2 = x2 - tj[2]
                y0 = Rj[0, 0] * x0 + Rj[1, 0] * x1 + Rj[2, 0] * x2
                y1 = Rj[0, 1] * x0 + Rj[1, 1] * x1 + Rj[2, 1] * x2
                y2 = Rj[0, 2] * x0 + Rj[1, 2] * x1 + Rj[2, 2] * x2
                Y[k, 0] = y0
                Y[k, 1] = y1
                Y[k, 2] = y2
                ny[k] = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
                k += 1
        return k

    @_jit
    def _dot3_einsum(r, v, u, y0, y1, y2):
        """``np.einsum("ij,ij->i")`` of one ray (as float64) with (y0, y1, y2): numpy's SIMD
        sum of the three products, (p0 + p2) + p1."""
        return (np.float64(r[v, u, 0]) * y0 + np.float64(r[v, u, 2]) * y2) + np.float64(r[v, u, 1]) * y1

    @_jit
    def _covis_count_kernel(Y, ny, pix, okp, rays, mask, depth, gate, abs_tol, rel_tol):
        """How many points ``Y`` (projected by view j's camera to ``pix``, ``okp``) pass the test of
        ``covis_online.directional_covisibility``: the nearest valid ray of j within the gate (the
        projection's rounded pixel, else the best of its 3x3 neighbourhood, first maximum in row order)
        and the depth agreement. The same float64 arithmetic as the numpy path."""
        h, w = mask.shape
        n = Y.shape[0]
        count = 0
        for k in range(n):
            nk = ny[k]
            if not (okp[k] and nk > 1e-9):
                continue
            pu, pv = pix[k, 0], pix[k, 1]
            if not (math.isfinite(pu) and math.isfinite(pv) and abs(pu) < 1e7 and abs(pv) < 1e7):
                continue
            qu = min(max(np.int64(np.rint(pu)), 0), w - 1)
            qv = min(max(np.int64(np.rint(pv)), 0), h - 1)
            s = max(nk, 1e-12)
            y0, y1, y2 = Y[k, 0] / s, Y[k, 1] / s, Y[k, 2] / s
            bu, bv = qu, qv
            best = _dot3_einsum(rays, qv, qu, y0, y1, y2) if mask[qv, qu] else -2.0
            if best < gate:
                for dv in range(-1, 2):
                    cv = min(max(qv + dv, 0), h - 1)
                    for du in range(-1, 2):
                        cu = min(max(qu + du, 0), w - 1)
                        c = _dot3_einsum(rays, cv, cu, y0, y1, y2) if mask[cv, cu] else -2.0
                        if c > best:
                            best, bu, bv = c, cu, cv
            if not best >= gate:
                continue
            dq = np.float64(depth[bv, bu])
            if abs(nk - dq) <= abs_tol + rel_tol * dq:
                count += 1
        return count


def covis_points(rays: np.ndarray, depth: np.ndarray, mask: np.ndarray, Ri: np.ndarray, ti: np.ndarray,
                 Rj: np.ndarray, tj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(Y, |Y|)``: the valid pixels of view i (``rays``, ``depth``, ``mask``; pose ``Ri, ti``) in the
    frame of view j (pose ``Rj, tj``), float64 (n, 3) and (n,), bit-identical to ``covis_online``'s numpy."""
    m = np.ascontiguousarray(mask, dtype=np.bool_)
    n = int(np.count_nonzero(m))
    Y, ny = np.empty((n, 3)), np.empty(n)
    f64 = np.float64
    _covis_points_kernel(np.ascontiguousarray(rays), np.ascontiguousarray(depth), m,
                         np.ascontiguousarray(Ri, dtype=f64), np.ascontiguousarray(ti, dtype=f64),
                         np.ascontiguousarray(Rj, dtype=f64), np.ascontiguousarray(tj, dtype=f64), Y, ny)
    return Y, ny


def covis_count(Y: np.ndarray, ny: np.ndarray, pix: np.ndarray, ok: np.ndarray, rays: np.ndarray, mask: np.ndarray,
                depth: np.ndarray, gate: float, abs_tol: float, rel_tol: float) -> int:
    """The number of points of ``Y`` covisible in view j (``rays``, ``mask``, ``depth``); see the kernel."""
    return int(_covis_count_kernel(Y, ny, np.ascontiguousarray(pix, dtype=np.float64),
                                   np.ascontiguousarray(ok, dtype=np.bool_).reshape(-1),
                                   np.ascontiguousarray(rays), np.ascontiguousarray(mask, dtype=np.bool_),
                                   np.ascontiguousarray(depth), float(gate), float(abs_tol),
                                   float(rel_tol)))


if AVAILABLE:
    @_jit_inline
    def _warp_sample(x, c, i, j, ya, yb, wy, xa, xb, wx):
        """cv2.warpAffine's INTER_LINEAR sample of channel c of x for output pixel (i, j) of a
        separable warp: source rows ``ya[i]``, ``yb[i]`` and columns ``xa[j]``, ``xb[j]`` (reflected
        into the image), fractions ``wy[i]``, ``wx[j]`` (k / 32); OpenCV's table weights
        (:func:`table_weights`), the four products summed left to right in float32."""
        w0, w1, w2, w3 = table_weights(wx[j], wy[i])
        return x[ya[i], xa[j], c] * w0 + x[ya[i], xb[j], c] * w1 + x[yb[i], xa[j], c] * w2 + x[yb[i], xb[j], c] * w3

    @_jit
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


if AVAILABLE:
    @_jit_inline
    def _reflect(k, n):
        """cv2's BORDER_REFLECT of an index into [0, n) (``-1 -> 0``, ``n -> n - 1``)."""
        if k < 0:
            k = -k - 1
        elif k >= n:
            k = 2 * n - k - 1
        return min(max(k, 0), n - 1)

    @_jit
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
