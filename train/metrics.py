"""Pose and trajectory metrics over the ordered view pairs of each tuple.

For views i != j the relative pose is ``T_ij = T_i^-1 T_j`` (camera-to-world poses ``T``).

* rotation error ``e_R``: the angle of ``R_ij^T R*_ij`` (degrees);
* translation error ``e_t``: the angle between ``t_ij`` and ``t*_ij``, sign-agnostic
  (``arccos |cos|``, so in [0, 90] degrees);
* ``RRA@30`` / ``RTA@30``: fraction of pairs with ``e_R < 30`` / ``e_t < 30``;
* ``mAA@30``: mean over integer thresholds tau = 1..30 of the fraction of pairs with
  ``max(e_R, e_t) < tau``;
* ``AUC@30``: the normalised area under that accuracy curve over the continuous range [0, 30],
  i.e. the mean over pairs of ``max(0, 1 - max(e_R, e_t) / 30)``;
* ``ATE``: root-mean-square distance between ground-truth camera centres and predicted ones after
  one Sim(3) Umeyama alignment of predicted onto ground-truth centres per tuple (ground-truth units).

Pooled metrics use all pairs of all tuples (ATE: the mean of the per-tuple values).

Pointmap metrics (one alignment per tuple, :func:`pointmap_metrics`), all in ground-truth units
(metres) in the ground truth's frame:

* alignment: Umeyama Sim(3) of the predicted points onto the ground-truth points of the pixels
  valid in both (the least-squares scale, rotation and shift), then rigid point-to-point ICP
  (nearest neighbours, :func:`icp_refine`) with the scale kept;
* ``Acc`` (accuracy): mean distance from each aligned predicted point to the nearest ground-truth
  point; ``Comp`` (completeness): mean distance from each ground-truth point to the nearest
  aligned predicted point;
* ``NC`` (normal consistency): mean ``|<n, n*>|`` of grid normals (:func:`grid_normals`) of points
  matched by nearest neighbour, the mean of both directions;
* ``scale``: the predicted scene's size over the true one, ``1 / s`` of the Umeyama scale ``s``
  (1 = metric).

Pooled pointmap metrics are the means of the per-tuple values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

THRESHOLD_DEG = 30.0


def _as_poses(p) -> np.ndarray:
    p = np.asarray(p, dtype=np.float64)
    if p.ndim != 3 or p.shape[1:] != (4, 4):
        raise ValueError(f"poses must be (N, 4, 4), got {p.shape}")
    return p


def relative_pose_errors(pred, gt) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and sign-agnostic translation-direction errors (degrees) of all ordered pairs."""
    pred, gt = _as_poses(pred), _as_poses(gt)
    if pred.shape != gt.shape:
        raise ValueError(f"pred and gt must have the same shape, got {pred.shape} and {gt.shape}")
    n = pred.shape[0]
    er, et = [], []
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            a = np.linalg.inv(pred[i]) @ pred[j]
            b = np.linalg.inv(gt[i]) @ gt[j]
            cos_r = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0
            er.append(np.degrees(np.arccos(np.clip(cos_r, -1.0, 1.0))))
            ta, tb = a[:3, 3], b[:3, 3]
            na, nb = np.linalg.norm(ta), np.linalg.norm(tb)
            if na < 1e-12 or nb < 1e-12:
                et.append(90.0 if max(na, nb) >= 1e-12 else 0.0)
            else:
                c = abs(float(ta @ tb) / (na * nb))
                et.append(np.degrees(np.arccos(min(c, 1.0))))
    return np.asarray(er), np.asarray(et)


