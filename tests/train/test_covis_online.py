"""Online covisibility (Eq. 1): nearest-ray test, occlusion, directions, connectivity."""

import math

import numpy as np

from lenscope.camera_models import Equirectangular, Pinhole
from lenscope.camera_models.rotations import look_at
from lenscope.train.engine import covis_online as co
from lenscope.train.engine.resample import prepare_panorama, resample

from tuple_scenes import render_panorama


def _pose(centre, yaw=0.0):
    c2w = np.eye(4)
    c2w[:3, :3] = look_at(np.array([math.cos(yaw), math.sin(yaw), 0.0]))
    c2w[:3, 3] = centre
    return c2w


def _view(cam, R_view, c2w, pano):
    out = resample(pano, cam, c2w[:3, :3].T @ R_view, supersample=2, with_rays=True)
    return co.CheckView(cam, out["rays"], out["depth"], out["mask"], R_view, c2w[:3, 3].copy())


def _setup():
    a = _pose([0.0, 0.0, 1.4])
    b = _pose([0.6, 0.3, 1.3], yaw=1.0)
    pa = prepare_panorama(*render_panorama(a, 512))
    pb = prepare_panorama(*render_panorama(b, 512))
    return a, b, pa, pb


def test_a_view_is_covisible_with_itself():
    a, _, pa, _ = _setup()
    v = _view(Pinhole.from_fov(80.0, 96, 72), look_at(np.array([1.0, 0.3, -0.1])), a, pa)
    assert co.directional_covisibility(v, v) == 1.0


def test_opposite_narrow_views_are_not_covisible():
    a, b, pa, pb = _setup()
    cam = Pinhole.from_fov(50.0, 96, 72)
    v1 = _view(cam, look_at(np.array([1.0, 0.0, 0.0])), a, pa)
    v2 = _view(cam, look_at(np.array([-1.0, 0.0, 0.0])), b, pb)
    c = co.covisibility_matrix([v1, v2])
    assert c[0, 1] < 0.02 and c[0, 1] == c[1, 0] and c[0, 0] == 1.0


def test_narrow_in_panorama_is_covered_but_not_the_reverse():
    a, b, pa, pb = _setup()
    narrow = _view(Pinhole.from_fov(70.0, 96, 72), look_at(np.array([1.0, 0.2, -0.1])), a, pa)
    pano = _view(Equirectangular(width=96, height=48), b[:3, :3], b, pb)
    fwd = co.directional_covisibility(narrow, pano)
    back = co.directional_covisibility(pano, narrow)
    assert fwd > 0.7 and back < 0.35 and fwd > 2 * back
    c = co.covisibility_matrix([narrow, pano])
    np.testing.assert_allclose(c[0, 1], 0.5 * (fwd + back))


def test_occlusion_test_rejects_a_wrong_depth():
    a, b, pa, pb = _setup()
    cam = Pinhole.from_fov(80.0, 96, 72)
    R = look_at(np.array([1.0, 0.4, -0.1]))
    v1, v2 = _view(cam, R, a, pa), _view(cam, R, b, pb)
    base = co.directional_covisibility(v1, v2)
    far = co.CheckView(v2.camera, v2.rays, v2.depth * 1.3 + 0.2, v2.mask, v2.R, v2.t)
    assert base > 0.3 and co.directional_covisibility(v1, far) < 0.05


def test_nearest_ray_agrees_with_the_exact_argmax():
    a, b, pa, pb = _setup()
    cam = Pinhole.from_fov(80.0, 48, 36)
    R = look_at(np.array([1.0, 0.4, -0.1]))
    vi, vj = _view(cam, R, a, pa), _view(cam, look_at(np.array([1.0, 0.1, 0.0])), b, pb)
    fast = co.directional_covisibility(vi, vj)
    # brute force: argmax over every valid ray of j
    m = vi.mask
    X = (vi.rays[m] * vi.depth[m, None]) @ vi.R.T + vi.t
    Y = (X - vj.t) @ vj.R
    ny = np.linalg.norm(Y, axis=-1)
    rj = vj.rays[vj.mask]
    dj = vj.depth[vj.mask]
    cos = (Y / ny[:, None]) @ rj.T
    q = cos.argmax(1)
    ok = (cos[np.arange(len(q)), q] >= math.cos(math.radians(3.6))) & (np.abs(ny - dj[q]) <= 0.10 + 0.05 * dj[q])
    assert abs(fast - ok.mean()) < 0.03


def test_components_and_connectivity():
    c = np.eye(4)
    c[0, 1] = c[1, 0] = 0.5
    c[2, 3] = c[3, 2] = 0.3
    comps = co.components(c)
    assert comps == [[0, 1], [2, 3]] and not co.is_connected(c)
    c[1, 2] = c[2, 1] = 0.26
    assert co.is_connected(c)
    c[1, 2] = c[2, 1] = 0.25  # edges need c > 0.25
    assert not co.is_connected(c)
    c3 = np.eye(3)
    c3[0, 1] = c3[1, 0] = 0.9
    assert co.components(c3) == [[0, 1], [2]]
