"""Optics layer: sRGB encoding, exposure, MTF, lateral CA, cos^4 vignetting, sensor noise."""

import colour
import numpy as np
import pytest

from lenscope.camera_models import Pinhole
from lenscope.train.engine import optics as op


def test_srgb_matches_colour_science():
    x = np.linspace(0.0, 1.0, 1001).astype(np.float32)
    ref = colour.cctf_encoding(x.astype(np.float64), function="sRGB")
    np.testing.assert_allclose(op.srgb_encode(x), ref, atol=2e-6)


def test_display_srgb_exposure_and_clip():
    rgb = np.array([[[0.1, 0.2, 0.4], [2.0, 3.0, 10.0]]], dtype=np.float32)
    a = op.to_display_srgb(rgb, exposure_ev=1.0)
    b = op.to_display_srgb(rgb * 2.0)
    np.testing.assert_allclose(a, b, atol=1e-7)
    assert a.dtype == np.float32 and a.max() <= 1.0 and a.min() >= 0.0
    np.testing.assert_array_equal(a[0, 1], 1.0)


def test_auto_exposure_reaches_the_key():
    rgb = np.full((8, 8, 3), 0.05, np.float32)
    ev = op.auto_exposure_ev(rgb, None, 0.18)
    np.testing.assert_allclose(0.05 * 2**ev, 0.18, rtol=1e-5)


def test_mtf_softens_and_identity_at_one():
    rng = np.random.default_rng(0)
    img = rng.random((64, 64, 3)).astype(np.float32)
    assert op.mtf(img, 1.0) is img
    soft = op.mtf(img, 0.4)
    assert soft.shape == img.shape
    hf = lambda x: np.abs(np.diff(x, axis=1)).mean()  # noqa: E731
    assert hf(soft) < 0.6 * hf(img)


def test_lateral_ca_moves_red_out_and_blue_in():
    img = np.zeros((101, 101, 3), np.float32)
    img[50, 90, :] = 1.0  # a point 40 px right of the centre
    out = op.lateral_ca(img, 0.05)
    col = lambda ch: float((out[50, :, ch] * np.arange(101)).sum() / out[50, :, ch].sum())  # noqa: E731
    assert col(0) > 91.0 and col(2) < 89.0 and abs(col(1) - 90.0) < 1e-6


def test_vignetting_is_cos4_of_the_off_axis_angle():
    cam = Pinhole.from_fov(90.0, 64, 48)
    rays, _ = cam.ray_grid()
    img = np.ones((48, 64, 3), np.float32)
    out = op.vignetting(img, rays, 1.0)
    np.testing.assert_allclose(out[..., 0], rays[..., 2] ** 4, rtol=1e-5)
    half = op.vignetting(img, rays, 0.5)
    np.testing.assert_allclose(half[..., 0], 0.5 + 0.5 * rays[..., 2] ** 4, rtol=1e-5)


def test_sensor_noise_variance():
    rng = np.random.default_rng(2)
    x = np.full((400, 400, 3), 0.3, np.float32)
    y = op.sensor_noise(x, 1e-2, 1e-4, rng)
    np.testing.assert_allclose(y.var(), 1e-2 * 0.3 + 1e-4, rtol=0.03)
    np.testing.assert_allclose(y.mean(), 0.3, atol=1e-3)


_BITGENS = {
    "pcg64": lambda: np.random.PCG64(5),
    "pcg64dxsm": lambda: np.random.PCG64DXSM(5),
    "philox": lambda: np.random.Philox(key=np.array([3, 4], dtype=np.uint64)),
    "sfc64": lambda: np.random.SFC64(5),
    "mt19937": lambda: np.random.MT19937(5),
}


