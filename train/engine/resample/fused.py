"""The resampler's compiled view pass and lattice (numba), on the exact maps of :mod:`.exact_map`.

- :func:`lattice_modes`: the lattice of :mod:`.lattice` (exact nodes, error checks) and its cell
  modes in one compiled pass;
- :func:`fused_view`: a whole view from a lattice (:mod:`.lattice`), cell by cell: the 1x and 2x maps
  interpolated or evaluated exactly per the lattice's error bounds, the 2x RGB lookups and their box
  mean, depth (the 1x centre's nearest panorama pixel, or the 2x valid-aware reduction), validity
  and rays, without materialising any map.

``lenscope.train.engine._kernels.AVAILABLE`` is False when numba does not import; callers then
take the numpy + OpenCV path.
"""

from __future__ import annotations

import math

import numpy as np

from lenscope.train.engine import _kernels
from lenscope.train.engine.resample.exact_map import camera_params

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


#: the 2x map's pixel for an invalid sample: both bilinear taps outside the padded panorama
OUTSIDE = -4
#: pixels ahead whose panorama taps (all four 2x samples') the lookups of a sparse view prefetch
#: (measured: 8 takes a 518 px Fisheye624 view's lookups from 12 to 8.6 ms, 4 to 16 do as well;
#: the four samples rather than the two of one column, a rotated equirect view's 10 % faster)
_AHEAD = 8

if _kernels.AVAILABLE:
    from lenscope.camera_models.compiled import newton_stop as _newton_stop
    from lenscope.train.engine.resample.exact_map import eval_batch as _eval_batch

    _jit = _kernels.jit
    _jit_inline = _kernels.jit_inline


