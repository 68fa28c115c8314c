"""Online covisibility of sampled views (paper, Eq. 1) and the connectivity test of a tuple.

A valid pixel p of view i, with world point ``X = R_i d_i(p) r_i(p) + t_i``, is covisible in view j
when ``Y = R_j^T (X - t_j)`` projects through j's camera model (in front of j, inside its valid
area), the nearest pixel q* of that projection is a valid pixel of j whose ray is within 3.6 degrees
of ``Y / |Y|``, and ``| |Y| - d_j(q*) | <= 0.10 m + 0.05 d_j(q*)`` (not occluded).

Nearest ray: the paper's ``q* = argmax_q <Y/|Y|, r_j(q)>`` over the valid pixels of j is found by
projecting Y through j's model, rounding to the nearest pixel (clamped into the image, so points
just outside the frame still meet the border rays) and taking the best valid ray of that pixel's
3x3 neighbourhood. The projection is the exact continuous maximiser (its ray *is* Y/|Y|), so this
is the argmax except where the nearest valid ray lies more than one pixel away (a hole in j's mask
wider than a pixel) or the point does not project at all (behind a rectilinear camera, where the
best ray is far beyond the 3.6 degree gate anyway). The tests compare it with the brute-force
argmax.

``cov(i -> j)`` is the share of the valid pixels of i that pass; ``c_ij`` is the mean of both
directions; a tuple is kept when the graph with edges ``c_ij > 0.25`` is connected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lenscope.train.engine import _kernels, covis_kernels
from lenscope.train.engine.projection import project_points
from lenscope.train.engine.resample import rotate_rows

ANGLE_DEG = 3.6
ABS_TOL = 0.10
REL_TOL = 0.05
EDGE = 0.25


@dataclass
class CheckView:
    """A low-resolution view for the check: camera, rays (h, w, 3), depth (h, w), mask, pose."""

    camera: Any
    rays: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    R: np.ndarray  #: camera-to-world rotation (3, 3)
    t: np.ndarray  #: optical centre (3,), metres


def directional_covisibility(vi: CheckView, vj: CheckView, angle_deg: float = ANGLE_DEG,
                             abs_tol: float = ABS_TOL, rel_tol: float = REL_TOL) -> float:
    """cov(i -> j): the share of the valid pixels of i whose points are seen unoccluded by j."""
    m = vi.mask
    n = int(m.sum())
    if n == 0:
        return 0.0
    if _kernels.AVAILABLE:  # the same arithmetic in two compiled passes around j's projection
        Y, ny = covis_kernels.covis_points(vi.rays, vi.depth, m, vi.R, vi.t, vj.R, vj.t)
        proj = project_points(vj.camera, Y)
        pix, ok = proj if proj is not None else vj.camera.project(Y)
        gate = math.cos(math.radians(angle_deg))
        return float(covis_kernels.covis_count(Y, ny, pix, ok, vj.rays, vj.mask, vj.depth, gate, abs_tol, rel_tol)) / n
    P = vi.rays[m].astype(np.float64) * vi.depth[m, None].astype(np.float64)
    X = rotate_rows(P, vi.R) + vi.t
    Y = rotate_rows(X - vj.t, vj.R.T)  # R_j^T (X - t_j), row form
    ny = np.linalg.norm(Y, axis=-1)
    pix, ok = vj.camera.project(Y)
    ok = np.asarray(ok, dtype=bool) & (ny > 1e-9)
    pix = np.asarray(pix, dtype=np.float64)
    ok &= np.isfinite(pix).all(-1) & (np.abs(pix) < 1e7).all(-1)
    pix = np.where(ok[:, None], pix, 0.0)
    h, w = vj.mask.shape
    # nearest pixel of the projection, clamped into the image, then the best valid ray of its
    # 3x3 neighbourhood (the paper's argmax over the valid rays, up to the pixel pitch)
    qu0 = np.clip(np.rint(pix[:, 0]).astype(np.int64), 0, w - 1)
    qv0 = np.clip(np.rint(pix[:, 1]).astype(np.int64), 0, h - 1)
    yn = Y / np.maximum(ny, 1e-12)[:, None]
    gate = math.cos(math.radians(angle_deg))
    bu, bv = qu0, qv0
    best = np.where(vj.mask[qv0, qu0], np.einsum("ij,ij->i", vj.rays[qv0, qu0].astype(np.float64), yn), -2.0)
    # the 3x3 search only where the nearest pixel is invalid or misses the gate
    redo = np.nonzero(ok & (best < gate))[0]
    if redo.size:
        bu, bv, best = bu.copy(), bv.copy(), best.copy()
        yr = yn[redo]
        for dv in (-1, 0, 1):
            for du in (-1, 0, 1):
                cu = np.clip(qu0[redo] + du, 0, w - 1)
                cv = np.clip(qv0[redo] + dv, 0, h - 1)
                cos = np.einsum("ij,ij->i", vj.rays[cv, cu].astype(np.float64), yr)
                cos = np.where(vj.mask[cv, cu], cos, -2.0)
                better = cos > best[redo]
                best[redo] = np.where(better, cos, best[redo])
                bu[redo] = np.where(better, cu, bu[redo])
                bv[redo] = np.where(better, cv, bv[redo])
    ok &= best >= gate
    dq = vj.depth[bv, bu].astype(np.float64)
    ok &= np.abs(ny - dq) <= abs_tol + rel_tol * dq
    return float(ok.sum()) / n


def covisibility_matrix(views: list[CheckView], **kw) -> np.ndarray:
    """(K, K) symmetric c_ij = (cov(i->j) + cov(j->i)) / 2, 1 on the diagonal, float64."""
    K = len(views)
    d = np.eye(K)
    for i in range(K):
        for j in range(K):
            if i != j:
                d[i, j] = directional_covisibility(views[i], views[j], **kw)
    c = 0.5 * (d + d.T)
    np.fill_diagonal(c, 1.0)
    return c


def components(c: np.ndarray, threshold: float = EDGE) -> list[list[int]]:
    """Connected components of the graph with edges ``c_ij > threshold``, largest first
    (ties: the one holding the smallest index first)."""
    K = c.shape[0]
    seen = np.zeros(K, dtype=bool)
    comps = []
    for s in range(K):
        if seen[s]:
            continue
        stack, comp = [s], []
        seen[s] = True
        while stack:
            a = stack.pop()
            comp.append(a)
            for b in np.nonzero((c[a] > threshold) & ~seen)[0]:
                seen[b] = True
                stack.append(int(b))
        comps.append(sorted(comp))
    comps.sort(key=lambda x: (-len(x), x[0]))
    return comps


def is_connected(c: np.ndarray, threshold: float = EDGE) -> bool:
    """True when the graph with edges ``c_ij > threshold`` is connected."""
    return len(components(c, threshold)) == 1
