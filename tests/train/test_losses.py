"""Each loss term on small cases computed by hand (numbers written out, not by calling the code)."""

import math

import pytest
import torch

from lenscope.train import losses as L
from lenscope.train.engine.tuples import solid_angle_weights


def engine_weights(rays: torch.Tensor) -> torch.Tensor:
    """The tuple engine's Eq. 2 weights of (B, K, h, w, 3) rays (every ray valid), as a tensor."""
    r = rays.numpy().astype("float32")
    valid = r[..., 0] == r[..., 0]
    out = [[solid_angle_weights(r[i, j], valid[i, j]) for j in range(r.shape[1])] for i in range(r.shape[0])]
    return torch.tensor(__import__("numpy").array(out))

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/train/conftest.py


KAPPA = math.exp(3.0)


def test_barron_by_hand():
    # |e| = c: x = 1, rho = 3 * ((1 / 1.5 + 1) ** 0.25 - 1)
    assert math.isclose(L.barron(torch.tensor(0.05**2)).item(), 3 * ((5 / 3) ** 0.25 - 1), rel_tol=1e-6)
    assert L.barron(torch.tensor(0.0)).item() == 0.0
    # |e| = 0.3: x = 36, rho = 3 * ((36 / 1.5 + 1) ** 0.25 - 1) = 3 * (25 ** 0.25 - 1)
    assert math.isclose(L.barron(torch.tensor(0.09)).item(), 3 * (math.sqrt(5) - 1), rel_tol=1e-6)


def test_vmf_constant_is_stable():
    direct = math.log(4 * math.pi * math.sinh(KAPPA) / KAPPA)
    assert math.isclose(L.vmf_log_normaliser(KAPPA), direct, rel_tol=1e-12)
    # kappa = 1000: sinh overflows; log(4 pi sinh k / k) -> k + log(2 pi / k)
    assert math.isclose(L.vmf_log_normaliser(1000.0), 1000.0 + math.log(2 * math.pi / 1000.0), rel_tol=1e-12)


def test_log_vec_by_hand():
    out = L.log_vec(torch.tensor([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]]))
    assert torch.allclose(out[0], torch.tensor([0.6, 0.8, 0.0]) * math.log(6.0))
    assert torch.equal(out[1], torch.zeros(3))


def test_ray_term_by_hand():
    gt = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]).reshape(1, 1, 1, 2, 3)
    pred = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]).reshape(1, 1, 1, 2, 3)  # right, orthogonal
    w = torch.tensor([1.5, 0.5]).reshape(1, 1, 1, 2)
    c = math.log(4 * math.pi * math.sinh(KAPPA) / KAPPA)
    expect = (1.5 * (-KAPPA + c) + 0.5 * (0.0 + c)) / 2
    assert math.isclose(L.ray_term(pred, gt, w).item(), expect, rel_tol=1e-5)


def test_per_view_mean_pools_tuples_by_view_position():
    v = torch.tensor([[[1.0, 2.0], [10.0, 20.0]], [[3.0, 5.0], [30.0, 40.0]]]).reshape(2, 2, 1, 2)
    m = torch.tensor([[[1, 1], [1, 0]], [[0, 1], [1, 1]]], dtype=torch.bool).reshape(2, 2, 1, 2)
    out = L.per_view_mean(v, m)
    # view 0: (1 + 2 + 5) / 3; view 1: (10 + 30 + 40) / 3
    assert torch.allclose(out, torch.tensor([8 / 3, 80 / 3]))


def test_quaternion_term_uses_the_nearer_sign():
    q = torch.tensor([[[0.6, 0.8, 0.0, 0.0]]])
    t = torch.zeros(1, 1, 3)
    one = torch.ones(1)
    q_term, t_term = L.pose_terms(-q, t, q, t, one, one)
    assert q_term.item() == 0.0 and t_term.item() == 0.0
    # q = (1, 0, 0, 0) vs q* = (0.6, 0.8, 0, 0): |q - q*|^2 = 0.16 + 0.64 = 0.8, |q + q*|^2 = 2.56 + 0.64
    q_term, _ = L.pose_terms(torch.tensor([[[1.0, 0, 0, 0]]]), t, q, t, one, one)
    assert math.isclose(q_term.item(), 3 * ((0.8 / 0.0025 / 1.5 + 1) ** 0.25 - 1), rel_tol=1e-5)


