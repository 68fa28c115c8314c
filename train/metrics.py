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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
