"""Repair: disconnected views move toward a wide, square, level, centred camera until connected."""

import math

import numpy as np

from lenscope.camera_models.manifold import CameraDraw, ManifoldConfig, _build_checked, _draw, camera_rotation
from lenscope.camera_models.rotations import look_at
from lenscope.train.engine import repair as rp
from lenscope.train.engine.covis_online import CheckView, covisibility_matrix, is_connected
from lenscope.train.engine.resample import prepare_panorama, resample

from tuple_scenes import render_panorama


def test_steps_of_the_remaining_way_are_the_appendix_totals():
    np.testing.assert_allclose(rp.cumulative_fractions((0.5, 0.8, 1.0)), [0.5, 0.9, 1.0])


def _fisheye_draw(fov, tilt):
    cfg = ManifoldConfig()
    cam, shape = _build_checked("eucm", fov, 64, 48, (0.03, -0.02), {"alpha": 0.6, "beta": 1.0}, cfg)
    return _draw(cam, "eucm", fov, 64 / 48, (0.03, -0.02), 0.0, tilt, -90.0, shape, False, None)


def test_repair_connects_a_view_that_looks_away():
    centres = [np.array([0.0, 0.0, 1.4]), np.array([0.4, 0.2, 1.4])]
    poses = []
    for c in centres:
        T = np.eye(4)
        T[:3, :3] = look_at(np.array([1.0, 0.0, 0.0]))
        T[:3, 3] = c
        poses.append(T)
    panos = [prepare_panorama(*render_panorama(T, 256)) for T in poses]
    gazes = [look_at(np.array([1.0, 0.0, 0.0])), look_at(np.array([0.0, 1.0, 0.0]))]

    def render(i, draw: CameraDraw) -> CheckView:
        from lenscope.camera_models.manifold import with_resolution

        d96 = with_resolution(draw, 96)
        Rv = gazes[i] @ camera_rotation(draw)
        out = resample(panos[i], d96.camera, poses[i][:3, :3].T @ Rv, supersample=2, with_rays=True)
        return CheckView(d96.camera, out["rays"], out["depth"], out["mask"], Rv, poses[i][:3, 3])

    draws = [_fisheye_draw(95.0, 0.0), _fisheye_draw(95.0, 10.0)]
    checks = [render(0, draws[0]), render(1, draws[1])]
    assert not is_connected(covisibility_matrix(checks))
    ok, c, steps, new_draws, new_checks = rp.repair(checks, draws, render)
    assert ok and is_connected(c)
    assert steps[0] == 0 and 1 <= steps[1] <= 3  # only the smaller component moves (ties: the later one)
    moved = new_draws[1].record
    assert moved["fov_deg"] > 95.0 and moved["tilt_deg"] < 10.0
    assert abs(math.log(moved["aspect"])) < abs(math.log(64 / 48))
    assert new_draws[0] is draws[0]


def test_a_hopeless_tuple_is_reported():
    # two views whose check renders see nothing (masks empty) can never connect
    cam = _fisheye_draw(95.0, 0.0).camera
    empty = CheckView(cam, np.zeros((48, 64, 3), np.float32), np.zeros((48, 64), np.float32),
                      np.zeros((48, 64), bool), np.eye(3), np.zeros(3))
    draws = [_fisheye_draw(95.0, 0.0), _fisheye_draw(95.0, 0.0)]
    ok, c, steps, _, _ = rp.repair([empty, empty], draws, lambda i, d: empty)
    assert not ok and steps == [0, 3]
