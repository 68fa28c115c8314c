"""The optics tail in one compiled pass (numba): gains, Poisson-Gaussian noise, clip and the sRGB curve.

:func:`optics_tail` applies white balance and exposure gains, Poisson-Gaussian noise from a normal
quantile table indexed by 16-bit random draws, the clip to [0, 1] and the float32 sRGB curve of
:func:`lenscope.colour.srgb_oetf`, bit for bit the float32 numpy chain of :mod:`.optics`
(tests/train/test_kernels.py), the curve's power correctly rounded (:func:`_srgb_pow`).
"""

from __future__ import annotations

import math

import numpy as np

from lenscope.train.engine import _kernels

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

if _kernels.AVAILABLE:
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

    @_kernels.jit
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

    @_kernels.jit_inline
    def _pow_split(y):
        """:func:`_srgb_pow`'s split of y: (m in [0.5, 1) as float64, the table index j, the exponent e)."""
        b = _f32_bits(y)
        e = np.int64(b >> np.uint32(23)) - 126
        j = np.int64((b >> np.uint32(11)) & np.uint32(4095))  # the top _POW_BITS mantissa bits
        return np.float64(_bits_f32((b & np.uint32(0x7FFFFF)) | np.uint32(0x3F000000))), j, e

    @_kernels.jit_inline
    def _pow_finish(m, inv_j, scale, c0, c1, c2, c3):
        """:func:`_srgb_pow` from m, ``inv[j]`` and ``e2[e + 30] c[j]``: the series and one rounding."""
        t = m * inv_j - 1.0
        p = ((c3 * t + c2) * t + c1) * t + c0
        return np.float32(scale * p)

    @_kernels.jit_inline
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

    @_kernels.jit_inline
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

    @_kernels.jit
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


def optics_tail(x: np.ndarray, gains: np.ndarray, shot: float, read: float, draws: np.ndarray, lut: np.ndarray,
                lin_limit: np.float32, fix: np.float32) -> np.ndarray:
    """In place on the float32 (H, W, 3) ``x``; see the kernel. Returns ``x``."""
    _optics_tail_kernel(x.reshape(-1, 3), np.ascontiguousarray(gains, dtype=np.float32), np.float32(shot),
                        np.float32(read), draws, lut, np.float32(lin_limit), np.float32(fix),
                        POW_INV, POW_C, POW_E2, POW_SERIES)
    return x


if _kernels.AVAILABLE:
    @_kernels.jit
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
