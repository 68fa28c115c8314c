"""The compiled camera projections against the camera models' numpy ``project``."""

import numpy as np
import pytest
from camera_draws import MODELS, manifold_cameras

from lenscope.camera_models import Equirectangular, Pinhole
from lenscope.train.engine import _kernels
from lenscope.train.engine.projection import project_points

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="numba is not installed")


def _points(rng, cam, n=6000):
    """Points all around the camera at many scales, the camera's own rays among them, and edge
    cases: the origin, the optical axis, points behind it, on the z = 0 plane, non-finite."""
    d = rng.standard_normal((n, 3)) * rng.uniform(0.01, 50.0, (n, 1))
    rays, ok = cam.ray_grid()
    own = rays[ok][:: max(1, int(ok.sum()) // 2000)] * rng.uniform(0.1, 10.0, (1, 1))
    edge = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -2.0, 0.0],
                     [1e-300, 1e-300, 1e-300], [np.nan, 0.0, 1.0], [np.inf, 0.0, 1.0], [0.0, 0.0, np.inf]])
    return np.concatenate([d, own, edge])


@pytest.mark.parametrize("model", MODELS)
def test_compiled_projection_is_bit_identical_to_numpy(model):
    rng = np.random.default_rng(11)
    cams = manifold_cameras(seed=3)[model]
    assert cams, model
    for cam in cams:
        Y = _points(rng, cam)
        pix, ok = project_points(cam, Y)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # the non-finite points
            ref, rok = cam.project(Y)
        np.testing.assert_array_equal(ok, rok, err_msg=model)
        np.testing.assert_array_equal(pix, ref, err_msg=model)  # zeros where invalid, as numpy's
        assert 0 < ok.sum() < len(Y)  # both kinds of points were met


def test_compiled_projection_inverts_unproject():
    cam = Pinhole.from_fov(90.0, 64, 48)
    rays, ok = cam.ray_grid()
    pix, pok = project_points(cam, rays.reshape(-1, 3) * 3.0)
    assert pok.all()
    np.testing.assert_allclose(pix, cam.pixel_grid().reshape(-1, 2), atol=1e-9)


def test_compiled_projection_rejects_bad_shapes_and_unknown_models():
    with pytest.raises(ValueError, match=r"points must be \(N, 3\)"):
        project_points(Pinhole.from_fov(90.0, 64, 48), np.zeros((4, 2)))
    assert project_points(object(), np.zeros((4, 3))) is None
    assert project_points(Equirectangular(width=64, height=32), np.zeros((0, 3)))[0].shape == (0, 2)
