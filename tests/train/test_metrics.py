"""Pose metrics on cases worked out by hand."""

import math

import numpy as np
import pytest

from lenscope.train.metrics import ate, evaluate_tuples, relative_pose_errors, umeyama_sim3


def _pose(r=np.eye(3), c=(0, 0, 0)):
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = r, c
    return t


def _ry(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


GT = np.stack([_pose(c=(0, 0, 0)), _pose(c=(1, 0, 0)), _pose(c=(0, 0, 1))])


def _pred(deg):
    p = GT.copy()
    p[2, :3, :3] = _ry(deg)  # view 2 turned in place about its y axis
    return p


def test_pair_errors_by_hand():
    er, et = relative_pose_errors(_pred(40), GT)
    # pairs (0,1) (0,2) (1,0) (1,2) (2,0) (2,1); pairs with view 2 have rotation error 40;
    # translation directions: (0,2) and (1,2) are unchanged, (2,0) and (2,1) turn by 40 degrees
    assert np.allclose(er, [0, 40, 0, 40, 40, 40], atol=1e-4)
    assert np.allclose(et, [0, 0, 0, 0, 40, 40], atol=1e-4)


def test_metrics_by_hand():
    m40 = evaluate_tuples([_pred(40)], [GT])["pooled"]
    assert m40["RRA@30"] == pytest.approx(2 / 6) and m40["RTA@30"] == pytest.approx(4 / 6)
    assert m40["mAA@30"] == pytest.approx(2 / 6) and m40["AUC@30"] == pytest.approx(2 / 6)
    m15 = evaluate_tuples([_pred(15)], [GT])["pooled"]
    # max errors: 0, 15, 0, 15, 15, 15. mAA: tau = 1..15 -> 2/6, tau = 16..30 -> 1: (15/3 + 15) / 30
    assert m15["RRA@30"] == 1.0 and m15["RTA@30"] == 1.0
    assert m15["mAA@30"] == pytest.approx((15 / 3 + 15) / 30)
    # AUC: (1 + 1 + 4 * (1 - 15/30)) / 6
    assert m15["AUC@30"] == pytest.approx(4 / 6)
    both = evaluate_tuples([_pred(40), _pred(15)], [GT, GT])
    assert both["pooled"]["pairs"] == 12 and both["pooled"]["RRA@30"] == pytest.approx(8 / 12)
    assert both["per_tuple"][1]["RRA@30"] == 1.0


def test_translation_direction_is_sign_agnostic():
    gt = np.stack([_pose(), _pose(c=(0, 0, 2))])
    flipped = np.stack([_pose(), _pose(c=(0, 0, -3))])
    er, et = relative_pose_errors(flipped, gt)
    assert np.allclose(er, 0) and np.allclose(et, 0)


def test_ate_by_hand():
    gt = np.stack([_pose(c=c) for c in [(-1, 0, 0), (1, 0, 0), (0, 1, 0), (0, -1, 0)]])
    # a similarity of the ground truth aligns exactly
    r = _ry(70)
    sim = gt.copy()
    sim[:, :3, 3] = 3.0 * gt[:, :3, 3] @ r.T + np.array([5.0, -2.0, 1.0])
    assert ate(sim, gt) < 1e-9
    # the y pair collapsed to the origin: best alignment is the identity, residuals 0, 0, 1, 1
    bad = gt.copy()
    bad[2:, :3, 3] = 0.0
    assert ate(bad, gt) == pytest.approx(math.sqrt(0.5))
    s, rot, t = umeyama_sim3(sim[:, :3, 3], gt[:, :3, 3])
    assert s == pytest.approx(1 / 3) and np.allclose(rot, r.T)


def test_single_view_tuples_have_undefined_pair_metrics():
    res = evaluate_tuples([GT[:1], _pred(15)], [GT[:1], GT])
    assert res["per_tuple"][0]["RRA@30"] is None and res["per_tuple"][0]["pairs"] == 0
    assert res["pooled"]["pairs"] == 6 and res["pooled"]["RRA@30"] == 1.0


# ----------------------------------------------------------------------------------------------------
# Pointmap metrics
# ----------------------------------------------------------------------------------------------------
from lenscope.train.metrics import (  # noqa: E402
    Sim3,
    accuracy,
    completeness,
    grid_normals,
    icp_refine,
    nearest_neighbours,
    normal_consistency,
    pointmap_metrics,
    pool_pointmap_metrics,
    resize_nearest,
)


def _rot(axis, deg):
    """Rotation matrix about a unit ``axis`` by ``deg`` degrees (Rodrigues)."""
    a = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    t = math.radians(deg)
    return np.eye(3) + math.sin(t) * k + (1 - math.cos(t)) * k @ k


def _box_pointmaps(h=24, w=48, views=2, seed=3):
    """Exact panorama pointmaps (V, h, w, 3) of a ray-cast box room in view 0's frame, metres."""
    from lenscope.train.box_rooms import BoxRoom, box_room_view, random_pose

    rng = np.random.default_rng(seed)
    room = BoxRoom.random(rng)
    poses = [random_pose(rng, room) for _ in range(views)]
    ref = np.linalg.inv(poses[0])
    pts, valid = [], []
    for p in poses:
        v = box_room_view(room, p, "equirect", h, w, 360.0)
        rel = ref @ p
        pts.append((v["depth"][..., None] * v["rays"]) @ rel[:3, :3].T + rel[:3, 3])
        valid.append(v["mask"])
    return np.stack(pts), np.stack(valid)


def _plane(h=6, w=10, spacing=1.0):
    """One view (1, h, w, 3): the plane z = 5 with points at (u, v) * spacing."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float64) * spacing
    return np.stack([u, v, np.full_like(u, 5.0)], -1)[None]


def test_identical_pointmaps_are_perfect():
    gt, valid = _box_pointmaps()
    m = pointmap_metrics(gt, valid, gt, valid).to_dict()
    assert m["Acc"] == pytest.approx(0, abs=1e-9) and m["Comp"] == pytest.approx(0, abs=1e-9)
    assert m["NC"] == pytest.approx(1.0, abs=1e-9) and m["scale"] == pytest.approx(1.0, abs=1e-9)
    assert m["points_pred"] == m["points_gt"] == valid.sum()


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_a_similarity_of_the_prediction_is_undone(dtype):
    gt, valid = _box_pointmaps()
    s0, r0, t0 = 2.5, _rot((0.2, 1.0, -0.4), 50.0), np.array([1.0, -3.0, 0.5])
    pred = (s0 * gt @ r0.T + t0).astype(dtype)  # the prediction is 2.5 times too large
    m = pointmap_metrics(pred, valid, gt.astype(dtype), valid).to_dict()
    tol = 1e-5 if dtype is np.float32 else 1e-9
    assert m["Acc"] < 10 * tol and m["Comp"] < 10 * tol
    assert m["scale"] == pytest.approx(s0, rel=tol)  # 1 / the Umeyama scale 1 / s0
    assert m["NC"] == pytest.approx(1.0, abs=10 * tol)


def test_offset_of_part_of_the_cloud_by_hand():
    gt = _plane().reshape(-1, 3)  # 6 rows x 10 columns, 1 m apart
    left = gt[:, 0] < 5
    pred = gt[left] + np.array([0.0, 0.0, 0.1])  # the left half only, lifted by 10 cm
    # every predicted point is 0.1 above a true one
    assert accuracy(pred, gt) == pytest.approx(0.1)
    # true points: left half 0.1 away; column 5 + k (k = 0..4) is sqrt((k + 1)^2 + 0.01) from column 4
    right = np.mean([math.sqrt((k + 1) ** 2 + 0.01) for k in range(5)])
    assert completeness(pred, gt) == pytest.approx((0.1 + right) / 2)


def test_missing_part_of_a_pointmap_counts_in_completeness_only():
    gt = _plane()
    valid = np.ones(gt.shape[:3], bool)
    pred_valid = valid.copy()
    pred_valid[..., 5:] = False  # the prediction has no right half
    m = pointmap_metrics(gt, pred_valid, gt, valid).to_dict()
    assert m["Acc"] == pytest.approx(0, abs=1e-9)
    assert m["Comp"] == pytest.approx((0 + 1 + 2 + 3 + 4 + 5) / 10)
    assert m["scale"] == pytest.approx(1.0)


def _corner_cloud(rng, n):
    """n points on three faces of the box [0, 2] x [0, 1.5] x [0, 1] (a corner and a step): a surface
    that fixes all six rigid degrees of freedom."""
    face = rng.integers(0, 3, n)
    p = rng.uniform(0, 1, (n, 3)) * [2.0, 1.5, 1.0]
    p[face == 0, 0] = 0.0
    p[face == 1, 1] = 0.0
    p[face == 2, 2] = 0.0
    return p


def test_icp_improves_a_slightly_misaligned_correspondence_free_case():
    rng = np.random.default_rng(0)
    gt = _corner_cloud(rng, 6000)
    other = _corner_cloud(rng, 3000)  # other samples of the same surfaces: no correspondences
    r0, t0 = _rot((1.0, 2.0, 0.5), 3.0), np.array([0.04, -0.03, 0.02])
    pred = other @ r0.T + t0
    before = accuracy(pred, gt)
    sim, iterations = icp_refine(pred, gt, Sim3(1.0, np.eye(3), np.zeros(3)))
    after = accuracy(sim.apply(pred), gt)
    assert 0 < iterations <= 30 and after < 0.5 * before
    # the refinement undoes the misalignment (up to the sampling density of the clouds)
    angle = math.degrees(math.acos(np.clip((np.trace(sim.r @ r0) - 1) / 2, -1, 1)))
    assert angle < 0.5 and np.linalg.norm(sim.apply(pred) - other, axis=1).max() < 0.01
    assert sim.s == 1.0  # rigid refinement: the scale is kept


def test_icp_never_returns_worse_than_its_start():
    rng = np.random.default_rng(1)
    gt = _corner_cloud(rng, 2000)
    start = Sim3(1.0, np.eye(3), np.zeros(3))
    sim, _ = icp_refine(gt, gt, start)
    assert np.allclose(sim.r, np.eye(3)) and np.allclose(sim.t, 0)


def test_normal_consistency_of_a_plane_and_a_tilted_plane_is_the_cosine():
    plane = _plane(8, 8, 0.1)
    tilted = plane @ _rot((1.0, 0.0, 0.0), 35.0).T
    n_plane, n_tilted = grid_normals(plane), grid_normals(tilted)
    assert np.allclose(np.abs(n_plane[..., 2]), 1.0)
    nc = normal_consistency(plane.reshape(-1, 3), n_plane.reshape(-1, 3), tilted.reshape(-1, 3),
                            n_tilted.reshape(-1, 3))
    assert nc == pytest.approx(math.cos(math.radians(35.0)), abs=1e-12)


def test_grid_normals_use_valid_neighbours_only():
    plane = _plane(5, 5)
    valid = np.ones(plane.shape[:3], bool)
    plane[0, 2, 2] = [100.0, -40.0, 7.0]  # a wild point, marked invalid
    valid[0, 2, 2] = False
    n = grid_normals(plane, valid)
    good = np.abs(n).sum(-1) > 0
    assert not good[0, 2, 2] and good.sum() == 24  # every other pixel keeps a normal ...
    assert np.allclose(np.abs(n[good][:, 2]), 1.0)  # ... that the wild point did not bend
    lone = np.zeros_like(valid)
    lone[0, 0, 0] = True
    assert np.all(grid_normals(plane, lone) == 0)  # no valid neighbour: no normal


def test_subsampling_is_seeded_and_deterministic():
    gt, valid = _box_pointmaps(48, 96)
    pred = gt + np.random.default_rng(5).normal(0, 0.01, gt.shape)
    a = pointmap_metrics(pred, None, gt, valid, seed=7, max_points=2000, icp_points=500)
    b = pointmap_metrics(pred, None, gt, valid, seed=7, max_points=2000, icp_points=500)
    c = pointmap_metrics(pred, None, gt, valid, seed=8, max_points=2000, icp_points=500)
    assert a == b and a.points_pred == 2000 and a.points_gt == 2000
    assert c != a and c.accuracy == pytest.approx(a.accuracy, rel=0.2)


def test_resize_nearest_picks_the_pixel_under_each_centre():
    grid = np.arange(2 * 4 * 6).reshape(1, 4, 6, 2)
    assert np.array_equal(resize_nearest(grid, (4, 6)), grid)
    down = resize_nearest(grid, (2, 3))
    assert np.array_equal(down[0, :, :, 0], grid[0, 1::2, 1::2, 0])
    up = resize_nearest(grid, (8, 12))
    assert np.array_equal(up[0, ::2, ::2], grid[0]) and np.array_equal(up[0, 1::2, 1::2], grid[0])


def test_shapes_are_checked_up_front():
    gt, valid = _box_pointmaps()
    with pytest.raises(ValueError, match="pred points must have shape"):
        pointmap_metrics(gt[0], None, gt, valid)
    with pytest.raises(ValueError, match="gt valid"):
        pointmap_metrics(gt, None, gt, valid[:, :-1])
    with pytest.raises(ValueError, match="same shape"):
        pointmap_metrics(gt[:1], None, gt, valid)
    with pytest.raises(ValueError, match="query must have shape"):
        nearest_neighbours(np.zeros((4, 2)), np.zeros((4, 3)))


def test_too_few_valid_pixels_leave_the_metrics_undefined_and_pooling_skips_them():
    gt, valid = _box_pointmaps()
    none = pointmap_metrics(gt, np.zeros_like(valid), gt, valid).to_dict()
    assert none["Acc"] is None and none["scale"] is None
    good = pointmap_metrics(gt, valid, gt, valid).to_dict()
    pooled = pool_pointmap_metrics([none, good])
    assert pooled["pointmap_tuples"] == 2 and pooled["scale"] == pytest.approx(1.0)
    assert pool_pointmap_metrics([none])["Acc"] is None
