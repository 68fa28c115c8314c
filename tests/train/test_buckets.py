"""Buckets: ten shapes, multiples of 14, ratios 0.49-3.08; anisotropic resize of every modality."""

import numpy as np
import pytest

from lenscope.camera_models import Fisheye624, Pinhole
from lenscope.train.engine import buckets as bk


def test_ten_buckets_multiples_of_14_and_ratio_range():
    bs = bk.buckets(518)
    assert len(bs) == 10 and len(set(bs)) == 10
    assert all(h % 14 == 0 and w % 14 == 0 for h, w in bs)
    ratios = [w / h for h, w in bs]
    assert ratios == sorted(ratios)
    assert round(ratios[0], 2) == 0.49 and round(ratios[-1], 2) == 3.08
    assert max(max(hw) for hw in bs) == 518


@pytest.mark.parametrize("long_side", [56, 112, 252])
def test_small_buckets_stay_multiples_of_14(long_side):
    bs = bk.buckets(long_side)
    assert all(h % 14 == 0 and w % 14 == 0 and h >= 14 and w >= 14 for h, w in bs)
    assert max(max(hw) for hw in bs) == long_side


def test_bad_long_side_raises():
    with pytest.raises(ValueError, match="long_side"):
        bk.buckets(100)


def test_closest_bucket():
    h, w = bk.closest_bucket(4 / 3)
    assert (h, w) == (392, 518)
    h, w = bk.closest_bucket(2.0)
    assert (h, w) == (252, 518)


def test_nearest_resize_never_blends_depth():
    rng = np.random.default_rng(0)
    depth = rng.choice([1.0, 5.0], size=(37, 53)).astype(np.float32)
    out = bk.resize_nearest(depth, 28, 70)
    assert out.shape == (28, 70)
    assert set(np.unique(out)) <= {1.0, 5.0}


def test_nearest_resize_follows_the_pixel_centre_map():
    H, W, h, w = 30, 40, 14, 28
    idx = np.arange(H * W).reshape(H, W)
    out = bk.resize_nearest(idx, h, w)
    v, u = np.divmod(out, W)
    uu = (np.arange(w) + 0.5) * W / w - 0.5
    vv = (np.arange(h) + 0.5) * H / h - 0.5
    assert np.abs(u - uu[None]).max() <= 0.5 + 1e-9
    assert np.abs(v - vv[:, None]).max() <= 0.5 + 1e-9


def test_resized_rays_match_the_resized_camera():
    cam = Pinhole.from_fov(80.0, 160, 120)
    rays, _ = cam.ray_grid()
    for h, w in [(56, 98), (140, 84)]:
        out = bk.resize_rays(rays, h, w)
        ref, _ = cam.resized(w, h).ray_grid()
        np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=1e-5)
        ang = np.degrees(np.arccos(np.clip((out * ref).sum(-1), -1, 1)))
        assert ang.max() < 0.05  # bilinear on a smooth field: far below the pixel pitch (0.5 deg)


def test_resize_view_masks_depth_outside_the_circle():
    cam = Fisheye624.from_fov(180.0, 96, 96)
    rays, valid = cam.ray_grid()
    view = {"rgb": np.ones((96, 96, 3), np.float32), "rays": np.where(valid[..., None], rays, 0).astype(np.float32),
            "depth": np.where(valid, 2.0, 0.0).astype(np.float32), "mask": valid}
    out = bk.resize_view(view, 42, 70)
    assert out["rgb"].shape == (42, 70, 3) and out["rays"].shape == (42, 70, 3)
    assert out["depth"].shape == (42, 70) and out["mask"].dtype == bool
    assert np.all(out["depth"][~out["mask"]] == 0) and np.all(out["depth"][out["mask"]] == 2.0)
    assert 0.5 < out["mask"].mean() < 0.95


def test_area_resize_keeps_the_mean():
    rng = np.random.default_rng(1)
    img = rng.random((84, 112, 3)).astype(np.float32)
    out = bk.resize_rgb(img, 42, 56)
    np.testing.assert_allclose(out.mean((0, 1)), img.mean((0, 1)), atol=1e-4)
