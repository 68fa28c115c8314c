"""The training objective (paper, Eqs. 2-4): solid-angle weights, the vMF ray term and the robust
MapAnything terms.

Conventions: tensors follow docs/tuples.md (``B`` tuples of ``K`` views at one bucket ``(h, w)``);
rays are unit vectors in the OpenCV camera frame, depth is along the ray, poses are camera-to-world
in the first view's frame, quaternions (w, x, y, z).

Exact forms used here (where the paper leaves a choice):

* Robust penalty (Barron, alpha = 0.5, c = 0.05) of a residual vector e:
  ``rho(e) = |a-2|/a * ((|e|^2 / c^2 / |a-2| + 1)^(a/2) - 1)``.
* Normalisation: predicted points are divided by the mean distance to the origin of the predicted
  world points over the ground-truth-valid pixels of all views of the tuple; ground truth by the same
  statistic of its own world points. Camera-frame points, depth and translations use the same factor.
* Log space: ``f(x) = x / |x| * log(1 + |x|)`` for vectors (points, translations) and
  ``f(d) = log(1 + d)`` for depth (d >= 0); residuals are ``f(pred) - f(gt)``.
* Quaternion term: ``rho(q - s q*)`` with ``s = +-1`` chosen to make the residual smaller; no log.
* Scale term: ``rho(log s - log s*)`` (the metric scale s* is the mean distance of the ground-truth
  world points, docs/tuples.md).
* Normal term: ``1 - <n, n*>`` with n the unit normal of the camera-frame pointmap from forward
  differences ``(P[v, u+1] - P[v, u]) x (P[v+1, u] - P[v, u])``, where all three pixels are valid.
* Log-depth-gradient term: ``|dlog d/du - dlog d*/du| + |dlog d/dv - dlog d*/dv|`` (forward differences,
  both pixels valid).
* Mask term: binary cross-entropy of the validity logit against the mask, over all pixels.
* Pose terms: for view position i the mean over tuples of the absolute term plus the mean over tuples
  and all j != i of the relative term of ``T_i^-1 T_j``.
* Averaging: a dense term of view position i is ``sum_b,p w m v / sum_b,p m`` (weights w are the
  solid-angle weights for the ray, depth and point terms, 1 otherwise); the ray and mask terms use all
  pixels (``sum_b,p w v / (B h w)``). Terms are summed over view positions i, combined with the weights
  of Eq. 4 and the total is scaled by ``2 / K``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from lenscope.train.model import quat_to_rotmat

KAPPA = math.exp(3.0)


@dataclass(frozen=True)
class LossConfig:
    """Weights, constants and per-stage switches of Eq. 4 (the ``[loss]`` section of a config).

    Stage 3 uses the whole objective (the defaults); Stage 2 trains without Eqs. 2-3 (uniform pixel
    weights, the ray term as MapAnything's robust residual) and without the panorama wrap.
    """

    solid_angle: bool = True  #: Eq. 2: weight ray, depth and point terms by the solid angle (else 1)
    ray: str = "vmf"  #: "vmf" (Eq. 3) or "robust" (MapAnything's rho on ray-direction residuals)
    panorama_wrap: bool = True  #: the dense head wraps the token grid of views flagged as panoramas
    kappa: float = KAPPA  #: vMF concentration
    alpha: float = 0.5  #: Barron shape
    c: float = 0.05  #: Barron scale
    conf_reg: float = 0.2  #: confidence regulariser in c * rho - conf_reg * log c
    w_world: float = 1.0
    w_cam: float = 0.1
    w_depth: float = 0.1
    w_quat: float = 0.1
    w_trans: float = 0.1
    w_normal: float = 0.3
    w_grad: float = 0.3
    w_scale: float = 0.1
    w_ray: float = 0.1
    w_mask: float = 0.03


# ----------------------------------------------------------------------------------------------------
# Building blocks
# ----------------------------------------------------------------------------------------------------
def barron(sq: torch.Tensor, alpha: float = 0.5, c: float = 0.05) -> torch.Tensor:
    """Barron's general robust penalty of residuals with squared norm ``sq``."""
    a2 = abs(alpha - 2.0)
    return a2 / alpha * ((sq / (c * c) / a2 + 1.0) ** (alpha / 2.0) - 1.0)


def log_vec(x: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """``x / |x| * log(1 + |x|)`` along the last axis (zero stays zero)."""
    n = torch.linalg.vector_norm(x, dim=-1, keepdim=True)
    return x * (torch.log1p(n) / n.clamp_min(eps))


def vmf_log_normaliser(kappa: float) -> float:
    """``log(4 pi sinh(k) / k)``, computed as ``log 4pi + k + log1p(-e^-2k) - log 2 - log k``."""
    if kappa <= 0:
        raise ValueError(f"kappa must be > 0, got {kappa}")
    return math.log(4 * math.pi) + kappa + math.log1p(-math.exp(-2 * kappa)) - math.log(2.0) - math.log(kappa)


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product of (..., 4) (w, x, y, z) quaternions."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], dim=-1)


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    return q * torch.tensor([1.0, -1.0, -1.0, -1.0], dtype=q.dtype, device=q.device)


def relative_poses(quat: torch.Tensor, trans: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """All ``T_i^-1 T_j``: (B, K, 4), (B, K, 3) -> q_ij (B, K, K, 4), t_ij (B, K, K, 3)."""
    qi, qj = quat[:, :, None], quat[:, None, :]
    q_rel = quat_mul(quat_conj(qi).expand(-1, -1, quat.shape[1], -1), qj.expand(-1, quat.shape[1], -1, -1))
    rot = quat_to_rotmat(quat)  # (B, K, 3, 3)
    dt = trans[:, None, :, :] - trans[:, :, None, :]  # t_j - t_i at [i, j]
    t_rel = torch.einsum("bkji,bkmj->bkmi", rot, dt)  # R_i^T (t_j - t_i)
    return q_rel, t_rel


def quat_sq_residual(q: torch.Tensor, q_gt: torch.Tensor) -> torch.Tensor:
    """``min(|q - q*|^2, |q + q*|^2)`` over the last axis."""
    return torch.minimum(((q - q_gt) ** 2).sum(-1), ((q + q_gt) ** 2).sum(-1))


def per_view_mean(v: torch.Tensor, mask: torch.Tensor, weight: torch.Tensor | None = None) -> torch.Tensor:
    """``sum_b,p w m v / sum_b,p m`` for each view position: (B, K, ...) -> (K,)."""
    m = mask.to(v.dtype)
    w = m if weight is None else m * weight
    dims = [0] + list(range(2, v.ndim))
    return (w * v).sum(dims) / m.sum(dims).clamp_min(1.0)


def scene_norm(points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean distance to the origin of the valid points of each tuple: (B, K, h, w, 3) -> (B,)."""
    m = mask.to(points.dtype)
    dist = torch.linalg.vector_norm(points, dim=-1)
    return ((dist * m).sum((1, 2, 3)) / m.sum((1, 2, 3)).clamp_min(1.0)).clamp_min(1e-6)


def pointmap_normals(p: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Unit normals from forward differences of (..., H, W, 3) points -> (..., H-1, W-1, 3), valid."""
    du = p[..., :-1, 1:, :] - p[..., :-1, :-1, :]
    dv = p[..., 1:, :-1, :] - p[..., :-1, :-1, :]
    n = torch.cross(du, dv, dim=-1)
    norm = torch.linalg.vector_norm(n, dim=-1, keepdim=True)
    valid = mask[..., :-1, :-1] & mask[..., :-1, 1:] & mask[..., 1:, :-1] & (norm[..., 0] > 1e-12)
    return n / norm.clamp_min(1e-12), valid


# ----------------------------------------------------------------------------------------------------
# The terms (each returns (K,) per view position, or a scalar)
# ----------------------------------------------------------------------------------------------------
def ray_term(rays: torch.Tensor, rays_gt: torch.Tensor, weights: torch.Tensor, kappa: float = KAPPA) -> torch.Tensor:
    """Eq. 3 per view position, averaged over tuples and all pixels: (K,)."""
    nll = -kappa * (rays * rays_gt).sum(-1) + vmf_log_normaliser(kappa)
    return per_view_mean(nll, torch.ones_like(nll, dtype=torch.bool), weights)


def robust_ray_term(rays: torch.Tensor, rays_gt: torch.Tensor, weights: torch.Tensor, alpha: float = 0.5,
                    c: float = 0.05) -> torch.Tensor:
    """MapAnything's ray term: ``rho(r - r*)`` per view position over all pixels: (K,)."""
    res = barron(((rays - rays_gt) ** 2).sum(-1), alpha, c)
    return per_view_mean(res, torch.ones_like(res, dtype=torch.bool), weights)


def normal_term(p: torch.Tensor, p_gt: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    n, valid = pointmap_normals(p, mask)
    n_gt, valid_gt = pointmap_normals(p_gt, mask)
    return per_view_mean(1.0 - (n * n_gt).sum(-1), valid & valid_gt)


def log_depth_grad_term(depth: torch.Tensor, depth_gt: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    ld, lg = torch.log(depth.clamp_min(1e-6)), torch.log(depth_gt.clamp_min(1e-6))
    gu = ((ld[..., :, 1:] - ld[..., :, :-1]) - (lg[..., :, 1:] - lg[..., :, :-1])).abs()
    gv = ((ld[..., 1:, :] - ld[..., :-1, :]) - (lg[..., 1:, :] - lg[..., :-1, :])).abs()
    mu = mask[..., :, 1:] & mask[..., :, :-1]
    mv = mask[..., 1:, :] & mask[..., :-1, :]
    return per_view_mean(gu, mu) + per_view_mean(gv, mv)


def mask_term(logit: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    bce = F.binary_cross_entropy_with_logits(logit, mask.to(logit.dtype), reduction="none")
    return per_view_mean(bce, torch.ones_like(mask, dtype=torch.bool))


def pose_terms(quat, trans, quat_gt, trans_gt, norm, norm_gt, alpha=0.5, c=0.05) -> tuple[torch.Tensor, torch.Tensor]:
    """Quaternion and translation terms per view position (K,), absolute plus all pairwise relative."""
    k = quat.shape[1]
    t, t_gt = trans / norm[:, None, None], trans_gt / norm_gt[:, None, None]
    q_abs = barron(quat_sq_residual(quat, quat_gt), alpha, c).mean(0)
    t_abs = barron(((log_vec(t) - log_vec(t_gt)) ** 2).sum(-1), alpha, c).mean(0)
    if k < 2:
        return q_abs, t_abs
    qr, tr = relative_poses(quat, t)
    qr_gt, tr_gt = relative_poses(quat_gt, t_gt)
    off = ~torch.eye(k, dtype=torch.bool, device=quat.device)
    q_rel = barron(quat_sq_residual(qr, qr_gt), alpha, c)  # (B, K, K)
    t_rel = barron(((log_vec(tr) - log_vec(tr_gt)) ** 2).sum(-1), alpha, c)
    denom = quat.shape[0] * (k - 1)
    q_rel = (q_rel * off).sum((0, 2)) / denom
    t_rel = (t_rel * off).sum((0, 2)) / denom
    return q_abs + q_rel, t_abs + t_rel


def world_points_gt(batch: dict) -> torch.Tensor:
    """X*_i = R_i (d r) + t_i in the first view's frame: (B, K, h, w, 3)."""
    p = batch["depth"].unsqueeze(-1) * batch["rays"]
    return torch.einsum("bkij,bkhwj->bkhwi", batch["cam_R"], p) + batch["cam_t"][:, :, None, None, :]


DENSE_KEYS = ("rays", "depth", "mask", "weights")
PRED_DENSE_KEYS = ("rays", "depth", "conf", "mask_logit", "cam_points", "world_points")


def view_slices(pred: dict, batch: dict) -> list[tuple[dict, dict]]:
    """(pred, batch) of each view position as K = 1 tensors (B, 1, h_i, w_i, ...): the dense keys of a
    per-view-shape batch are lists of K tensors (B, h_i, w_i, ...); a one-bucket batch gives one slice
    holding every view."""
    if not isinstance(batch["rays"], (list, tuple)):
        return [(pred, batch)]
    out = []
    for i in range(len(batch["rays"])):
        b = {k: batch[k][i].unsqueeze(1) for k in DENSE_KEYS}
        b.update(cam_R=batch["cam_R"][:, i:i + 1], cam_t=batch["cam_t"][:, i:i + 1])
        out.append(({k: pred[k][i].unsqueeze(1) for k in PRED_DENSE_KEYS}, b))
    return out


def reconstruction_loss(pred: dict, batch: dict, cfg: LossConfig | None = None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Eq. 4 for one batch: the scalar total and each (weighted-free) term summed over view positions.

    A batch of one bucket holds (B, K, h, w, ...) tensors; a per-view-shape batch (Stage 2's per-view
    buckets) holds lists of K (B, h_i, w_i, ...) tensors for its dense keys (and ``pred`` likewise):
    every dense term is then taken per view, the scene normalisation over all views of a tuple.
    """
    cfg = cfg or LossConfig()
    if cfg.ray not in ("vmf", "robust"):
        raise ValueError(f"ray: must be 'vmf' or 'robust', got {cfg.ray!r}")
    k = batch["cam_t"].shape[1]
    views = view_slices(pred, batch)
    x_gts = [world_points_gt(bv) for _, bv in views]
    masks = [bv["mask"].bool() for _, bv in views]

    def norm(points: list[torch.Tensor]) -> torch.Tensor:
        if len(points) == 1:
            return scene_norm(points[0], masks[0])
        num = sum((torch.linalg.vector_norm(p, dim=-1) * m).sum((1, 2, 3)) for p, m in zip(points, masks))
        den = sum(m.to(points[0].dtype).sum((1, 2, 3)) for m in masks)
        return (num / den.clamp_min(1.0)).clamp_min(1e-6)

    n_gt = norm(x_gts)
    n_pr = norm([pv["world_points"] for pv, _ in views])
    dense = [_dense_terms(pv, bv, x_gt, mask, n_pr, n_gt, cfg) for (pv, bv), x_gt, mask in zip(views, x_gts, masks)]
    terms = {key: torch.cat([d[key] for d in dense]).sum() for key in dense[0]}
    quat, trans = pose_terms(pred["quat"], pred["trans"], batch["cam_quat"], batch["cam_t"], n_pr, n_gt,
                             cfg.alpha, cfg.c)
    scale = barron((torch.log(pred["scale"].clamp_min(1e-6)) - torch.log(batch["scale"].clamp_min(1e-6))) ** 2,
                   cfg.alpha, cfg.c).mean()
    terms = {"world": terms["world"], "cam": terms["cam"], "depth": terms["depth"], "quat": quat.sum(),
             "trans": trans.sum(), "normal": terms["normal"], "grad": terms["grad"], "scale": scale,
             "ray": terms["ray"], "mask": terms["mask"]}
    total = (cfg.w_world * terms["world"] + cfg.w_cam * terms["cam"] + cfg.w_depth * terms["depth"] + cfg.w_quat * terms["quat"]
             + cfg.w_trans * terms["trans"] + cfg.w_normal * terms["normal"] + cfg.w_grad * terms["grad"]
             + cfg.w_scale * terms["scale"] + cfg.w_ray * terms["ray"] + cfg.w_mask * terms["mask"])
    return total * (2.0 / k), terms


def _dense_terms(pred: dict, batch: dict, x_gt: torch.Tensor, mask: torch.Tensor, n_pr: torch.Tensor,
                 n_gt: torch.Tensor, cfg: LossConfig) -> dict[str, torch.Tensor]:
    """The per-pixel terms of Eq. 4 for the views of one slice: each (K_slice,)."""
    w = batch["weights"] if cfg.solid_angle else torch.ones_like(batch["weights"])
    rays_gt, depth_gt = batch["rays"], batch["depth"]
    s4 = (slice(None), None, None, None, None)
    s3 = (slice(None), None, None, None)

    def rho_vec(p, g):
        return barron(((log_vec(p) - log_vec(g)) ** 2).sum(-1), cfg.alpha, cfg.c)

    rho_world = rho_vec(pred["world_points"] / n_pr[s4], x_gt / n_gt[s4])
    conf = pred["conf"]
    world = per_view_mean(conf * rho_world - cfg.conf_reg * torch.log(conf), mask, w)
    p_pr = pred["cam_points"] / n_pr[s4]
    p_gt = depth_gt.unsqueeze(-1) * rays_gt / n_gt[s4]
    cam = per_view_mean(rho_vec(p_pr, p_gt), mask, w)
    d_res = torch.log1p(pred["depth"] / n_pr[s3]) - torch.log1p(depth_gt / n_gt[s3])
    depth = per_view_mean(barron(d_res**2, cfg.alpha, cfg.c), mask, w)
    if cfg.ray == "vmf":
        ray = ray_term(pred["rays"], rays_gt, w, cfg.kappa)
    else:
        ray = robust_ray_term(pred["rays"], rays_gt, w, cfg.alpha, cfg.c)
    return {"world": world, "cam": cam, "depth": depth, "normal": normal_term(p_pr, p_gt, mask),
            "grad": log_depth_grad_term(pred["depth"], depth_gt, mask), "ray": ray,
            "mask": mask_term(pred["mask_logit"], mask)}