@pytest.mark.parametrize("name", sorted(_BITGENS))
@pytest.mark.parametrize("n", [0, 1, 4096, 4097, 4098, 4099])
@pytest.mark.parametrize("half_buffered", [False, True])
def test_noise_draws_are_the_generators_bytes_and_leave_the_same_state(name, n, half_buffered):
    a, b = np.random.Generator(_BITGENS[name]()), np.random.Generator(_BITGENS[name]())
    for g in (a, b):
        g.random()
        if half_buffered:  # one 32-bit draw leaves half of a 64-bit word buffered
            g.integers(0, 2**32, dtype=np.uint32)
    got = op.noise_draws(a, n)
    assert got.dtype == np.dtype("<u2") and got.shape == (n,)
    np.testing.assert_array_equal(got, np.frombuffer(b.bytes(2 * n), dtype="<u2"))
    # every kind of later draw continues the same stream
    assert a.integers(0, 2**32, size=5, dtype=np.uint32).tolist() == b.integers(0, 2**32, size=5, dtype=np.uint32).tolist()
    assert a.random() == b.random() and a.integers(7) == b.integers(7)


def test_apply_optics_deterministic_logged_and_in_range():
    cam = Pinhole.from_fov(80.0, 48, 36)
    rays, _ = cam.ray_grid()
    rgb = np.random.default_rng(3).random((36, 48, 3)).astype(np.float32) * 2
    mask = np.ones((36, 48), bool)
    a, ra = op.apply_optics(rgb, rays, mask, np.random.default_rng(5))
    b, rb = op.apply_optics(rgb, rays, mask, np.random.default_rng(5))
    c, _ = op.apply_optics(rgb, rays, mask, np.random.default_rng(6))
    np.testing.assert_array_equal(a, b)
    assert ra == rb and set(ra) == {"mtf", "ca", "vignette", "ev", "shot", "read", "wb", "wb_gains"}
    assert not np.array_equal(a, c)
    assert a.min() >= 0.0 and a.max() <= 1.0 and a.dtype == np.float32
    assert 0.35 <= ra["mtf"] <= 1.0


def test_mtf_share_is_half():
    cam = Pinhole.from_fov(80.0, 16, 12)
    rays, _ = cam.ray_grid()
    rgb = np.full((12, 16, 3), 0.2, np.float32)
    rng = np.random.default_rng(7)
    n = sum(op.apply_optics(rgb, rays, np.ones((12, 16), bool), rng)[1]["mtf"] < 1.0 for _ in range(600))
    assert 0.44 < n / 600 < 0.56


def test_panorama_gets_no_vignetting():
    cam = Pinhole.from_fov(80.0, 16, 12)
    rays, _ = cam.ray_grid()
    _, rec = op.apply_optics(np.ones((12, 16, 3), np.float32), rays, np.ones((12, 16), bool),
                             np.random.default_rng(0), is_pano=True)
    assert rec["vignette"] == 0.0


def test_white_balance_neutralises_a_colour_cast_and_keeps_luminance():
    rng = np.random.default_rng(0)
    grey = rng.uniform(0.1, 1.0, (20, 30, 1)).astype(np.float32)
    warm = grey * np.array([1.6, 1.0, 0.45], np.float32)  # a 2700 K-like cast
    mask = np.ones((20, 30), bool)
    full = warm * op.white_balance_gains(warm, mask, 1.0)
    means = full.reshape(-1, 3).mean(axis=0)
    assert np.allclose(means / means[1], 1.0, atol=1e-4)
    lum = lambda x: x.reshape(-1, 3).mean(axis=0) @ op.LUMA  # noqa: E731
    assert abs(lum(full) - lum(warm)) < 1e-4 * lum(warm)
    half = warm * op.white_balance_gains(warm, mask, 0.5)
    r = half.reshape(-1, 3).mean(axis=0)
    assert 1.0 < r[0] / r[1] < 1.6  # partial correction stays between the cast and neutral
    assert np.allclose(op.white_balance_gains(warm, mask, 0.0), 1.0)