if _kernels.AVAILABLE:
    @_jit
    def _lerp2(c00, c01, c10, c11, tx, ty):
        """Bilinear interpolation in a cell (corners row-major, fractions tx, ty in [0, 1])."""
        return (1.0 - ty) * ((1.0 - tx) * c00 + tx * c01) + ty * ((1.0 - tx) * c10 + tx * c11)

    @_jit
    def _unwrap(u, ref, W):
        """Longitude ``u`` (panorama px) moved by a full turn to within half a turn of ``ref``."""
        if u - ref > 0.5 * W:
            return u - W
        if u - ref < -0.5 * W:
            return u + W
        return u

    @_jit
    def _wrap(u, W):
        """Longitude back into [-0.5, W - 0.5) (the equirect pixel range)."""
        if u < -0.5 or u >= W - 0.5:
            return (u + 0.5) % W - 0.5
        return u

    @_jit
    def _nearest(img, X, Y):
        """The padded panorama's value at the pixel nearest (X, Y), rounded to float32 first (the
        maps' precision) and then to even, as cv2.remap's INTER_NEAREST with float32 maps (an exact
        tie, e.g. an unrotated equirect view, picks the same pixel), edges replicated."""
        yi, xi = _nearest_pix(img.shape[0], img.shape[1], X, Y)
        return img[yi, xi]

    @_jit
    def _nearest_flat(hp, wp, X, Y):
        """The row-major index of :func:`_nearest`'s pixel in an (hp, wp) image."""
        yi, xi = _nearest_pix(hp, wp, X, Y)
        return yi * wp + xi

    @_jit
    def _nearest_pix(hp, wp, X, Y):
        """(row, column) of :func:`_nearest`'s pixel in an (hp, wp) image."""
        xi = min(max(int(np.rint(np.float32(X))), 0), wp - 1)
        yi = min(max(int(np.rint(np.float32(Y))), 0), hp - 1)
        return yi, xi

    @_jit
    def _fixed(X):
        """A map value in cv2.convertMaps(float32 map, CV_16SC2)'s 1/32 px fixed point: rounded to
        float32, times 32, rounded to even."""
        return int(np.rint(np.float32(X) * np.float32(32.0)))

    @_jit_inline
    def _tap(img, x, y, c):
        """``img[y, x, c]``, 0 outside the image (cv2's BORDER_CONSTANT with value 0)."""
        if 0 <= x < img.shape[1] and 0 <= y < img.shape[0]:
            return img[y, x, c]
        return np.float32(0.0)

    @_jit_inline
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

    @_jit_inline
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

    @_jit_inline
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

    @_jit
    def _gather_rows(img, qix, qiy, y0, y1, out, ahead):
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

    @_jit
    def _gather_centres(img, qix, qiy, y0, y1, out):
        """One bilinear lookup per pixel of a float32 (H, W, 3) image at the fixed-point (1/32 px)
        positions ``qix``, ``qiy`` (y1 - y0, w) of rows ``y0 .. y1`` of ``out`` (h, w, 3): the
        albedo at each pixel's centre, bit for bit ``cv2.remap`` of that map."""
        w = out.shape[1]
        for y in range(y0, y1):
            r = y - y0
            for x in range(w):
                out[y, x, 0], out[y, x, 1], out[y, x, 2] = _bilinear3(img, qix[r, x], qiy[r, x])

    @_jit
    def _reduce_depth2(a, b, c, d, agree_factor):
        """``cpu.downsample_depth2`` of one 2x2 block (a, b top row; 0 = invalid), float32."""
        inf = np.float32(np.inf)
        zero = np.float32(0.0)
        fa, fb, fc, fd = a > zero, b > zero, c > zero, d > zero
        a, b, c, d = (a if fa else inf), (b if fb else inf), (c if fc else inf), (d if fd else inf)
        lo1, hi1 = min(a, b), max(a, b)
        lo2, hi2 = min(c, d), max(c, d)
        first = min(lo1, lo2)
        second = min(max(lo1, lo2), min(hi1, hi2))
        cnt = int(fa) + int(fb) + int(fc) + int(fd)
        if cnt < 2:
            return zero
        total = (((a if fa else zero) + (b if fb else zero)) + (c if fc else zero)) + (d if fd else zero)
        last = max(max(a if fa else zero, b if fb else zero), max(c if fc else zero, d if fd else zero))
        if last <= first * agree_factor:
            return total / np.float32(cnt)
        return second if cnt >= 3 else first

    @_jit
    def _depth_sample(dep_img, u00, bu, cu, du, v00, bv, cv, dv, tx, ty, W, wrap):
        """The nearest depth at the cell fraction (tx, ty) of a bilinear cell ``u00 + bu tx + cu ty + du tx ty``."""
        us = u00 + bu * tx + cu * ty + du * tx * ty
        if wrap:
            us = _wrap(us, W)
        return _nearest(dep_img, us + 1.0, v00 + bv * tx + cv * ty + dv * tx * ty + 1.0)

    @_jit
    def _smooth_cell(u00, u01, u10, u11, v00, v01, v10, v11, nr, cy, cx, W, inv_step, bx, by, x0, x1, y0, y1,
                     dep_img, want2, has_depth, depth_ss, agree_factor, qix, qiy, qdep, out_depth, out_valid,
                     out_rays, wrap, has_alb, qcx, qcy):
        """A cell whose 1x and 2x samples are all interpolated and valid: the bilinear map as
        ``P + Q t_x`` per row (``P``, ``Q`` linear in ``t_y``); ``wrap`` when the cell's longitudes
        were unwrapped across the seam."""
        bu, cu_, du = u01 - u00, u10 - u00, u11 - u01 - u10 + u00
        bv, cv_, dv = v01 - v00, v10 - v00, v11 - v01 - v10 + v00
        a0, b0, c0, d0 = nr[cy, cx, 0], nr[cy, cx + 1, 0], nr[cy + 1, cx, 0], nr[cy + 1, cx + 1, 0]
        a1, b1, c1, d1 = nr[cy, cx, 1], nr[cy, cx + 1, 1], nr[cy + 1, cx, 1], nr[cy + 1, cx + 1, 1]
        a2, b2, c2, d2 = nr[cy, cx, 2], nr[cy, cx + 1, 2], nr[cy + 1, cx, 2], nr[cy + 1, cx + 1, 2]
        for y in range(y0, y1):
            ty = (y - by) * inv_step
            pu, qu = u00 + cu_ * ty, bu + du * ty
            pv, qv = v00 + cv_ * ty, bv + dv * ty
            p0, q0 = a0 + (c0 - a0) * ty, (b0 - a0) + (d0 - b0 - c0 + a0) * ty
            p1, q1 = a1 + (c1 - a1) * ty, (b1 - a1) + (d1 - b1 - c1 + a1) * ty
            p2, q2 = a2 + (c2 - a2) * ty, (b2 - a2) + (d2 - b2 - c2 + a2) * ty
            for x in range(x0, x1):
                tx = (x - bx) * inv_step
                rx, ry, rz = p0 + q0 * tx, p1 + q1 * tx, p2 + q2 * tx
                inv = 1.0 / max(math.sqrt(rx * rx + ry * ry + rz * rz), 1e-12)
                out_valid[y, x] = True
                out_rays[y, x, 0] = np.float32(rx * inv)
                out_rays[y, x, 1] = np.float32(ry * inv)
                out_rays[y, x, 2] = np.float32(rz * inv)
                if has_depth and depth_ss:
                    q = 0.25 * inv_step
                    s0 = _depth_sample(dep_img, u00, bu, cu_, du, v00, bv, cv_, dv, tx - q, ty - q, W, wrap)
                    s1 = _depth_sample(dep_img, u00, bu, cu_, du, v00, bv, cv_, dv, tx + q, ty - q, W, wrap)
                    s2 = _depth_sample(dep_img, u00, bu, cu_, du, v00, bv, cv_, dv, tx - q, ty + q, W, wrap)
                    s3 = _depth_sample(dep_img, u00, bu, cu_, du, v00, bv, cv_, dv, tx + q, ty + q, W, wrap)
                    out_depth[y, x] = _reduce_depth2(s0, s1, s2, s3, agree_factor)
                if (has_depth and not depth_ss) or has_alb:
                    uc = pu + qu * tx
                    if wrap:
                        uc = _wrap(uc, W)
                    vc = pv + qv * tx
                    if has_depth and not depth_ss:
                        qdep[y - y0, x] = _nearest_flat(dep_img.shape[0], dep_img.shape[1], uc + 1.0, vc + 1.0)
                    if has_alb:
                        qcx[y - y0, x], qcy[y - y0, x] = _fixed(uc + 1.0), _fixed(vc + 1.0)
        if not want2:
            return
        dt = 0.5 * inv_step
        tx0 = ((2 * x0 + 0.5) * 0.5 - 0.5 - bx) * inv_step
        for r in range(2 * (y1 - y0)):
            ty = ((2 * y0 + r + 0.5) * 0.5 - 0.5 - by) * inv_step
            pu, qu = u00 + cu_ * ty, bu + du * ty
            pv, qv = v00 + cv_ * ty, bv + dv * ty
            for k in range(2 * (x1 - x0)):
                tx = tx0 + k * dt
                us = pu + qu * tx
                if wrap:
                    us = _wrap(us, W)
                qix[r, 2 * x0 + k] = _fixed(us + 1.0)
                qiy[r, 2 * x0 + k] = _fixed(pv + qv * tx + 1.0)

    @_jit
    def _fused_view_kernel(model, p, tab, r_tab, R, W, H, step, off, stop, nu, nv, nr, m1, m2,
                           dep_img, rgb_img, has_rgb, has_maps, has_depth, depth_ss, agree_factor,
                           map_xy, map_frac, out_rgb, out_depth, out_valid, out_rays, ahead,
                           has_lab, lab_flat, out_lab, has_alb, alb_img, out_alb):
        """The whole view, cell by cell of the lattice (nodes ``nu``, ``nv`` panorama px and ``nr``
        camera rays at base positions ``(k - 1) step + off``). Cell modes: ``m1`` (1x centre maps,
        validity, rays) 0 = interpolated, every sample valid; 1 = no sample valid; 2 = exact per
        pixel (so is the 1x centre of a cell exact at 2x). ``m2`` (the 2x RGB / depth samples at +-0.25 px) the same, plus 3 = refined: bilinear
        (weights 1/4, 3/4) from exact 1x pixel centres over the cell and a 1 px ring. Longitudes
        are interpolated unwrapped against the cell's first corner and wrapped back."""
        h, w = out_valid.shape
        ncy, ncx = m1.shape
        zero = np.float32(0.0)
        L = step + 2
        lu = np.empty((L, L))
        lv = np.empty((L, L))
        lr = np.empty((L, L, 3))
        ds = np.zeros(4, dtype=np.float32)
        inv_step = 1.0 / step
        # exact 1x values (1 px ring included), each evaluated once: refined neighbours share their
        # rings. A cell row reads the padded grid's rows y0 .. y1 + 1, the first two shared with the
        # row before, so the rows live in a ring of step + 2 (``slot``): ~100 kB that stay in cache
        M = step + 2
        slot = np.arange(h + 2) % M
        gu = np.empty((M, w + 2))
        gv = np.empty((M, w + 2))
        gr = np.empty((M, w + 2, 3))
        gok = np.empty((M, w + 2), dtype=np.bool_)
        gdone = np.zeros((M, w + 2), dtype=np.bool_)
        nq = L * L + 4 * step * step
        qx, qy = np.empty(nq), np.empty(nq)
        qd = np.empty(nq, dtype=np.int64)
        qu, qv = np.empty(nq), np.empty(nq)
        qok = np.empty(nq, dtype=np.bool_)
        qr = np.empty((nq, 3))
        su, sv = np.empty(4 * step * step), np.empty(4 * step * step)
        sok = np.empty(4 * step * step, dtype=np.bool_)
        # one cell row's 2x sample positions (1/32 px fixed point), then looked up together
        want2 = has_rgb or has_maps
        qix = np.empty((2 * step, 2 * w) if want2 else (1, 1), dtype=np.int32)
        qiy = np.empty((2 * step, 2 * w) if want2 else (1, 1), dtype=np.int32)
        qdep = np.empty((step, w), dtype=np.int64)  #: the cell row's nearest depth pixels (-1: none)
        #: the cell row's 1x centres (1/32 px fixed point) for the albedo's one lookup per pixel
        qcx = np.empty((step, w) if has_alb else (1, 1), dtype=np.int32)
        qcy = np.empty((step, w) if has_alb else (1, 1), dtype=np.int32)
        flat = dep_img.ravel()  # (a view: the padded panorama is C-contiguous)
        for cy in range(ncy):
            y0 = max(int(math.ceil((cy - 1) * step + off)), 0)
            y1 = min(int(math.ceil(cy * step + off)), h)
            if y0 >= y1:
                continue
            by = (cy - 1) * step + off
            for gy in range(y0 + 2, y1 + 2):  # the rows new to this cell row (the ring's oldest slots)
                gdone[slot[gy], :] = False
            for cx in range(ncx):
                x0 = max(int(math.ceil((cx - 1) * step + off)), 0)
                x1 = min(int(math.ceil(cx * step + off)), w)
                if x0 >= x1:
                    continue
                bx = (cx - 1) * step + off
                a = m1[cy, cx]
                b = m2[cy, cx]
                u00 = nu[cy, cx]
                u01 = _unwrap(nu[cy, cx + 1], u00, W)
                u10 = _unwrap(nu[cy + 1, cx], u00, W)
                u11 = _unwrap(nu[cy + 1, cx + 1], u00, W)
                v00, v01, v10, v11 = nv[cy, cx], nv[cy, cx + 1], nv[cy + 1, cx], nv[cy + 1, cx + 1]
                if a == 0 and b == 0:
                    wrap = u01 != nu[cy, cx + 1] or u10 != nu[cy + 1, cx] or u11 != nu[cy + 1, cx + 1]
                    _smooth_cell(u00, u01, u10, u11, v00, v01, v10, v11, nr, cy, cx, W, inv_step, bx, by, x0, x1,
                                 y0, y1, dep_img, want2, has_depth, depth_ss, agree_factor, qix, qiy, qdep,
                                 out_depth, out_valid, out_rays, wrap, has_alb, qcx, qcy)
                    continue
                lx0, ly0 = x0 - 1, y0 - 1
                nw = x1 - x0
                # the cell's exact points, gathered and evaluated in one loop (one inlined call site):
                # 1x grid points (the refine ring included) once each, then its 2x samples; a refined
                # cell whose ring holds an invalid point falls back to exact 2x samples (second round)
                rnd = 0
                while True:
                    cnt = 0
                    if rnd == 0 and (b == 3 or a == 2 or b == 2):
                        ring = 1 if b == 3 else 0
                        for gy in range(y0 + 1 - ring, y1 + 1 + ring):
                            for gx in range(x0 + 1 - ring, x1 + 1 + ring):
                                if not gdone[slot[gy], gx]:
                                    qx[cnt], qy[cnt], qd[cnt] = gx - 1.0, gy - 1.0, -1 - (slot[gy] * (w + 2) + gx)
                                    gdone[slot[gy], gx] = True
                                    cnt += 1
                    if b == 2:
                        for y in range(y0, y1):
                            for x in range(x0, x1):
                                for s in range(4):
                                    qx[cnt] = x + (0.25 if s & 1 else -0.25)
                                    qy[cnt] = y + (0.25 if s & 2 else -0.25)
                                    qd[cnt] = ((y - y0) * nw + (x - x0)) * 4 + s
                                    cnt += 1
                    _eval_batch(model, p, tab, r_tab, R, W, H, qx, qy, cnt, stop, qu, qv, qok, qr)
                    for k in range(cnt):
                        d = qd[k]
                        if d < 0:
                            g, gx = (-1 - d) // (w + 2), (-1 - d) % (w + 2)
                            gu[g, gx], gv[g, gx], gok[g, gx] = qu[k], qv[k], qok[k]
                            gr[g, gx, 0], gr[g, gx, 1], gr[g, gx, 2] = qr[k, 0], qr[k, 1], qr[k, 2]
                        else:
                            su[d], sv[d], sok[d] = qu[k], qv[k], qok[k]
                    if b != 3:
                        break
                    allok = True
                    for j in range(y1 - y0 + 2):
                        for i in range(nw + 2):
                            gy, gx = slot[ly0 + j + 1], lx0 + i + 1
                            lu[j, i] = _unwrap(gu[gy, gx], u00, W)
                            lv[j, i] = gv[gy, gx]
                            lr[j, i, 0], lr[j, i, 1], lr[j, i, 2] = gr[gy, gx, 0], gr[gy, gx, 1], gr[gy, gx, 2]
                            allok = allok and gok[gy, gx]
                    if allok:
                        break
                    b = 2
                    rnd = 1
                for y in range(y0, y1):
                    ty = (y - by) * inv_step
                    for x in range(x0, x1):
                        tx = (x - bx) * inv_step
                        if b == 3:
                            i, j = x - lx0, y - ly0
                            uc, vc, ok1 = _wrap(lu[j, i], W), lv[j, i], True
                            rx, ry, rz = lr[j, i, 0], lr[j, i, 1], lr[j, i, 2]
                        elif a == 2 or b == 2:  # exact at 1x wherever the 2x samples are
                            g = slot[y + 1]
                            uc, vc, ok1 = gu[g, x + 1], gv[g, x + 1], gok[g, x + 1]
                            rx, ry, rz = gr[g, x + 1, 0], gr[g, x + 1, 1], gr[g, x + 1, 2]
                        elif a == 1:
                            uc, vc, ok1, rx, ry, rz = 0.0, 0.0, False, 0.0, 0.0, 0.0
                        else:
                            uc = _wrap(_lerp2(u00, u01, u10, u11, tx, ty), W)
                            vc = _lerp2(v00, v01, v10, v11, tx, ty)
                            ok1 = True
                            rx = _lerp2(nr[cy, cx, 0], nr[cy, cx + 1, 0], nr[cy + 1, cx, 0], nr[cy + 1, cx + 1, 0], tx, ty)
                            ry = _lerp2(nr[cy, cx, 1], nr[cy, cx + 1, 1], nr[cy + 1, cx, 1], nr[cy + 1, cx + 1, 1], tx, ty)
                            rz = _lerp2(nr[cy, cx, 2], nr[cy, cx + 1, 2], nr[cy + 1, cx, 2], nr[cy + 1, cx + 1, 2], tx, ty)
                            n = max(math.sqrt(rx * rx + ry * ry + rz * rz), 1e-12)
                            rx, ry, rz = rx / n, ry / n, rz / n
                        out_valid[y, x] = ok1
                        if not ok1:
                            if has_alb:
                                qcx[y - y0, x], qcy[y - y0, x] = 32 * OUTSIDE, 32 * OUTSIDE
                            if want2:
                                for s in range(4):
                                    qix[2 * (y - y0) + (s >> 1), 2 * x + (s & 1)] = 32 * OUTSIDE
                                    qiy[2 * (y - y0) + (s >> 1), 2 * x + (s & 1)] = 32 * OUTSIDE
                            if has_depth:
                                if depth_ss:
                                    out_depth[y, x] = zero
                                else:
                                    qdep[y - y0, x] = -1
                            out_rays[y, x, 0] = zero
                            out_rays[y, x, 1] = zero
                            out_rays[y, x, 2] = zero
                            continue
                        out_rays[y, x, 0] = np.float32(rx)
                        out_rays[y, x, 1] = np.float32(ry)
                        out_rays[y, x, 2] = np.float32(rz)
                        if has_depth and not depth_ss:
                            qdep[y - y0, x] = _nearest_flat(dep_img.shape[0], dep_img.shape[1], uc + 1.0, vc + 1.0)
                        if has_alb:
                            qcx[y - y0, x], qcy[y - y0, x] = _fixed(uc + 1.0), _fixed(vc + 1.0)
                        if not (want2 or (has_depth and depth_ss)):
                            continue
                        for s in range(4):
                            sx = x + (0.25 if s & 1 else -0.25)
                            sy = y + (0.25 if s & 2 else -0.25)
                            if b == 0:
                                us = _wrap(_lerp2(u00, u01, u10, u11, (sx - bx) * inv_step, (sy - by) * inv_step), W)
                                vs = _lerp2(v00, v01, v10, v11, (sx - bx) * inv_step, (sy - by) * inv_step)
                                ok2 = True
                            elif b == 1:
                                us, vs, ok2 = 0.0, 0.0, False
                            elif b == 2:
                                k = ((y - y0) * nw + (x - x0)) * 4 + s
                                us, vs, ok2 = su[k], sv[k], sok[k]
                            else:
                                fxl, fyl = sx - lx0, sy - ly0
                                i0, j0 = int(math.floor(fxl)), int(math.floor(fyl))
                                wx, wy = fxl - i0, fyl - j0
                                us = _wrap(_lerp2(lu[j0, i0], lu[j0, i0 + 1], lu[j0 + 1, i0], lu[j0 + 1, i0 + 1], wx, wy), W)
                                vs = _lerp2(lv[j0, i0], lv[j0, i0 + 1], lv[j0 + 1, i0], lv[j0 + 1, i0 + 1], wx, wy)
                                ok2 = True
                            if want2:
                                # a sample outside the camera's valid area points outside the padded panorama
                                r, xx = 2 * (y - y0) + (s >> 1), 2 * x + (s & 1)
                                qix[r, xx] = _fixed(us + 1.0) if ok2 else 32 * OUTSIDE
                                qiy[r, xx] = _fixed(vs + 1.0) if ok2 else 32 * OUTSIDE
                            if depth_ss:
                                ds[s] = _nearest(dep_img, us + 1.0, vs + 1.0) if ok2 else zero
                        if has_depth and depth_ss:
                            out_depth[y, x] = _reduce_depth2(ds[0], ds[1], ds[2], ds[3], agree_factor)
            # the cell row's lookups, row by row (the panorama read along its rows)
            if has_depth and not depth_ss:
                for y in range(y0, y1):
                    for x in range(w):
                        k = qdep[y - y0, x]
                        out_depth[y, x] = flat[k] if k >= 0 else zero
                        if has_lab:  # the packed nearest labels of the depth's very pixel
                            for c in range(4):
                                out_lab[y, x, c] = lab_flat[k, c] if k >= 0 else 0
            if has_rgb:
                _gather_rows(rgb_img, qix, qiy, y0, y1, out_rgb, ahead)
            if has_alb:
                _gather_centres(alb_img, qcx, qcy, y0, y1, out_alb)
            if has_maps:
                for r in range(2 * (y1 - y0)):
                    for xx in range(2 * w):
                        ix, iy = qix[r, xx], qiy[r, xx]
                        map_xy[2 * y0 + r, 2 * xx] = ix >> 5
                        map_xy[2 * y0 + r, 2 * xx + 1] = iy >> 5
                        map_frac[2 * y0 + r, xx] = (iy & 31) * 32 + (ix & 31)


