"""The resampler's compiled lattice (numba): exact nodes, error checks and cell modes in one pass.

:func:`lattice_modes` is ``lattice._lattice`` + ``lattice.cell_modes`` (their numpy reference,
:mod:`.lattice`) compiled: the exact map at the lattice's nodes and checks
(:func:`.exact_map.eval_batch`), each cell's interpolation error against the lattice's tolerances
and the modes :func:`.view_pass.fused_view` fills the cells by.

``lenscope.train.engine._kernels.AVAILABLE`` is False when numba does not import; callers then
take the numpy path.
"""

from __future__ import annotations

import math

import numpy as np

from lenscope.train.engine import _kernels
from lenscope.train.engine.resample.exact_map import camera_params

if _kernels.AVAILABLE:
    from lenscope.camera_models.compiled import newton_stop
    from lenscope.train.engine.resample.exact_map import eval_batch

if _kernels.AVAILABLE:
    @_kernels.jit
    def _wrap_du(a, W):
        """|a| modulo a full turn of ``W`` panorama px (``lattice._wrap_du``; the modulo only where
        it changes the value: x % W is x for x in [0, W))."""
        t = a + 0.5 * W
        if not 0.0 <= t < W:
            t = t % W
        return abs(t - 0.5 * W)

    @_kernels.jit
    def _alt_u(u, W):
        return u + W if u < 0.5 * W - 0.5 else u

    @_kernels.jit
    def _ang(ax, ay, az, bx, by, bz):
        """Sine of the angle between ``a`` and the unit ``b`` (``lattice._lattice``'s ``ang``)."""
        n = max(math.sqrt(ax * ax + ay * ay + az * az), 1e-12)
        c = (ax * bx + ay * by + az * bz) / n
        return math.sqrt(max(0.0, 1.0 - c * c))

    @_kernels.jit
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

    @_kernels.jit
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
        stop = newton_stop(model, p, -step + off, nx * step + off, -step + off, ny * step + off)
        nva = np.empty((my, mx), dtype=np.bool_)
        px, py = np.empty(mx), np.empty(mx)
        for i in range(mx):
            px[i] = (i - 1) * step + off
        for j in range(my):  # the nodes, row by row straight into the outputs
            py[:] = (j - 1) * step + off
            eval_batch(model, p, tab, r_tab, R, W, H, px, py, mx, stop, nu[j], nv[j], nva[j], nr[j])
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
        eval_batch(model, p, tab, r_tab, R, W, H, px, py, k, stop, qu, qv, qok, qr)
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