def umeyama_sim3(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Scale s, rotation R, translation t minimising ``sum |dst - (s R src + t)|^2`` (Umeyama 1991)."""
    src, dst = np.asarray(src, np.float64), np.asarray(dst, np.float64)
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    var_s = (xs**2).sum() / len(src)
    cov = xd.T @ xs / len(src)
    u, d, vt = np.linalg.svd(cov)
    sign = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        sign[2, 2] = -1
    r = u @ sign @ vt
    s = float(np.trace(np.diag(d) @ sign) / var_s) if var_s > 1e-20 else 1.0
    return s, r, mu_d - s * r @ mu_s


def ate(pred, gt) -> float:
    """RMSE of camera centres after Sim(3) alignment of the prediction onto the ground truth."""
    pred, gt = _as_poses(pred), _as_poses(gt)
    cp, cg = pred[:, :3, 3], gt[:, :3, 3]
    s, r, t = umeyama_sim3(cp, cg)
    aligned = s * cp @ r.T + t
    return float(np.sqrt(((aligned - cg) ** 2).sum(-1).mean()))


@dataclass(frozen=True)
class PoseMetrics:
    rra30: float
    rta30: float
    maa30: float
    auc30: float
    ate: float
    pairs: int

    def to_dict(self) -> dict:
        """Metric names -> values; undefined values (a tuple without pairs) are None."""
        d = {"RRA@30": self.rra30, "RTA@30": self.rta30, "mAA@30": self.maa30, "AUC@30": self.auc30,
             "ATE": self.ate}
        out = {k: (None if v != v else float(v)) for k, v in d.items()}
        out["pairs"] = self.pairs
        return out


def pair_metrics(er: np.ndarray, et: np.ndarray, ate_value: float, thr: float = THRESHOLD_DEG) -> PoseMetrics:
    """The pair metrics of error arrays (degrees)."""
    if er.size == 0:
        return PoseMetrics(float("nan"), float("nan"), float("nan"), float("nan"), ate_value, 0)
    e = np.maximum(er, et)
    taus = np.arange(1, int(thr) + 1, dtype=np.float64)
    maa = float(np.mean([(e < tau).mean() for tau in taus]))
    auc = float(np.clip(1.0 - e / thr, 0.0, None).mean())
    return PoseMetrics(float((er < thr).mean()), float((et < thr).mean()), maa, auc, ate_value, int(er.size))


def evaluate_tuples(preds: list, gts: list) -> dict:
    """Per-tuple and pooled metrics of lists of (N_t, 4, 4) predicted and ground-truth poses."""
    if len(preds) != len(gts):
        raise ValueError("preds and gts must hold the same number of tuples")
    per, all_r, all_t, ates = [], [], [], []
    for p, g in zip(preds, gts):
        er, et = relative_pose_errors(p, g)
        a = ate(p, g)
        per.append(pair_metrics(er, et, a).to_dict())
        all_r.append(er)
        all_t.append(et)
        ates.append(a)
    pooled = pair_metrics(np.concatenate(all_r) if all_r else np.zeros(0),
                          np.concatenate(all_t) if all_t else np.zeros(0),
                          float(np.mean(ates)) if ates else float("nan"))
    return {"per_tuple": per, "pooled": pooled.to_dict()}


# ----------------------------------------------------------------------------------------------------
# Pointmap metrics: accuracy, completeness, normal consistency and the metric-scale ratio
# ----------------------------------------------------------------------------------------------------
#: metric clouds are subsampled to at most this many points each (a seeded draw)
MAX_POINTS = 100_000
#: ICP runs on at most this many predicted points against the subsampled ground-truth cloud
ICP_POINTS = 20_000
ICP_MAX_ITERATIONS = 30
#: ICP stops when an iteration lowers the mean nearest-neighbour distance by less than this fraction
ICP_TOLERANCE = 1e-6


def _check_shape(x, dims: tuple[int | None, ...], name: str) -> np.ndarray:
    """``x`` as an array whose shape matches ``dims`` (None: any size); ValueError naming it."""
    a = np.asarray(x)
    if a.ndim != len(dims) or any(d is not None and s != d for s, d in zip(a.shape, dims)):
        want = "(" + ", ".join("*" if d is None else str(d) for d in dims) + ")"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    return a


def _cloud(x, name: str) -> np.ndarray:
    """A finite (M, 3) point cloud as float64."""
    a = _check_shape(x, (None, 3), name).astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def _grids(points, valid, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Pointmaps (V, H, W, 3) as float64 and their validity (V, H, W) as bool; non-finite points
    count as invalid."""
    p = _check_shape(points, (None, None, None, 3), f"{name} points").astype(np.float64)
    if valid is None:
        v = np.ones(p.shape[:3], bool)
    else:
        v = _check_shape(valid, p.shape[:3], f"{name} valid").astype(bool)
    return p, v & np.all(np.isfinite(p), axis=-1)


@dataclass(frozen=True)
class Sim3:
    """``x -> s R x + t``: scale, rotation (3, 3), translation (3,)."""

    s: float
    r: np.ndarray
    t: np.ndarray

    def apply(self, points: np.ndarray) -> np.ndarray:
        """The transformed points (..., 3)."""
        return self.s * np.asarray(points, np.float64) @ self.r.T + self.t


def rigid_fit(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R and translation t minimising ``sum |dst - (R src + t)|^2`` (Umeyama without
    scale) for corresponding (M, 3) points, M >= 3."""
    src, dst = _cloud(src, "src"), _cloud(dst, "dst")
    if src.shape != dst.shape or len(src) < 3:
        raise ValueError(f"src and dst must be the same (M >= 3, 3) shape, got {src.shape} and {dst.shape}")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    u, _, vt = np.linalg.svd((dst - mu_d).T @ (src - mu_s))
    sign = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        sign[2, 2] = -1
    r = u @ sign @ vt
    return r, mu_d - r @ mu_s


def subsample(n: int, k: int, rng: np.random.Generator) -> np.ndarray:
    """Sorted indices of ``min(n, k)`` of ``range(n)`` drawn without replacement by ``rng`` (all of
    them, drawing nothing, when n <= k)."""
    if n <= k:
        return np.arange(n)
    return np.sort(rng.choice(n, size=k, replace=False))


def nearest_neighbours(query: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance (M,) from each query point (M, 3) to its nearest point of ``ref`` (K, 3), and that
    point's index (M,); same units as the points."""
    query, ref = _cloud(query, "query"), _cloud(ref, "ref")
    if len(ref) == 0:
        raise ValueError("ref must hold at least one point")
    d, i = cKDTree(ref).query(query)
    return d, i


def icp_refine(src: np.ndarray, dst: np.ndarray, init: Sim3, max_iterations: int = ICP_MAX_ITERATIONS,
               tolerance: float = ICP_TOLERANCE, max_pair_distance: float | None = None) -> tuple[Sim3, int]:
    """Rigid point-to-point ICP (Besl & McKay) of ``init.apply(src)`` onto ``dst`` without
    correspondences: each iteration pairs every moved source point with its nearest ``dst`` point
    (pairs farther than ``max_pair_distance``, in ``dst`` units, left out when it is set) and
    composes the rigid fit of the pairs. The scale stays ``init.s``: with nearest-neighbour pairs a
    free scale drifts towards shrinking the cloud onto its densest region, so the least-squares
    scale of the correspondences is kept.

    Stops after ``max_iterations``, or when the mean nearest-neighbour distance falls by less than
    ``tolerance`` times itself (or rises). Returns the transform with the lowest mean
    nearest-neighbour distance seen (never worse than ``init``) and the iterations run.
    """
    src, dst = _cloud(src, "src"), _cloud(dst, "dst")
    if len(src) == 0 or len(dst) == 0:
        raise ValueError("src and dst must hold at least one point")
    tree = cKDTree(dst)
    r, t = np.asarray(init.r, np.float64), np.asarray(init.t, np.float64)
    best, best_err, prev, it = (r, t), np.inf, np.inf, 0
    for it in range(max_iterations + 1):
        moved = init.s * src @ r.T + t
        d, idx = tree.query(moved)
        err = float(d.mean())
        if err < best_err:
            best, best_err = (r, t), err
        if it == max_iterations or prev - err <= tolerance * err:
            break
        keep = d <= max_pair_distance if max_pair_distance is not None else np.ones(len(d), bool)
        if keep.sum() < 3:
            break
        rd, td = rigid_fit(moved[keep], dst[idx[keep]])
        r, t, prev = rd @ r, rd @ t + td, err
    return Sim3(init.s, best[0], best[1]), it


def align_pointmaps(pred: np.ndarray, gt: np.ndarray, icp_src: np.ndarray, icp_dst: np.ndarray) -> tuple[Sim3, int]:
    """One alignment of a tuple's prediction onto its ground truth: Umeyama Sim(3) of the
    corresponding points ``pred`` -> ``gt`` (M, 3) (the same pixels), refined by :func:`icp_refine`
    of the predicted cloud ``icp_src`` onto the ground-truth cloud ``icp_dst``. Returns the
    transform (prediction -> ground-truth frame, ground-truth units) and the ICP iterations."""
    s, r, t = umeyama_sim3(_cloud(pred, "pred"), _cloud(gt, "gt"))
    return icp_refine(icp_src, icp_dst, Sim3(s, r, t))


def _axis_differences(p: np.ndarray, v: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Differences of the grids ``p`` (V, H, W, 3) along ``axis`` (1: rows, 2: columns): central
    where both neighbours are valid, else one-sided with the valid one; and where one exists."""
    n = p.shape[axis]
    lo = [slice(None)] * 4
    hi = [slice(None)] * 4
    lo[axis], hi[axis] = slice(0, n - 1), slice(1, n)
    step = p[tuple(hi)] - p[tuple(lo)]
    ok = v[tuple(hi[:3])] & v[tuple(lo[:3])]
    fwd, fwd_ok = np.zeros_like(p), np.zeros(v.shape, bool)  # p[i+1] - p[i] at i
    bwd, bwd_ok = np.zeros_like(p), np.zeros(v.shape, bool)  # p[i] - p[i-1] at i
    fwd[tuple(lo)], fwd_ok[tuple(lo[:3])] = step, ok
    bwd[tuple(hi)], bwd_ok[tuple(hi[:3])] = step, ok
    diff = np.where((fwd_ok & bwd_ok)[..., None], fwd + bwd, np.where(fwd_ok[..., None], fwd, bwd))
    return diff, fwd_ok | bwd_ok


def grid_normals(points: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Unit normals (V, H, W, 3) of pointmaps (V, H, W, 3) from finite differences along rows and
    columns of the grid (valid neighbours only: central differences, one-sided at a gap or an edge),
    in the points' frame, sign arbitrary; zero where a pixel or both neighbours along an axis are
    invalid or the differences are parallel. ``valid`` (V, H, W): pixel validity (default all)."""
    p, v = _grids(points, valid, "grid")
    du, ok_u = _axis_differences(p, v, 2)
    dv, ok_v = _axis_differences(p, v, 1)
    n = np.cross(du, dv)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    scale = np.maximum(np.linalg.norm(du, axis=-1) * np.linalg.norm(dv, axis=-1), 1e-300)[..., None]
    good = v & ok_u & ok_v & (norm[..., 0] > 1e-9 * scale[..., 0])
    return np.where(good[..., None], n / np.where(norm > 0, norm, 1.0), 0.0)


def resize_nearest(grid: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Per-view grids (V, H, W, ...) resampled to (V, h, w, ...) by nearest neighbour: target pixel
    centre (u + 0.5) / w of the width maps to source column floor((u + 0.5) W / w) (pixel centres
    at integers, docs/conventions.md); rows alike."""
    g = np.asarray(grid)
    if g.ndim < 3:
        raise ValueError(f"grid must have shape (V, H, W, ...), got {g.shape}")
    h, w = int(shape[0]), int(shape[1])
    if h < 1 or w < 1:
        raise ValueError(f"shape must be positive, got {shape}")
    rows = np.minimum(((np.arange(h) + 0.5) * g.shape[1] / h).astype(np.int64), g.shape[1] - 1)
    cols = np.minimum(((np.arange(w) + 0.5) * g.shape[2] / w).astype(np.int64), g.shape[2] - 1)
    return g[:, rows][:, :, cols]


def accuracy(pred: np.ndarray, gt: np.ndarray) -> float:
    """Mean distance from each predicted point (M, 3) to the nearest ground-truth point (K, 3)
    (units of the points; both in one frame, i.e. after the alignment)."""
    return float(nearest_neighbours(pred, gt)[0].mean())


def completeness(pred: np.ndarray, gt: np.ndarray) -> float:
    """Mean distance from each ground-truth point (K, 3) to the nearest predicted point (M, 3)."""
    return float(nearest_neighbours(gt, pred)[0].mean())


def normal_agreement(normals: np.ndarray, matched: np.ndarray) -> float:
    """Mean ``|<n, m>|`` over the rows of (M, 3) unit normals and their matches where both are
    non-zero (zero = no normal); NaN when no pair has both."""
    a = _check_shape(normals, (None, 3), "normals").astype(np.float64)
    b = _check_shape(matched, a.shape, "matched").astype(np.float64)
    both = (np.abs(a).sum(-1) > 0) & (np.abs(b).sum(-1) > 0)
    if not both.any():
        return float("nan")
    return float(np.abs((a[both] * b[both]).sum(-1)).mean())


def normal_consistency(pred: np.ndarray, pred_normals: np.ndarray, gt: np.ndarray, gt_normals: np.ndarray) -> float:
    """Normal consistency of two clouds in one frame: each point's normal against that of its nearest
    neighbour in the other cloud, ``mean |<n, n*>|`` in each direction, the mean of the two
    directions (1 = parallel normals everywhere). Normals (M, 3) / (K, 3), zero rows = none."""
    _, i = nearest_neighbours(pred, gt)
    _, j = nearest_neighbours(gt, pred)
    return _mean_of_directions(normal_agreement(pred_normals, np.asarray(gt_normals)[i]),
                               normal_agreement(gt_normals, np.asarray(pred_normals)[j]))


def _mean_of_directions(a: float, b: float) -> float:
    """The mean of the two directions' values, or the one that is defined."""
    vals = [x for x in (a, b) if x == x]
    return float(np.mean(vals)) if vals else float("nan")


@dataclass(frozen=True)
class PointmapMetrics:
    accuracy: float
    completeness: float
    normal_consistency: float
    scale_ratio: float
    points_pred: int
    points_gt: int
    icp_iterations: int

    def to_dict(self) -> dict:
        """Metric names -> values; undefined values are None."""
        d = {"Acc": self.accuracy, "Comp": self.completeness, "NC": self.normal_consistency,
             "scale": self.scale_ratio}
        out = {k: (None if v != v else float(v)) for k, v in d.items()}
        out.update(points_pred=self.points_pred, points_gt=self.points_gt, icp_iterations=self.icp_iterations)
        return out


POINTMAP_KEYS = ("Acc", "Comp", "NC", "scale")
_UNDEFINED = PointmapMetrics(float("nan"), float("nan"), float("nan"), float("nan"), 0, 0, 0)


def pointmap_metrics(pred_points: np.ndarray, pred_valid: np.ndarray | None, gt_points: np.ndarray,
                     gt_valid: np.ndarray, seed: int = 0, max_points: int = MAX_POINTS,
                     icp_points: int = ICP_POINTS, pred_normals: np.ndarray | None = None,
                     gt_normals: np.ndarray | None = None) -> PointmapMetrics:
    """Accuracy, completeness, normal consistency and metric-scale ratio of one tuple.

    ``pred_points`` (V, H, W, 3): predicted metric points, every view in the prediction's view-0
    frame; ``gt_points`` (V, H, W, 3): ground truth in metres in its own view-0 frame (the same
    grids: resize first, :func:`resize_nearest`); validity masks (V, H, W) (``pred_valid`` None: all
    predicted pixels). The predicted cloud is the pixels valid in both, the ground-truth cloud the
    ground-truth-valid pixels. One alignment (:func:`align_pointmaps`), then the metrics in metres in
    the ground truth's frame. Normals default to :func:`grid_normals` of each grid (pass them to
    take them from another grid, e.g. the prediction's native one). Clouds larger than
    ``max_points`` (and the ICP source beyond ``icp_points``) are subsampled by
    ``np.random.default_rng(seed)``: the result is a function of the inputs and ``seed``.
    Undefined (NaN) with fewer than 3 pixels valid in both.
    """
    pp, pv = _grids(pred_points, pred_valid, "pred")
    gp, gv = _grids(gt_points, gt_valid, "gt")
    if pp.shape != gp.shape:
        raise ValueError(f"pred and gt pointmaps must have the same shape, got {pp.shape} and {gp.shape}")
    pn = grid_normals(pp, pv) if pred_normals is None else _check_shape(pred_normals, pp.shape, "pred_normals")
    gn = grid_normals(gp, gv) if gt_normals is None else _check_shape(gt_normals, gp.shape, "gt_normals")
    both = pv & gv
    if both.sum() < 3:
        return _UNDEFINED
    rng = np.random.default_rng(seed)
    p_cloud, p_n = pp[both], pn[both]
    g_cloud, g_n = gp[gv], gn[gv]
    ip = subsample(len(p_cloud), max_points, rng)
    ig = subsample(len(g_cloud), max_points, rng)
    icp = ip[subsample(len(ip), icp_points, rng)]
    sim, iterations = align_pointmaps(p_cloud, gp[both], p_cloud[icp], g_cloud[ig])
    pa, pa_n = sim.apply(p_cloud[ip]), np.asarray(p_n[ip], np.float64) @ sim.r.T
    g_cloud, g_n = g_cloud[ig], g_n[ig]
    d_pg, i_pg = cKDTree(g_cloud).query(pa)
    d_gp, i_gp = cKDTree(pa).query(g_cloud)
    nc = _mean_of_directions(normal_agreement(pa_n, g_n[i_pg]), normal_agreement(g_n, pa_n[i_gp]))
    return PointmapMetrics(float(d_pg.mean()), float(d_gp.mean()), nc, 1.0 / sim.s, len(ip), len(ig), iterations)


def pool_pointmap_metrics(rows: list[dict]) -> dict:
    """Pooled pointmap metrics: the mean over tuples of each of ``POINTMAP_KEYS`` (tuples where it is
    None left out; None when no tuple has it) and the number of tuples (``pointmap_tuples``)."""
    out: dict = {}
    for k in POINTMAP_KEYS:
        vals = [r[k] for r in rows if r.get(k) is not None]
        out[k] = float(np.mean(vals)) if vals else None
    out["pointmap_tuples"] = len(rows)
    return out