def test_relative_poses_by_hand():
    s = math.sqrt(0.5)
    quat = torch.tensor([[[1.0, 0, 0, 0], [s, 0, 0, s]]])  # view 1: 90 deg about z
    trans = torch.tensor([[[0.0, 0, 0], [1.0, 0, 0]]])
    q_rel, t_rel = L.relative_poses(quat, trans)
    assert torch.allclose(q_rel[0, 0, 1], torch.tensor([s, 0, 0, s]), atol=1e-6)
    assert torch.allclose(t_rel[0, 0, 1], torch.tensor([1.0, 0, 0]), atol=1e-6)
    # T_1^-1 T_0: rotation -90 deg about z, translation -R_1^T t_1 = -(0, -1, 0) = (0, 1, 0)
    assert torch.allclose(q_rel[0, 1, 0], torch.tensor([s, 0, 0, -s]), atol=1e-6)
    assert torch.allclose(t_rel[0, 1, 0], torch.tensor([0.0, 1.0, 0]), atol=1e-6)


def test_translation_pose_term_by_hand():
    q = torch.tensor([[[1.0, 0, 0, 0]]])
    # normalised by 2 and 1: t / n = (1, 0, 0) against (0, 0, 0): f = (log 2, 0, 0)
    _, t_term = L.pose_terms(q, torch.tensor([[[2.0, 0, 0]]]), q, torch.zeros(1, 1, 3), torch.tensor([2.0]),
                             torch.ones(1))
    assert math.isclose(t_term.item(), 3 * ((math.log(2) ** 2 / 0.0025 / 1.5 + 1) ** 0.25 - 1), rel_tol=1e-5)


def test_normal_term_by_hand():
    u = torch.arange(3.0)
    vv, uu = torch.meshgrid(u, u, indexing="ij")
    a = 0.5
    flat = torch.stack([uu, vv, torch.ones_like(uu)], -1)[None, None]
    tilt = torch.stack([uu, vv, 1 + a * uu], -1)[None, None]
    m = torch.ones(1, 1, 3, 3, dtype=torch.bool)
    assert L.normal_term(flat, flat, m).abs().item() < 1e-7
    # n = (-a, 0, 1) / sqrt(1 + a^2) against (0, 0, 1)
    assert math.isclose(L.normal_term(tilt, flat, m).item(), 1 - 1 / math.sqrt(1 + a * a), rel_tol=1e-6)


def test_log_depth_gradient_term_by_hand():
    gt = torch.full((1, 1, 2, 3), 2.0)
    u = torch.arange(3.0).expand(2, 3)[None, None]
    m = torch.ones(1, 1, 2, 3, dtype=torch.bool)
    assert L.log_depth_grad_term(3 * gt, gt, m).abs().item() < 1e-6  # scale-free
    assert math.isclose(L.log_depth_grad_term(gt * torch.exp(0.1 * u), gt, m).item(), 0.1, rel_tol=1e-5)


def test_mask_term_by_hand():
    logit = torch.tensor([0.0, 2.0]).reshape(1, 1, 1, 2)
    m = torch.tensor([True, False]).reshape(1, 1, 1, 2)
    # BCE: log 2 for logit 0 (target 1); log(1 + e^2) for logit 2 (target 0)
    assert math.isclose(L.mask_term(logit, m).item(), (math.log(2) + math.log(1 + math.e**2)) / 2, rel_tol=1e-6)


def _perfect(k=2, conf=2.0):
    from lenscope.train.box_rooms import SyntheticStream

    b = SyntheticStream(seed=1, image_budget=2 * k, k_min=k, k_max=k, buckets=[(14, 28)]).batch(0)
    b["weights"] = torch.ones_like(b["weights"])
    p = b["depth"][..., None] * b["rays"]
    pred = {"rays": b["rays"], "depth": b["depth"].clamp_min(1e-3), "cam_points": p, "conf": torch.full_like(b["depth"], conf),
            "mask_logit": torch.where(b["mask"], 40.0, -40.0), "quat": b["cam_quat"], "trans": b["cam_t"],
            "world_points": L.world_points_gt(b), "scale": b["scale"].clone()}
    return pred, b


def test_total_of_a_perfect_prediction_by_hand():
    for k in (2, 3):
        pred, b = _perfect(k)
        total, terms = L.reconstruction_loss(pred, b)
        c = math.log(4 * math.pi * math.sinh(KAPPA) / KAPPA)
        # per view position: world -0.2 log 2, ray (c - kappa); everything else 0; times 2 / K
        expect = 2 / k * (k * (-0.2 * math.log(2)) + 0.1 * k * (c - KAPPA))
        assert math.isclose(total.item(), expect, rel_tol=1e-3, abs_tol=1e-3), (k, terms)


def test_world_term_is_confidence_weighted_and_scale_free():
    pred, b = _perfect(2, conf=3.0)
    pred["world_points"] = pred["world_points"] * 5.0  # the normalisation removes a global scale
    _, terms = L.reconstruction_loss(pred, b)
    assert math.isclose(terms["world"].item(), 2 * (-0.2 * math.log(3.0)), rel_tol=1e-4)
    pred["scale"] = b["scale"] * math.e  # log s - log s* = 1
    _, terms = L.reconstruction_loss(pred, b)
    assert math.isclose(terms["scale"].item(), 3 * ((1 / 0.0025 / 1.5 + 1) ** 0.25 - 1), rel_tol=1e-4)


