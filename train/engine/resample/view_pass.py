"""The resampler's compiled view pass (numba): a whole view from its lattice in one pass.

:func:`fused_view` takes a lattice and its cell modes (:mod:`.lattice_pass`) and fills the view cell by
cell: the 1x and 2x maps interpolated or evaluated exactly (:func:`.exact_map.eval_batch`) per the
lattice's error bounds, the 2x RGB lookups and their box mean (:mod:`.panorama_lookups`), depth (the
1x centre's nearest panorama pixel, or the 2x valid-aware reduction), the nearest labels and the
albedo, validity and rays, without materialising any map.

``lenscope.train.engine._kernels.AVAILABLE`` is False when numba does not import; callers then
take the numpy + OpenCV path.
"""

from __future__ import annotations

import math

import numpy as np

from lenscope.train.engine import _kernels
from lenscope.train.engine.resample.exact_map import camera_params
from lenscope.train.engine.resample.panorama_lookups import AHEAD

#: the 2x map's pixel for an invalid sample: both bilinear taps outside the padded panorama
OUTSIDE = -4

if _kernels.AVAILABLE:
    from lenscope.camera_models.compiled import newton_stop
    from lenscope.train.engine.resample.exact_map import eval_batch
    from lenscope.train.engine.resample.panorama_lookups import (
        gather_centres,
        gather_rows,
        nearest,
        nearest_flat,
        to_fixed,
    )

    @_kernels.jit
    def _lerp2(c00, c01, c10, c11, tx, ty):
        """Bilinear interpolation in a cell (corners row-major, fractions tx, ty in [0, 1])."""
        return (1.0 - ty) * ((1.0 - tx) * c00 + tx * c01) + ty * ((1.0 - tx) * c10 + tx * c11)

    @_kernels.jit
    def _unwrap(u, ref, W):
        """Longitude ``u`` (panorama px) moved by a full turn to within half a turn of ``ref``."""
        if u - ref > 0.5 * W:
            return u - W
        if u - ref < -0.5 * W:
            return u + W
        return u

    @_kernels.jit
    def _wrap(u, W):
        """Longitude back into [-0.5, W - 0.5) (the equirect pixel range)."""
        if u < -0.5 or u >= W - 0.5:
            return (u + 0.5) % W - 0.5
        return u

    @_kernels.jit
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

    @_kernels.jit
    def _depth_sample(dep_img, u00, bu, cu, du, v00, bv, cv, dv, tx, ty, W, wrap):
        """The nearest depth at the cell fraction (tx, ty) of a bilinear cell ``u00 + bu tx + cu ty + du tx ty``."""
        us = u00 + bu * tx + cu * ty + du * tx * ty
        if wrap:
            us = _wrap(us, W)
        return nearest(dep_img, us + 1.0, v00 + bv * tx + cv * ty + dv * tx * ty + 1.0)

    @_kernels.jit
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
                        qdep[y - y0, x] = nearest_flat(dep_img.shape[0], dep_img.shape[1], uc + 1.0, vc + 1.0)
                    if has_alb:
                        qcx[y - y0, x], qcy[y - y0, x] = to_fixed(uc + 1.0), to_fixed(vc + 1.0)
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
                qix[r, 2 * x0 + k] = to_fixed(us + 1.0)
                qiy[r, 2 * x0 + k] = to_fixed(pv + qv * tx + 1.0)

    @_kernels.jit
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
                    eval_batch(model, p, tab, r_tab, R, W, H, qx, qy, cnt, stop, qu, qv, qok, qr)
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
                            qdep[y - y0, x] = nearest_flat(dep_img.shape[0], dep_img.shape[1], uc + 1.0, vc + 1.0)
                        if has_alb:
                            qcx[y - y0, x], qcy[y - y0, x] = to_fixed(uc + 1.0), to_fixed(vc + 1.0)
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
                                qix[r, xx] = to_fixed(us + 1.0) if ok2 else 32 * OUTSIDE
                                qiy[r, xx] = to_fixed(vs + 1.0) if ok2 else 32 * OUTSIDE
                            if depth_ss:
                                ds[s] = nearest(dep_img, us + 1.0, vs + 1.0) if ok2 else zero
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
                gather_rows(rgb_img, qix, qiy, y0, y1, out_rgb, ahead)
            if has_alb:
                gather_centres(alb_img, qcx, qcy, y0, y1, out_alb)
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
    maps followed by ``cv2.resize(INTER_AREA)`` gives (:func:`.panorama_lookups.lookup2`); a sample outside the valid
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
    stop = newton_stop(model, p, -step + off, (mx - 2) * step + off, -step + off, (my - 2) * step + off)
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
                       AHEAD if rgb is not None and _sparse(nodes_u, nodes_v, W, step) else 0,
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
