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
_POW_BITS = 8  #: mantissa bits indexing the pow table
_POW_MID = 0.5 + (np.arange(1 << _POW_BITS) + 0.5) / (2 << _POW_BITS)  #: bin centres of m in [0.5, 1)
#: tables of :func:`_srgb_pow`: 1 / centre, centre^a, 2^(a e) for e = -30..1, the binomial series of (1 + t)^a
POW_INV = 1.0 / _POW_MID
POW_C = _POW_MID ** SRGB_EXPO
POW_E2 = np.array([2.0 ** (SRGB_EXPO * e) for e in range(-30, 2)])
_co = [1.0]
for _k in range(1, 7):
    _co.append(_co[-1] * (SRGB_EXPO - (_k - 1)) / _k)
POW_SERIES = np.array(_co)
del _co, _k

if AVAILABLE:
    _jit = _nb.njit(cache=True, nogil=True, error_model="numpy")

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
        bin of width 2^-9 and |t| <= 2^-9 (binomial series to t^6), times 2^(a e); float64
        throughout (relative error < 1e-15) and one rounding to float32. Checked exhaustively over
        every float32 of the sRGB curve's power branch against the correctly rounded float64 pow
        (tests/train/test_kernels.py). libm's ``powf`` (the numpy / previous kernel's power) is
        within 1 ulp and off the correctly rounded value on 0.065 % of them; ~3x cheaper."""
        b = _f32_bits(y)
        e = np.int64(b >> np.uint32(23)) - 126
        j = np.int64((b >> np.uint32(15)) & np.uint32(255))
        m = np.float64(_bits_f32((b & np.uint32(0x7FFFFF)) | np.uint32(0x3F000000)))
        t = m * inv[j] - 1.0
        p = co[6]
        for k in range(5, -1, -1):
            p = p * t + co[k]
        return np.float32(e2[e + 30] * c[j] * p)

    @_jit
    def _optics_tail_kernel(x, gains, shot, read, draws, lut, lin_limit, fix, pinv, pc, pe2, pco):
        """x (N, 3) float32 in place: times gains, plus noise lut[draws] sqrt(shot max(x, 0) + read),
        then clip to [0, 1] and the sRGB curve of lenscope.colour.srgb_oetf (float32 throughout; the
        power by :func:`_srgb_pow`, correctly rounded)."""
        n = x.shape[0]
        zero = np.float32(0.0)
        one = np.float32(1.0)
        a = np.float32(1.055)
        b = np.float32(0.055)
        c = np.float32(12.92)
        # two passes (gains + noise + clip, then the curve): each loop body stays small enough for
        # the compiler to schedule well, ~30 % faster than one pass, the same values
        k = 0
        for i in range(n):
            for ch in range(3):
                y = x[i, ch] * gains[ch]
                sig = max(y, zero) * shot + read
                y = lut[draws[k]] * math.sqrt(sig) + y
                k += 1
                x[i, ch] = min(max(y, zero), one)
        for i in range(n):
            for ch in range(3):
                y = x[i, ch]
                if y <= lin_limit:
                    out = y * c
                else:
                    out = a * _srgb_pow(y, pinv, pc, pe2, pco) - b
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
    def _solid_angle_kernel(r, v, all_valid, area, good):
        """|d_u r x d_v r| per pixel of float32 rays r (h, w, 3) (``tuples.solid_angle_weights``'s
        arithmetic, float32, the same operation order: np.gradient when every pixel is valid, else
        the masked one-sided/central differences); area 0 where not ``good`` (valid, area > 0).
        Returns the count of good pixels."""
        h, w = v.shape
        zero = np.float32(0.0)
        one = np.float32(1.0)
        two = np.float32(2.0)
        ng = 0
        a = np.empty(3, dtype=np.float32)
        b = np.empty(3, dtype=np.float32)
        for i in range(h):
            for j in range(w):
                if all_valid:
                    for c in range(3):
                        if j == 0:
                            a[c] = r[i, 1, c] - r[i, 0, c]
                        elif j == w - 1:
                            a[c] = r[i, w - 1, c] - r[i, w - 2, c]
                        else:
                            a[c] = (r[i, j + 1, c] - r[i, j - 1, c]) / two
                        if i == 0:
                            b[c] = r[1, j, c] - r[0, j, c]
                        elif i == h - 1:
                            b[c] = r[h - 1, j, c] - r[h - 2, j, c]
                        else:
                            b[c] = (r[i + 1, j, c] - r[i - 1, j, c]) / two
                else:
                    okr = np.float32(1.0) if (j < w - 1 and v[i, j] and v[i, j + 1]) else zero
                    okl = np.float32(1.0) if (j > 0 and v[i, j - 1] and v[i, j]) else zero
                    okd = np.float32(1.0) if (i < h - 1 and v[i, j] and v[i + 1, j]) else zero
                    oku = np.float32(1.0) if (i > 0 and v[i - 1, j] and v[i, j]) else zero
                    nu = max(okr + okl, one)
                    nv = max(okd + oku, one)
                    for c in range(3):
                        acc = zero
                        if j < w - 1:
                            acc = acc + (r[i, j + 1, c] - r[i, j, c]) * okr
                        if j > 0:
                            acc = acc + (r[i, j, c] - r[i, j - 1, c]) * okl
                        a[c] = acc / nu
                        acc = zero
                        if i < h - 1:
                            acc = acc + (r[i + 1, j, c] - r[i, j, c]) * okd
                        if i > 0:
                            acc = acc + (r[i, j, c] - r[i - 1, j, c]) * oku
                        b[c] = acc / nv
                cx = a[1] * b[2] - a[2] * b[1]
                cy = a[2] * b[0] - a[0] * b[2]
                cz = a[0] * b[1] - a[1] * b[0]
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
    @_jit
    def _ca_vignette_kernel(x, red, blue, rz, strength, one_minus, lo, hi, gain, out):
        """out (H, W, 3) float32 = (red, x's green, blue) times the cos^4 vignetting gain of ``rz`` (the
        rays' z) when ``gain``: ``optics.lateral_ca``'s merge and ``optics.vignetting``'s float32
        arithmetic (clip to [lo, hi], c^2, (c^2 s) c^2 + (1 - s)) in one pass; ``out`` may be ``x``."""
        h, w = rz.shape
        for i in range(h):
            for j in range(w):
                r, g, b = red[i, j], x[i, j, 1], blue[i, j]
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


def ca_vignette(x: np.ndarray, red: np.ndarray, blue: np.ndarray, rays: np.ndarray, strength: float,
                out: np.ndarray | None = None) -> np.ndarray:
    """``optics.vignetting(merge(red, x[..., 1], blue), rays, strength)`` in one pass (bit-identical);
    ``strength <= 0``: the merge alone. ``out`` (a float32 (H, W, 3) C array, may be ``x``) or a new array."""
    if out is None:
        out = np.empty(x.shape, dtype=np.float32)
    f32 = np.float32
    rz = rays[..., 2]
    if rz.dtype != f32:  # float32 first, as optics.vignetting
        rz = rz.astype(f32)
    _ca_vignette_kernel(x, np.ascontiguousarray(red, dtype=f32), np.ascontiguousarray(blue, dtype=f32),
                        rz, f32(strength), f32(1.0 - strength), f32(math.cos(math.radians(80.0))), f32(1.0),
                        bool(strength > 0), out)
    return out