def fused_view(camera, R: np.ndarray, W: int, H: int, step: int, nodes_u: np.ndarray, nodes_v: np.ndarray,
               node_rays: np.ndarray, m1: np.ndarray, m2: np.ndarray, rgb: np.ndarray | None,
               depth: np.ndarray | None, depth_ss: bool, rel_tol: float = 0.05, want_maps: bool = False,
               packed: np.ndarray | None = None, albedo: np.ndarray | None = None) -> dict | None:
    """One view from its lattice and cell modes (see the kernel): ``{"valid": (h, w) bool, "rays":
    (h, w, 3) float32, "rgb": (h, w, 3) float32 or None, "depth": (h, w) float32 (0 invalid) or None}``.

    ``rgb`` and ``depth`` are the padded panorama's (:class:`.panorama.Panorama`). RGB is the box mean
    of the four 2x samples' bilinear lookups, bit for bit what ``cv2.remap`` of the 2x fixed-point
    maps followed by ``cv2.resize(INTER_AREA)`` gives (:func:`lookup2`); a sample outside the valid
    area, and every sample under an invalid 1x pixel, reads 0. ``depth_ss``: depth from the four 2x
    samples reduced valid-aware (``rel_tol`` as ``cpu.downsample_depth2``), else the centre's nearest
    pixel. ``want_maps`` adds those 2x maps: "map_xy" (2h, 2w, 2) int16 and "map_frac" (2h, 2w) uint16
    (``cv2.convertMaps``' CV_16SC2 pair in padded-panorama pixels, ``OUTSIDE`` for the samples that
    read 0). ``packed`` ((H+2, W+2, 4) uint32, the padded panorama's packed nearest labels,
    :func:`.labels.pack_nearest`; needs ``depth`` and not ``depth_ss``) adds "packed" (h, w, 4): each
    pixel's values at the very pixel its depth came from (0 outside the valid area);
    ``albedo`` ((H+2, W+2, 3) float32, the padded panorama's) adds "albedo" (h, w, 3): one bilinear
    lookup at each pixel's centre (the map that gives depth and the nearest labels), 0 outside the
    valid area. None when numba is missing or the model is not one of the kernel's."""
    spec = camera_params(camera)
    if spec is None or step % 2:
        return None
    model, p, tab, r_tab = spec
    w, h = int(camera.width), int(camera.height)
    off = (step - 1) / 2.0
    my, mx = nodes_u.shape
    stop = _newton_stop(model, p, -step + off, (mx - 2) * step + off, -step + off, (my - 2) * step + off)
    s2 = (2 * h, 2 * w) if want_maps else (1, 1)
    map_xy = np.empty(s2 + (2,), dtype=np.int16)
    map_frac = np.empty(s2, dtype=np.uint16)
    out_rgb = np.empty((h, w, 3) if rgb is not None else (1, 1, 3), dtype=np.float32)
    out_depth = np.empty((h, w) if depth is not None else (1, 1), dtype=np.float32)
    out_valid = np.empty((h, w), dtype=np.bool_)
    out_rays = np.empty((h, w, 3), dtype=np.float32)
    has_lab, has_alb = packed is not None, albedo is not None
    if has_lab and (depth is None or depth_ss):
        raise ValueError("fused_view: packed labels need the depth panorama and centre depth (depth_ss False)")
    if has_alb and (albedo.ndim != 3 or albedo.shape[2] != 3 or albedo.dtype != np.float32):
        raise ValueError(f"fused_view: albedo must be float32 (H+2, W+2, 3), got {albedo.dtype} {albedo.shape}")
    lab_flat = packed.reshape(-1, 4) if has_lab else np.zeros((1, 4), dtype=np.uint32)
    out_lab = np.empty((h, w, 4) if has_lab else (1, 1, 4), dtype=np.uint32)
    out_alb = np.empty((h, w, 3) if has_alb else (1, 1, 3), dtype=np.float32)
    _fused_view_kernel(model, p, tab, r_tab, np.ascontiguousarray(R, dtype=np.float64), float(W), float(H), int(step),
                       off, stop, nodes_u, nodes_v, node_rays, m1, m2,
                       depth if depth is not None else np.zeros((1, 1), dtype=np.float32),
                       rgb if rgb is not None else np.zeros((1, 1, 3), dtype=np.float32),
                       rgb is not None, bool(want_maps), depth is not None, bool(depth_ss), np.float32(1.0 + rel_tol),
                       map_xy.reshape(s2[0], -1), map_frac, out_rgb, out_depth, out_valid, out_rays,
                       _AHEAD if rgb is not None and _sparse(nodes_u, nodes_v, W, step) else 0,
                       has_lab, lab_flat, out_lab, has_alb,
                       albedo if has_alb else np.zeros((1, 1, 3), dtype=np.float32), out_alb)
    out = {"valid": out_valid, "rays": out_rays, "rgb": out_rgb if rgb is not None else None,
           "depth": out_depth if depth is not None else None}
    if has_lab:
        out["packed"] = out_lab
    if has_alb:
        out["albedo"] = out_alb
    if want_maps:
        out.update(map_xy=map_xy, map_frac=map_frac)
    return out


