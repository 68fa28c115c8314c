"""Eq. 1's online covisibility in two compiled passes (numba) around the projection into view j:
the same float64 arithmetic as :func:`.covis_online.directional_covisibility`'s numpy path.
"""

from __future__ import annotations

import math

import numpy as np

from lenscope.train.engine import _kernels

if _kernels.AVAILABLE:
    @_kernels.jit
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

    @_kernels.jit
    def _dot3_einsum(r, v, u, y0, y1, y2):
        """``np.einsum("ij,ij->i")`` of one ray (as float64) with (y0, y1, y2): numpy's SIMD
        sum of the three products, (p0 + p2) + p1."""
        return (np.float64(r[v, u, 0]) * y0 + np.float64(r[v, u, 2]) * y2) + np.float64(r[v, u, 1]) * y1

    @_kernels.jit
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
