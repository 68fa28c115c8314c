"""Tuple planning: connected walks, the relaxed aimed threshold, mode retry, aimed targets."""

import numpy as np
import pytest

from lenscope.camera_models import Equirectangular
from lenscope.train.engine import tuple_plan as pl


def _chain(n, value):
    c = np.eye(n)
    for i in range(n - 1):
        c[i, i + 1] = c[i + 1, i] = value
    return c


def _centres(n):
    return np.stack([np.arange(n, dtype=float), np.zeros(n), np.ones(n)], -1)


def test_walk_is_connected_and_distinct():
    rng = np.random.default_rng(0)
    c = np.random.default_rng(1).uniform(0.0, 1.0, (12, 12))
    c = np.minimum(c, c.T)
    np.fill_diagonal(c, 1.0)
    for _ in range(50):
        w = pl.connected_walk(c, _centres(12), 5, 0.4, rng)
        assert w is not None and len(set(w)) == 5
        for k in range(1, 5):
            assert max(c[w[k], w[j]] for j in range(k)) >= 0.4


def test_walk_fails_without_a_chain():
    rng = np.random.default_rng(0)
    c = _chain(6, 0.5)
    c[2, 3] = c[3, 2] = 0.1  # two chains of three
    assert pl.connected_walk(c, _centres(6), 4, 0.4, rng) is None
    assert pl.connected_walk(c, _centres(6), 3, 0.4, rng) is not None
    assert pl.connected_walk(c, _centres(6), 7, 0.0, rng) is None


def test_balanced_walk_is_connected_and_serves_the_mix():
    # nodes 0-3 (group 1) are joined to everything, nodes 4-11 (group 0) only to them and a neighbour:
    # a plain walk over-draws the hubs; drawing the group first serves the asked shares
    rng = np.random.default_rng(0)
    n = 12
    c = _chain(n, 0.0)
    c[:4, :] = c[:, :4] = 0.9
    for i in range(4, n - 1):
        c[i, i + 1] = c[i + 1, i] = 0.5
    np.fill_diagonal(c, 1.0)
    groups = np.array([1] * 4 + [0] * 8)
    mix = np.array([2.0, 1.0])
    plain = [g for _ in range(400) for g in groups[pl.connected_walk(c, _centres(n), 3, 0.4, rng)]]
    walks = [pl.connected_walk(c, _centres(n), 3, 0.4, rng, groups=groups, mix=mix) for _ in range(400)]
    for w in walks:
        assert w is not None and len(set(w)) == 3
        for k in range(1, 3):
            assert max(c[w[k], w[j]] for j in range(k)) >= 0.4
    share = np.mean([groups[i] for w in walks for i in w])
    assert abs(share - 1 / 3) < 0.05 < abs(np.mean(plain) - 1 / 3)
    with pytest.raises(ValueError, match="groups"):
        pl.connected_walk(c, _centres(n), 3, 0.4, rng, groups=groups[:5], mix=mix)


def test_walk_skips_shared_optical_centres():
    rng = np.random.default_rng(0)
    c = np.ones((3, 3))
    centres = _centres(3)
    centres[2] = centres[1]
    for _ in range(20):
        assert pl.connected_walk(c, centres, 3, 0.4, rng) is None
        w = pl.connected_walk(c, centres, 2, 0.4, rng)
        assert not (1 in w and 2 in w)


def test_aimed_relaxes_to_0_20_native_does_not():
    rng = np.random.default_rng(0)
    c = _chain(5, 0.3)
    assert pl.plan_walk(c, _centres(5), 4, "native", rng) is None
    walk, tau = pl.plan_walk(c, _centres(5), 4, "aimed", rng)
    assert tau == pl.TAU_AIMED_RELAXED and len(walk) == 4
    walk, tau = pl.plan_walk(_chain(5, 0.5), _centres(5), 4, "native", rng)
    assert tau == pl.TAU


def test_failed_mode_is_retried_in_the_other():
    c = _chain(5, 0.3)  # only the relaxed aimed walk exists
    modes = set()
    for s in range(30):
        p = pl.plan_tuple(c, _centres(5), 4, np.random.default_rng(s))
        assert p is not None and p.mode == "aimed"
        modes.add(tuple(p.tries))
    assert ("native", "aimed") in modes and ("aimed",) in modes
    assert pl.plan_tuple(_chain(5, 0.1), _centres(5), 4, np.random.default_rng(0)) is None


def test_aimed_share_is_0_55():
    c = np.ones((6, 6))
    rng = np.random.default_rng(3)
    n = sum(pl.plan_tuple(c, _centres(6), 3, rng).mode == "aimed" for _ in range(2000))
    assert abs(n / 2000 - 0.55) < 0.03


def test_surface_point_and_gaze():
    H, W = 16, 32
    depth = np.full((H, W), 2.0, np.float32)
    mask = np.zeros((H, W), bool)
    mask[5, 7] = True
    c2w = np.eye(4)
    c2w[:3, 3] = [1.0, 2.0, 1.5]
    cam = Equirectangular(width=W, height=H)
    p = pl.pick_surface_point(depth, mask, cam, c2w, np.random.default_rng(0))
    ray, _ = cam.unproject(np.array([7.0, 5.0]))
    np.testing.assert_allclose(p, c2w[:3, 3] + 2.0 * ray)
    assert pl.pick_surface_point(depth, np.zeros_like(mask), cam, c2w, np.random.default_rng(0)) is None
    plan = pl.Plan(poses=[0, 1], mode="aimed", tau=0.4)
    centres = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    pl.aim(plan, np.array([0.0, 3.0, 0.0]), centres, np.random.default_rng(0), p_converge=1.0)
    np.testing.assert_allclose(pl.gaze_direction(plan, centres[1]), np.array([-1.0, 3.0, 0]) / np.sqrt(10))
    pl.aim(plan, np.array([0.0, 3.0, 0.0]), centres, np.random.default_rng(0), p_converge=0.0)
    np.testing.assert_allclose(pl.gaze_direction(plan, centres[1]), [0.0, 1.0, 0.0])


def test_bad_shapes():
    with pytest.raises(ValueError, match="cov"):
        pl.connected_walk(np.ones((3, 4)), _centres(3), 2, 0.4, np.random.default_rng(0))
