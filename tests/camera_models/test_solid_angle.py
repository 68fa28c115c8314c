"""pixel_solid_angle sums to the solid angle each image covers."""

from __future__ import annotations

import math

import numpy as np
import torch

from lenscope.camera_models import CameraModel, Equirectangular, Fisheye624, Pinhole, SphericalCrop

from cm_helpers import CASES


def _rect_solid_angle(x0, x1, y0, y1):
    """Solid angle of the pyramid over the rectangle [x0, x1] x [y0, y1] of the plane z = 1."""
    F = lambda x, y: math.atan(x * y / math.sqrt(1 + x * x + y * y))  # noqa: E731
    return F(x1, y1) - F(x0, y1) - F(x1, y0) + F(x0, y0)


def test_full_panorama_sums_to_four_pi():
    eq = Equirectangular(64, 32)
    sa = eq.pixel_solid_angle()
    assert sa.shape == (32, 64) and (sa > 0).all()
    assert abs(sa.sum() - 4 * math.pi) < 1e-12
    # the generic geodesic-quadrilateral estimate tiles the sphere as well
    generic = CameraModel.pixel_solid_angle(eq)
    assert abs(generic.sum() - 4 * math.pi) < 1e-9
    assert np.abs(generic - sa).max() / sa.max() < 0.01


def test_spherical_crop_matches_analytic_value():
    crop = CASES["spherical_crop"]
    expected = (crop.lon_max - crop.lon_min) * (math.sin(crop.lat_max) - math.sin(crop.lat_min))
    assert abs(crop.pixel_solid_angle().sum() - expected) < 1e-12
    assert abs(crop.solid_angle - expected) < 1e-15
    crop2 = SphericalCrop.from_fov(120, 90, 45)
    assert abs(crop2.pixel_solid_angle().sum() - math.radians(120) * 2 * math.sin(math.radians(30))) < 1e-12


def test_pinhole_matches_analytic_value_and_cos_cubed():
    pin = CASES["pinhole"]
    x0, x1 = (-0.5 - pin.cx) / pin.fx, (pin.width - 0.5 - pin.cx) / pin.fx
    y0, y1 = (-0.5 - pin.cy) / pin.fy, (pin.height - 0.5 - pin.cy) / pin.fy
    sa = pin.pixel_solid_angle()
    assert abs(sa.sum() - _rect_solid_angle(x0, x1, y0, y1)) < 1e-12
    rays, _ = pin.ray_grid()
    approx = rays[..., 2] ** 3 / (pin.fx * pin.fy)  # paper Eq. 2: cos^3 of the off-axis angle
    assert np.abs(sa / approx - 1).max() < 2e-3


def test_fisheye_and_distorted_views_converge():
    fe = Fisheye624.from_fov(180, 256, 256)  # equidistant, the circle inscribed: a hemisphere
    sa = fe.pixel_solid_angle()
    assert abs(sa.sum() - 2 * math.pi) / (2 * math.pi) < 5e-3
    assert (sa[~fe.ray_grid()[1]] == 0).all()
    for name in ("opencv", "fisheye624", "eucm", "mei"):
        cam = CASES[name]
        coarse = cam.pixel_solid_angle().sum()
        fine = cam.resized(cam.width * 4, cam.height * 4).pixel_solid_angle().sum()
        assert abs(coarse - fine) / fine < 0.02, name


def test_like_sets_type():
    pin = Pinhole.from_fov(60, 16, 12)
    t = pin.pixel_solid_angle(like=torch.zeros(1, dtype=torch.float32))
    assert isinstance(t, torch.Tensor) and t.dtype == torch.float32 and t.shape == (12, 16)
    a = pin.pixel_solid_angle(like=np.zeros(1, np.float32))
    assert a.dtype == np.float32
