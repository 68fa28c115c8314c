"""Round trips, types, validity, resizing and records of the seven camera models."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from lenscope.camera_models import (
    EUCM,
    Equirectangular,
    Fisheye624,
    Mei,
    OpenCV,
    Pinhole,
    SphericalCrop,
    camera_from_dict,
)
from lenscope.camera_models.base import FisheyeModel

from cm_helpers import CASES, angle_between, sphere_directions

TOL = {np.float64: (1e-6, 1e-4), np.float32: (2e-5, 2e-3)}  # (ray angle rad, pixel px)


def _in_image(cam, px):
    return (px[:, 0] >= -0.5) & (px[:, 0] <= cam.width - 0.5) & (px[:, 1] >= -0.5) & (px[:, 1] <= cam.height - 0.5)


def _valid_directions(cam, dtype, n=20000):
    """Directions over the model's whole valid FoV: the cone of a fisheye, the whole sphere or
    window of a spherical model, and everything that lands in the image for rectilinear models."""
    d = sphere_directions(n, seed=1)
    px, ok = cam.project(d)
    if not isinstance(cam, (FisheyeModel, SphericalCrop, Equirectangular)):
        ok &= _in_image(cam, px)
    return d[ok].astype(dtype)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_unproject_project_round_trip(camera, dtype):
    d = _valid_directions(camera, dtype)
    assert len(d) > 300
    px, ok = camera.project(d * 3.0)
    assert ok.all() and px.dtype == dtype
    rays, ok2 = camera.unproject(px)
    assert rays.dtype == dtype and ok2.all()
    err = angle_between(rays.astype(np.float64), d.astype(np.float64))
    assert err.max() < TOL[dtype][0], err.max()


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_project_unproject_round_trip(camera, dtype):
    rng = np.random.default_rng(2)
    p = np.stack([rng.uniform(-0.5, camera.width - 0.5, 5000), rng.uniform(-0.5, camera.height - 0.5, 5000)], -1)
    p = np.concatenate([p, camera.pixel_grid(offset=-0.5, n_u=camera.width + 1, n_v=camera.height + 1).reshape(-1, 2)])
    p = p.astype(dtype)
    rays, ok = camera.unproject(p)
    assert ok.mean() > 0.5
    np.testing.assert_allclose(np.linalg.norm(rays[ok], axis=-1), 1.0, atol=1e-6 if dtype == np.float64 else 1e-6 * 10)
    if isinstance(camera, Equirectangular):  # the poles have no longitude; the seam u = -0.5 is u = W - 0.5
        ok &= np.abs(rays[..., 1]) < 1 - 1e-6
    back, ok2 = camera.project(rays[ok])
    assert ok2.all()
    diff = back - p[ok]
    if isinstance(camera, Equirectangular):
        diff[:, 0] = (diff[:, 0] + camera.width / 2) % camera.width - camera.width / 2
    assert np.abs(diff).max() < TOL[dtype][1]


def test_rectilinear_and_spherical_images_are_fully_valid():
    for name in ("pinhole", "opencv", "spherical_crop", "equirectangular"):
        _, valid = CASES[name].ray_grid()
        assert valid.all(), name


def test_fisheye_validity_is_the_image_circle():
    for name in ("fisheye624", "eucm", "mei"):
        cam = CASES[name]
        rays, valid = cam.ray_grid()
        theta = np.arccos(np.clip(rays[..., 2], -1, 1))
        assert theta[valid].max() <= cam.theta_max + 1e-9
        assert valid.any() and not valid.all()  # the corners of a square fisheye lie outside the circle
        d = sphere_directions(4000, seed=3)
        _, ok = cam.project(d)
        inside = np.arccos(d[:, 2]) <= cam.theta_max
        assert (ok == inside).mean() > 0.998  # equal up to the boundary
        assert (~ok[np.arccos(d[:, 2]) > cam.theta_max + 1e-6]).all()


def test_opencv_fold_is_invalid():
    cam = OpenCV(width=64, height=64, fx=20.0, fy=20.0, cx=31.5, cy=31.5, k1=-0.3)
    r_fold = math.sqrt(cam.fold_r2)
    assert abs(r_fold - math.sqrt(1 / 0.9)) < 1e-12  # d/dr r(1 + k1 r^2) = 1 + 3 k1 r^2 = 0
    pts = np.array([[0.9 * r_fold, 0.0, 1.0], [1.1 * r_fold, 0.0, 1.0], [0.0, 0.0, -1.0]])
    _, ok = cam.project(pts)
    assert ok.tolist() == [True, False, False]
    # beyond the distorted radius of the fold no undistorted point exists
    rd_max = r_fold * (1 - 0.3 * r_fold**2)
    _, ok = cam.unproject(np.array([[31.5 + 20 * rd_max * 0.98, 31.5], [31.5 + 20 * rd_max * 1.05, 31.5]]))
    assert ok.tolist() == [True, False]
    _, grid_ok = cam.ray_grid()
    assert not grid_ok.all()


def test_behind_camera_is_invalid():
    pin = CASES["pinhole"]
    _, ok = pin.project(np.array([[0.1, 0.2, -1.0], [0.0, 0.0, 0.0], [0.1, 0.0, 1.0]]))
    assert ok.tolist() == [False, False, True]
    _, ok = CASES["eucm"].project(np.array([[0.0, 0.0, -1.0]]))
    assert not ok[0]


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_torch_matches_numpy_and_keeps_dtype(camera, dtype):
    rays_np, valid_np = camera.ray_grid()
    rays_t, valid_t = camera.ray_grid(like=torch.zeros(1, dtype=dtype))
    assert isinstance(rays_t, torch.Tensor) and rays_t.dtype == dtype and valid_t.dtype == torch.bool
    tol = 1e-12 if dtype == torch.float64 else 2e-5
    agree = valid_np == valid_t.numpy()
    assert agree.mean() > 0.995
    both = valid_np & valid_t.numpy()
    assert np.abs(rays_t.numpy()[both] - rays_np[both]).max() < tol
    px_np, ok_np = camera.project(rays_np[valid_np] * 2.0)
    px_t, ok_t = camera.project(torch.as_tensor(rays_np[valid_np] * 2.0, dtype=dtype))
    assert px_t.dtype == dtype
    assert (ok_np == ok_t.numpy()).mean() > 0.995
    assert np.abs(px_t.numpy()[ok_np & ok_t.numpy()] - px_np[ok_np & ok_t.numpy()]).max() < (1e-9 if dtype == torch.float64 else 1e-3)


def test_gradients_are_finite_and_correct(camera):
    rays, valid = camera.ray_grid()
    pts = torch.tensor(rays[valid] * 1.7, requires_grad=True)
    px, ok = camera.project(pts)
    (px[ok] * torch.tensor([0.3, -0.7], dtype=torch.float64)).sum().backward()
    assert torch.isfinite(pts.grad).all()
    pix = torch.tensor(camera.pixel_grid()[valid][::7], requires_grad=True)
    r, ok = camera.unproject(pix)
    w = torch.tensor([0.2, 0.5, -0.4], dtype=torch.float64)
    (r[ok] * w).sum().backward()
    assert torch.isfinite(pix.grad).all()
    # unproject's gradient (with the iterative inverse) against central differences
    p0 = pix.detach()[ok][:50]
    h = 1e-5
    num = []
    for k in range(2):
        e = torch.zeros(2, dtype=torch.float64)
        e[k] = h
        num.append(((camera.unproject(p0 + e)[0] - camera.unproject(p0 - e)[0]) * w).sum(-1) / (2 * h))
    num = torch.stack(num, -1)
    p0 = p0.clone().requires_grad_(True)
    (camera.unproject(p0)[0] * w).sum().backward()
    assert torch.allclose(p0.grad, num, atol=1e-6, rtol=1e-4)


def test_numpy_float32_and_batch_shapes(camera):
    p = np.zeros((2, 3, 5, 2), dtype=np.float32) + np.array([camera.width / 2, camera.height / 2], dtype=np.float32)
    r, ok = camera.unproject(p)
    assert r.shape == (2, 3, 5, 3) and ok.shape == (2, 3, 5) and r.dtype == np.float32
    px, ok = camera.project(r)
    assert px.shape == (2, 3, 5, 2) and px.dtype == np.float32
    with pytest.raises(ValueError, match="points"):
        camera.project(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="pixels"):
        camera.unproject(np.zeros((4, 3)))


def test_resized_keeps_rays(camera):
    small = camera.resized(camera.width // 2 + 3, camera.height // 3 + 5)  # anisotropic
    rng = np.random.default_rng(4)
    rel = rng.uniform(0.0, 1.0, (500, 2))
    p_big = rel * [camera.width, camera.height] - 0.5
    p_small = rel * [small.width, small.height] - 0.5
    r1, ok1 = camera.unproject(p_big)
    r2, ok2 = small.unproject(p_small)
    both = ok1 & ok2
    assert both.mean() > 0.5 and (ok1 == ok2).mean() > 0.99
    assert angle_between(r1[both], r2[both]).max() < 1e-9
    if hasattr(camera, "cx"):
        assert small.cx == pytest.approx((camera.cx + 0.5) * small.width / camera.width - 0.5)


def test_records_round_trip(camera):
    d = camera.to_dict()
    d2 = json.loads(json.dumps(d))
    assert d2["model"] == camera.model_name
    again = camera_from_dict(d2)
    assert again == camera and type(again) is type(camera)
    assert type(camera).from_dict(d2) == camera


def test_from_fov_conventions():
    # diagonal FoV for rectilinear models, distortion included
    assert Pinhole.from_fov(80, 640, 480).fov_deg == pytest.approx(80, abs=1e-9)
    assert Pinhole.from_fov(80, 640, 480).fx == pytest.approx(400 / math.tan(math.radians(40)))
    assert OpenCV.from_fov(100, 640, 480, k1=-0.1, k2=0.01).fov_deg == pytest.approx(100, abs=1e-6)
    # equidistant focal across the image circle for fisheyes
    fe = Fisheye624.from_fov(180, 500, 400)
    assert fe.fx == pytest.approx(200 / (math.pi / 2)) and fe.fov_deg == pytest.approx(180)
    ray, ok = fe.unproject(np.array([fe.cx + 200.0, fe.cy]))
    assert ok and math.degrees(math.acos(ray[2])) == pytest.approx(90, abs=1e-9)
    assert Mei.from_fov(180, 400, 400, xi=1.5).fx == pytest.approx(2.5 * 200 / (math.pi / 2))
    assert EUCM.from_fov(150, 400, 400, alpha=0.6, beta=1.0).fov_deg == pytest.approx(150)
    # horizontal FoV and square angular pixels for spherical crops
    crop = SphericalCrop.from_fov(200, 400, 160)
    assert crop.fov_deg == pytest.approx(200) and crop.vfov_deg == pytest.approx(80)
    assert Equirectangular.from_fov(360, 64, 32) == Equirectangular(64, 32)


def test_spherical_conventions():
    eq = Equirectangular(8, 4)
    r, _ = eq.unproject(np.array([[3.5, 1.5], [5.5, 1.5], [3.5, -0.5], [-0.5, 1.5]]))
    np.testing.assert_allclose(r, [[0, 0, 1], [1, 0, 0], [0, -1, 0], [0, 0, -1]], atol=1e-12)
    u = 2.0
    v = 0.0
    lon = 2 * math.pi * ((u + 0.5) / 8 - 0.5)
    lat = math.pi * (0.5 - (v + 0.5) / 4)
    r, _ = eq.unproject(np.array([u, v]))
    np.testing.assert_allclose(r, [math.cos(lat) * math.sin(lon), -math.sin(lat), math.cos(lat) * math.cos(lon)], atol=1e-15)
    # a crop with the full window is the panorama
    full = SphericalCrop(width=8, height=4, lon_min=-math.pi, lon_max=math.pi, lat_min=-math.pi / 2, lat_max=math.pi / 2)
    np.testing.assert_allclose(full.ray_grid()[0], eq.ray_grid()[0], atol=1e-15)
    # directions outside a crop are invalid, also across the seam of an off-centre window
    crop = SphericalCrop(width=40, height=20, lon_min=2.0, lon_max=4.0, lat_min=-0.5, lat_max=0.5)
    px, ok = crop.project(np.array([[math.sin(3.5), 0, math.cos(3.5)], [0.0, 0.0, 1.0], [math.sin(3.0), -0.9, math.cos(3.0)]]))
    assert ok.tolist() == [True, False, False]
    assert px[0, 0] == pytest.approx((3.5 - 2.0) / 2.0 * 40 - 0.5)


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: Pinhole(width=10, height=10, fx=-1.0, fy=1.0, cx=5, cy=5), "fx"),
        (lambda: Pinhole(width=10, height=10, fx=1.0, fy=0.0, cx=5, cy=5), "fy"),
        (lambda: Pinhole(width=0, height=10, fx=1.0, fy=1.0, cx=5, cy=5), "width"),
        (lambda: OpenCV(width=10, height=10, fx=1.0, fy=1.0, cx=5, cy=5, k1=float("nan")), "k1"),
        (lambda: EUCM(width=10, height=10, fx=1.0, fy=1.0, cx=5, cy=5, alpha=1.5), "alpha"),
        (lambda: EUCM(width=10, height=10, fx=1.0, fy=1.0, cx=5, cy=5, beta=-1.0), "beta"),
        (lambda: Mei(width=10, height=10, fx=1.0, fy=1.0, cx=5, cy=5, xi=-0.1), "xi"),
        (lambda: Fisheye624(width=10, height=10, fx=1.0, fy=1.0, cx=float("inf"), cy=5), "cx"),
        (lambda: Fisheye624(width=10, height=10, fx=1.0, fy=1.0, cx=5, cy=5, max_fov_deg=400), "max_fov_deg"),
        (lambda: SphericalCrop(width=10, height=10, lon_min=1.0, lon_max=0.5), "lon_max"),
        (lambda: SphericalCrop(width=10, height=10, lat_min=-2.0), "lat_min"),
        (lambda: Pinhole.from_fov(180, 10, 10), "fov_deg"),
        (lambda: OpenCV.from_fov(-5, 10, 10), "fov_deg"),
        (lambda: OpenCV.from_fov(120, 10, 10, k1=-0.5), "k1"),
        (lambda: Fisheye624.from_fov(400, 10, 10), "fov_deg"),
        (lambda: EUCM.from_fov(200, 10, 10, alpha=1.0), "fov_deg"),
        (lambda: SphericalCrop.from_fov(300, 100, 100), "height"),
        (lambda: Equirectangular.from_fov(180, 64, 32), "fov_deg"),
        (lambda: camera_from_dict({"model": "nope"}), "model"),
        (lambda: camera_from_dict({"model": "pinhole", "width": 4, "height": 4, "fx": 1, "fy": 1, "cx": 0, "cy": 0, "zz": 1}), "zz"),
    ],
)
def test_invalid_parameters_raise_value_error_naming_them(make, name):
    with pytest.raises(ValueError, match=name):
        make()