def test_srgb_encode_in_place_equals_the_copying_curve():
    x = np.concatenate([np.linspace(-0.5, 1.5, 200001), np.geomspace(1e-7, 1.0, 20001),
                        [0.0, 0.0031308, 1.0, np.nextafter(np.float32(1.0), np.float32(0.0)), 7.0]]).astype(np.float32)
    ref = op.srgb_encode(x)
    got = op.srgb_encode(x.copy(), inplace=True)
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got, ref)
    assert np.sum(got == 1.0) == np.sum(x >= 1.0)
    xd = np.clip(x.astype(np.float64), 0, 1)  # the IEC 61966-2-1 curve in float64
    exact = np.where(xd <= 0.0031308, 12.92 * xd, 1.055 * xd ** (1 / 2.4) - 0.055)
    assert np.abs(ref - exact).max() < 1e-6
    with pytest.raises(ValueError, match="float32"):
        op.srgb_encode(x.astype(np.float64), inplace=True)


def test_masked_channel_means_and_auto_exposure_in_float64():
    rng = np.random.default_rng(4)
    rgb = (rng.random((37, 53, 3)) * np.array([2.0, 1.0, 0.5])).astype(np.float32)
    mask = rng.random((37, 53)) > 0.4
    ref = rgb.reshape(-1, 3)[mask.reshape(-1)].mean(axis=0, dtype=np.float64)
    np.testing.assert_allclose(op.masked_channel_means(rgb, mask), ref, rtol=1e-12)
    empty = np.zeros_like(mask)
    np.testing.assert_allclose(op.masked_channel_means(rgb, empty), rgb.reshape(-1, 3).mean(axis=0, dtype=np.float64),
                               rtol=1e-12)
    lum = rgb.astype(np.float64).reshape(-1, 3)[mask.reshape(-1)] @ op.LUMA_709
    np.testing.assert_allclose(op.auto_exposure_ev(rgb, mask), np.log2(0.18 / lum.mean()), rtol=1e-12)


def test_lateral_ca_equals_per_plane_warps_and_keeps_green():
    import cv2

    rng = np.random.default_rng(8)
    img = rng.random((45, 61, 3)).astype(np.float32)
    out = op.lateral_ca(img, 0.003)
    np.testing.assert_array_equal(out[..., 1], img[..., 1])
    for ch, s in ((0, 1.003), (2, 0.997)):
        m = cv2.getRotationMatrix2D((30.0, 22.0), 0.0, s)
        ref = cv2.warpAffine(np.ascontiguousarray(img[..., ch]), m, (61, 45), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REFLECT)
        np.testing.assert_array_equal(out[..., ch], ref)


def test_apply_optics_equals_the_unfused_steps_and_leaves_its_input():
    """White balance and exposure fused into one multiply, in-place sRGB: equal to the step-by-step chain
    within float32 rounding, with the same random draws."""
    cam = Pinhole.from_fov(70.0, 40, 30)
    rays, _ = cam.ray_grid()
    rgb = (np.random.default_rng(9).random((30, 40, 3)) ** 2 * 3).astype(np.float32)
    mask = np.random.default_rng(10).random((30, 40)) > 0.2
    before = rgb.copy()
    cfg = op.OpticsConfig()
    for seed in range(6):
        got, rec = op.apply_optics(rgb, rays, mask, np.random.default_rng(seed), cfg)
        np.testing.assert_array_equal(rgb, before)
        rng = np.random.default_rng(seed)  # replay the parameter draws, then the noise draw
        if rng.random() < cfg.mtf_prob:
            rng.uniform()
        for _ in range(6):
            rng.uniform()
        x = op.vignetting(op.lateral_ca(op.mtf(rgb, rec["mtf"]), rec["ca"]), rays, rec["vignette"])
        x = x * op.white_balance_gains(x, mask, rec["wb"])
        x = x * np.float32(2.0 ** rec["ev"])
        ref = op.srgb_encode(op.sensor_noise(x, rec["shot"], rec["read"], rng))
        np.testing.assert_allclose(got, ref, atol=1e-6, rtol=0)