def _sparse(nodes_u: np.ndarray, nodes_v: np.ndarray, W: int, step: int) -> bool:
    """Whether a view samples the panorama sparsely (a median of more than 1.5 panorama px per view
    px along its rows, measured in both panorama directions: a wide fisheye, or a wide view whose
    rows cross the panorama's rows); there prefetching the lookups' taps pays."""
    du = np.abs(np.diff(nodes_u[::4], axis=1))  # every fourth row of nodes is plenty
    du = np.minimum(du, W - du)
    dv = np.diff(nodes_v[::4], axis=1)
    return bool(np.median(np.hypot(du, dv)) > 1.5 * step) if du.size else False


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
    _gather_rows(np.ascontiguousarray(img), qix, qiy, 0, out.shape[0], out, 0)
    return out


if _kernels.AVAILABLE:
    @_jit
    def _wrap_du(a, W):
        """|a| modulo a full turn of ``W`` panorama px (``lattice._wrap_du``; the modulo only where
        it changes the value: x % W is x for x in [0, W))."""
        t = a + 0.5 * W
        if not 0.0 <= t < W:
            t = t % W
        return abs(t - 0.5 * W)

    @_jit
    def _alt_u(u, W):
        return u + W if u < 0.5 * W - 0.5 else u

    @_jit
    def _ang(ax, ay, az, bx, by, bz):
        """Sine of the angle between ``a`` and the unit ``b`` (``lattice._lattice``'s ``ang``)."""
        n = max(math.sqrt(ax * ax + ay * ay + az * az), 1e-12)
        c = (ax * bx + ay * by + az * bz) / n
        return math.sqrt(max(0.0, 1.0 - c * c))

    @_jit
    def _cell_test(nu, nv, nva, nr, cj0, ci0, cj1, ci1, mu, mv, mva, mr, mj, mi, hu, hv, hva, hr, hj0, hj1, hi,
                   vu, vv, vva, vr, vj, vi0, vi1, W, H, pole_v, want_rays, tol_ray):
        """One cell's tests (``lattice._lattice``'s): corners ``n*[cj0|cj1, ci0|ci1]``, the centre
        ``m*[mj, mi]``, the top / bottom edge midpoints ``h*[hj0|hj1, hi]``, the left / right ones
        ``v*[vj, vi0|vi1]``. Returns (all_valid, struct_bad, both_cut, geo_bad, err px, ray_bad)."""
        n_ok = (int(nva[cj0, ci0]) + int(nva[cj0, ci1]) + int(nva[cj1, ci0]) + int(nva[cj1, ci1]) + int(mva[mj, mi])
                + int(hva[hj0, hi]) + int(hva[hj1, hi]) + int(vva[vj, vi0]) + int(vva[vj, vi1]))
        all_valid = n_ok == 9
        struct_bad = 0 < n_ok < 9
        u00, u01, u10, u11 = nu[cj0, ci0], nu[cj0, ci1], nu[cj1, ci0], nu[cj1, ci1]
        v00, v01, v10, v11 = nv[cj0, ci0], nv[cj0, ci1], nv[cj1, ci0], nv[cj1, ci1]
        seam = max(max(u00, u01), max(u10, u11)) - min(min(u00, u01), min(u10, u11)) > W / 4.0
        both_cut = False
        if seam:
            u00, u01, u10, u11 = _alt_u(u00, W), _alt_u(u01, W), _alt_u(u10, W), _alt_u(u11, W)
            both_cut = max(max(u00, u01), max(u10, u11)) - min(min(u00, u01), min(u10, u11)) > W / 4.0
        vmin = min(min(v00, v01), min(v10, v11))
        vmax = max(max(v00, v01), max(v10, v11))
        geo_bad = both_cut or vmin < pole_v or vmax > H - 1 - pole_v
        e = math.hypot(_wrap_du(0.25 * (u00 + u01 + u10 + u11) - mu[mj, mi], W),
                       0.25 * (v00 + v01 + v10 + v11) - mv[mj, mi])
        e = max(e, math.hypot(_wrap_du(0.5 * (u00 + u01) - hu[hj0, hi], W), 0.5 * (v00 + v01) - hv[hj0, hi]))
        e = max(e, math.hypot(_wrap_du(0.5 * (u10 + u11) - hu[hj1, hi], W), 0.5 * (v10 + v11) - hv[hj1, hi]))
        e = max(e, math.hypot(_wrap_du(0.5 * (u00 + u10) - vu[vj, vi0], W), 0.5 * (v00 + v10) - vv[vj, vi0]))
        e = max(e, math.hypot(_wrap_du(0.5 * (u01 + u11) - vu[vj, vi1], W), 0.5 * (v01 + v11) - vv[vj, vi1]))
        if not math.isfinite(e):
            e = np.inf
        ray_bad = False
        if want_rays and all_valid:
            r00, r01, r10, r11 = nr[cj0, ci0], nr[cj0, ci1], nr[cj1, ci0], nr[cj1, ci1]
            re = _ang(r00[0] + r01[0] + r10[0] + r11[0], r00[1] + r01[1] + r10[1] + r11[1],
                      r00[2] + r01[2] + r10[2] + r11[2], mr[mj, mi, 0], mr[mj, mi, 1], mr[mj, mi, 2])
            re = max(re, _ang(r00[0] + r01[0], r00[1] + r01[1], r00[2] + r01[2], hr[hj0, hi, 0], hr[hj0, hi, 1], hr[hj0, hi, 2]))
            re = max(re, _ang(r10[0] + r11[0], r10[1] + r11[1], r10[2] + r11[2], hr[hj1, hi, 0], hr[hj1, hi, 1], hr[hj1, hi, 2]))
            re = max(re, _ang(r00[0] + r10[0], r00[1] + r10[1], r00[2] + r10[2], vr[vj, vi0, 0], vr[vj, vi0, 1], vr[vj, vi0, 2]))
            re = max(re, _ang(r01[0] + r11[0], r01[1] + r11[1], r01[2] + r11[2], vr[vj, vi1, 0], vr[vj, vi1, 1], vr[vj, vi1, 2]))
            ray_bad = not re <= tol_ray
        return all_valid, struct_bad, both_cut, geo_bad, e, ray_bad

    @_jit
    def _lattice_kernel(model, p, tab, r_tab, R, W, H, step, off, nx, ny, pole_deg, tol1, tol2, want_rays,
                        refine_safety, coarse, nu, nv, nr, m1, m2, blocked):
        """``lattice._lattice`` + ``lattice.cell_modes``: the exact nodes (``nu``, ``nv``, ``nr``) and
        the cell modes ``m1``, ``m2`` of :func:`_fused_view_kernel`. With ``coarse``, every 2 x 2 block
        of cells is first tested as one cell of twice the step, its checks being the nodes inside it:
        a block that passes both tolerances (every sample valid, no pole) interpolates its four
        cells from their exact nodes, whose error is about a quarter of the block's, so they need no
        checks of their own (``blocked``), and a block none of whose nine points is valid (beyond a
        fisheye's circle) leaves its four cells invalid unchecked; the other cells are tested on
        their own checks as in the numpy reference."""
        my, mx = ny + 2, nx + 2
        ncy, ncx = my - 1, mx - 1
        stop = _newton_stop(model, p, -step + off, nx * step + off, -step + off, ny * step + off)
        nva = np.empty((my, mx), dtype=np.bool_)
        px, py = np.empty(mx), np.empty(mx)
        for i in range(mx):
            px[i] = (i - 1) * step + off
        for j in range(my):  # the nodes, row by row straight into the outputs
            py[:] = (j - 1) * step + off
            _eval_batch(model, p, tab, r_tab, R, W, H, px, py, mx, stop, nu[j], nv[j], nva[j], nr[j])
        tol_ray = 0.0
        if want_rays:
            angs = np.empty(my * (mx - 1))
            k = 0
            for j in range(my):
                for i in range(mx - 1):
                    if nva[j, i] and nva[j, i + 1]:
                        dx = nr[j, i + 1, 0] - nr[j, i, 0]
                        dy = nr[j, i + 1, 1] - nr[j, i, 1]
                        dz = nr[j, i + 1, 2] - nr[j, i, 2]
                        angs[k] = math.sqrt(dx * dx + dy * dy + dz * dz)
                        k += 1
            tol_ray = 0.05 * np.median(angs[:k]) / step if k else 1e-4
        pole_v = H * (0.5 - math.radians(pole_deg) / math.pi) - 0.5
        smooth = np.zeros((my + 1, mx + 1), dtype=np.bool_)  # padded by one cell each side (erosion border 0)
        err = np.empty((ncy, ncx))  # (read only where m2 = 2: the cells tested on their own)
        blocked[:, :] = False
        if coarse:
            tol = min(tol1, tol2)
            for J in range(ncy // 2):
                for I in range(ncx // 2):
                    j, i = 2 * J, 2 * I
                    av, sb, bc, gb, e, rb = _cell_test(nu, nv, nva, nr, j, i, j + 2, i + 2, nu, nv, nva, nr, j + 1, i + 1,
                                                       nu, nv, nva, nr, j, j + 2, i + 1, nu, nv, nva, nr, j + 1, i, i + 2,
                                                       W, H, pole_v, want_rays, tol_ray)
                    if av and not gb and e <= tol and not rb:
                        for dj in range(2):
                            for di in range(2):
                                blocked[j + dj, i + di] = True
                                m1[j + dj, i + di] = 0
                                m2[j + dj, i + di] = 0
                                smooth[j + dj + 1, i + di + 1] = True
                    elif not av and not sb:  # none of the block's nine points valid: its cells are invalid
                        for dj in range(2):
                            for di in range(2):
                                blocked[j + dj, i + di] = True
                                m1[j + dj, i + di] = 1
                                m2[j + dj, i + di] = 1
        # the other cells' checks (centres, horizontal and vertical edge midpoints), each point once:
        # numbered in the order they are evaluated, their values kept in that compact order
        ic = np.full((ncy, ncx), -1, dtype=np.int32)
        ih = np.full((my, ncx), -1, dtype=np.int32)
        iv = np.full((ncy, mx), -1, dtype=np.int32)
        for j in range(ncy):
            for i in range(ncx):
                if not blocked[j, i]:
                    ic[j, i] = ih[j, i] = ih[j + 1, i] = iv[j, i] = iv[j, i + 1] = 0
        k = int(np.sum(ic == 0) + np.sum(ih == 0) + np.sum(iv == 0))
        px, py = np.empty(k), np.empty(k)
        qu, qv = np.empty(k), np.empty(k)
        qok = np.empty(k, dtype=np.bool_)
        qr = np.empty((k, 3))
        c = 0
        for j in range(my):
            for i in range(mx):
                if j < ncy and i < ncx and ic[j, i] == 0:
                    ic[j, i] = c
                    px[c], py[c] = (i - 0.5) * step + off, (j - 0.5) * step + off
                    c += 1
                if i < ncx and ih[j, i] == 0:
                    ih[j, i] = c
                    px[c], py[c] = (i - 0.5) * step + off, (j - 1) * step + off
                    c += 1
                if j < ncy and iv[j, i] == 0:
                    iv[j, i] = c
                    px[c], py[c] = (i - 1) * step + off, (j - 0.5) * step + off
                    c += 1
        _eval_batch(model, p, tab, r_tab, R, W, H, px, py, k, stop, qu, qv, qok, qr)
        # the compact values as a column (centres, horizontal edges: row = index) and as a row
        # (vertical edges: column = index), the shapes the cell test reads
        cu, cv, cva, cr = qu.reshape(k, 1), qv.reshape(k, 1), qok.reshape(k, 1), qr.reshape(k, 1, 3)
        ru, rv, rva, rr = qu.reshape(1, k), qv.reshape(1, k), qok.reshape(1, k), qr.reshape(1, k, 3)
        for j in range(ncy):
            for i in range(ncx):
                if blocked[j, i]:
                    continue
                av, sb, bc, gb, e, rb = _cell_test(nu, nv, nva, nr, j, i, j + 1, i + 1, cu, cv, cva, cr, ic[j, i], 0,
                                                   cu, cv, cva, cr, ih[j, i], ih[j + 1, i], 0,
                                                   ru, rv, rva, rr, 0, iv[j, i], iv[j, i + 1],
                                                   W, H, pole_v, want_rays, tol_ray)
                err[j, i] = e
                base = 0 if av else 1
                hard = sb or gb
                m1[j, i] = 2 if (hard or (av and (not e <= tol1 or rb))) else base
                m2[j, i] = 2 if (hard or (av and not e <= tol2)) else base
                smooth[j + 1, i + 1] = av and not bc
        lim = refine_safety * tol2 * step * step
        for j in range(ncy):
            for i in range(ncx):
                if m2[j, i] != 2 or not err[j, i] <= lim:
                    continue
                inner = True
                for dj in range(3):
                    for di in range(3):
                        inner = inner and smooth[j + dj, i + di]
                if inner:
                    m2[j, i] = 3


def lattice_modes(camera, R: np.ndarray, W: int, H: int, step: int, tol1_px: float, tol2_px: float,
                  want_rays: bool, pole_deg: float = 80.0, refine_safety: float = 0.5, coarse: bool = True):
    """``(nodes_u, nodes_v, node_rays, m1, m2, blocked)``: the lattice of ``lattice._lattice`` and
    the cell modes of ``lattice.cell_modes`` (their numpy reference; with ``coarse=False`` the
    same nodes and modes, tests/train/test_fused_view.py) in one compiled pass; ``coarse``: cells
    inside a 2 x 2 block that passes as one cell are interpolated without checks of their own
    (``blocked``, see the kernel). None when numba is missing or the model is not one of the kernel's."""
    spec = camera_params(camera)
    if spec is None:
        return None
    model, p, tab, r_tab = spec
    w, h = int(camera.width), int(camera.height)
    nx, ny = -(-w // step), -(-h // step)
    my, mx = ny + 2, nx + 2
    nu, nv = np.empty((my, mx)), np.empty((my, mx))
    nr = np.empty((my, mx, 3))
    m1 = np.empty((my - 1, mx - 1), dtype=np.int8)
    m2 = np.empty((my - 1, mx - 1), dtype=np.int8)
    blocked = np.empty((my - 1, mx - 1), dtype=np.bool_)
    _lattice_kernel(model, p, tab, r_tab, np.ascontiguousarray(R, dtype=np.float64), float(W), float(H), int(step),
                    (step - 1) / 2.0, nx, ny, float(pole_deg), float(tol1_px), float(tol2_px), bool(want_rays),
                    float(refine_safety), bool(coarse), nu, nv, nr, m1, m2, blocked)
    return nu, nv, nr, m1, m2, blocked