def test_depth_and_camera_point_terms_by_hand():
    import numpy as np

    pred, b = _perfect(2)
    # the normalisation factor of tuple 0, by hand: mean distance of its valid world points
    x = np.einsum("kij,khwj->khwi", b["cam_R"][0].numpy().astype(np.float64),
                  (b["depth"][0, ..., None] * b["rays"][0]).numpy()) + b["cam_t"][0, :, None, None].numpy()
    m0 = b["mask"][0].numpy()
    n = np.linalg.norm(x, axis=-1)[m0].mean()
    v, r, c = 1, 3, 4  # one valid pixel of view 1 of tuple 0
    assert b["mask"][0, v, r, c]
    d = float(b["depth"][0, v, r, c])
    pred["depth"] = pred["depth"].clone()
    pred["depth"][0, v, r, c] = 2 * d  # world points untouched: the factors stay the same
    pred["cam_points"] = pred["cam_points"].clone()
    pred["cam_points"][0, v, r, c, 0] += 0.1 * n
    _, terms = L.reconstruction_loss(pred, b)
    count = int(b["mask"][:, v].sum())  # valid pixels of view position 1 across both tuples
    e = math.log1p(2 * d / n) - math.log1p(d / n)
    assert math.isclose(terms["depth"].item(), 3 * ((e * e / 0.0025 / 1.5 + 1) ** 0.25 - 1) / count, rel_tol=1e-3)
    p = (b["depth"][0, v, r, c, None] * b["rays"][0, v, r, c]).double().numpy() / n
    q = p + np.array([0.1, 0, 0])
    f = lambda y: y / np.linalg.norm(y) * math.log1p(np.linalg.norm(y))  # noqa: E731
    e2 = float(((f(q) - f(p)) ** 2).sum())
    assert math.isclose(terms["cam"].item(), 3 * ((e2 / 0.0025 / 1.5 + 1) ** 0.25 - 1) / count, rel_tol=1e-3)


def test_the_stage_switches_of_the_objective():
    """[loss] solid_angle and ray: Stage 2 trains without Eqs. 2-3, Stage 3 with them."""
    pred, b = _perfect(2)
    pred["rays"] = torch.nn.functional.normalize(pred["rays"] + 0.05 * torch.randn_like(pred["rays"]), dim=-1)
    b["weights"] = engine_weights(b["rays"])
    _, full = L.reconstruction_loss(pred, b)
    _, uniform = L.reconstruction_loss(pred, b, L.LossConfig(solid_angle=False))
    ones = {**b, "weights": torch.ones_like(b["weights"])}
    _, by_hand = L.reconstruction_loss(pred, ones)
    assert torch.allclose(uniform["ray"], by_hand["ray"]) and not torch.allclose(uniform["ray"], full["ray"])
    _, robust = L.reconstruction_loss(pred, ones, L.LossConfig(solid_angle=False, ray="robust"))
    res = L.barron(((pred["rays"] - b["rays"]) ** 2).sum(-1))
    assert math.isclose(robust["ray"].item(), 2 * res.mean().item(), rel_tol=1e-5)  # summed over K = 2
    exact, _ = _perfect(2)
    _, zero = L.reconstruction_loss(exact, b, L.LossConfig(ray="robust"))
    assert zero["ray"].item() == 0.0  # MapAnything's ray term vanishes on exact rays; the vMF one does not
    with pytest.raises(ValueError, match="ray"):
        L.reconstruction_loss(pred, b, L.LossConfig(ray="cosine"))


def test_a_per_view_shape_batch_gives_the_one_bucket_loss_when_shapes_agree():
    import numpy as np

    from lenscope.train.box_rooms import box_room_batch
    from lenscope.train.losses import DENSE_KEYS, PRED_DENSE_KEYS, LossConfig, reconstruction_loss
    from lenscope.train.model import build_model

    batch = box_room_batch(np.random.default_rng(1), 2, 3, (28, 42))
    pred = build_model("tiny", 0)(batch["img"], batch["aspect"], batch["is_pano"])
    listed = {**batch, **{k: list(batch[k].unbind(1)) for k in DENSE_KEYS}}
    plist = {**pred, **{k: list(pred[k].unbind(1)) for k in PRED_DENSE_KEYS}}
    for cfg in (LossConfig(), LossConfig(ray="robust", solid_angle=False)):
        a, ta = reconstruction_loss(pred, batch, cfg)
        b, tb = reconstruction_loss(plist, listed, cfg)
        torch.testing.assert_close(b, a, rtol=1e-5, atol=1e-5)
        for k in ta:
            torch.testing.assert_close(tb[k], ta[k], rtol=1e-5, atol=1e-5)
