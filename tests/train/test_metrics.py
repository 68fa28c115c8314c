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
