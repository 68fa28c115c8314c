"""The camera manifold: shares, ranges and priors with fixed seeds; invertibility; repair."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lenscope.camera_models import (
    CameraDraw,
    ManifoldConfig,
    camera_from_dict,
    camera_rotation,
    is_invertible,
    repair_step,
    rotations,
    sample_camera,
    with_resolution,
)
from lenscope.camera_models.base import FisheyeModel
from lenscope.camera_models.manifold import draw_parameters

from cm_helpers import angle_between

N = 20000
FAST = ManifoldConfig(check_grid=9)  # the statistics do not depend on the lattice of the check


class _Prior:
    """A prior draw (``draw_parameters``) with the attribute names of a CameraDraw."""

    def __init__(self, p):
        self.record = dict(p, pp_offset=list(p["pp_offset"]))
        self.roll_deg, self.tilt_deg, self.tilt_azimuth_deg = p["roll_deg"], p["tilt_deg"], p["tilt_azimuth_deg"]
        self.content_rotation = p["content_rotation"]


@pytest.fixture(scope="module")
def draws() -> list[_Prior]:
    """20000 prior draws: exactly what sample_camera draws from the same generator, before the
    (costly) build and invertibility check, which test_sample_camera_follows_the_priors covers."""
    rng = np.random.default_rng(20261212)
    return [_Prior(draw_parameters(rng, long_side=48)) for _ in range(N)]


@pytest.fixture(scope="module")
def aimed_draws() -> list[CameraDraw]:
    rng = np.random.default_rng(7)
    return [_Prior(draw_parameters(rng, aimed=True, long_side=48)) for _ in range(6000)]


@pytest.fixture(scope="module")
def full_draws() -> list[CameraDraw]:
    rng = np.random.default_rng(20261212)
    return [sample_camera(rng, long_side=48, config=FAST) for _ in range(2500)]


def test_sample_camera_follows_the_priors(full_draws):
    rng = np.random.default_rng(20261212)
    priors = [draw_parameters(rng, long_side=48) for _ in range(len(full_draws))]
    for d, p in zip(full_draws, priors):
        assert d.record["model"] == p["model"] and d.record["fov_deg"] == p["fov_deg"]
        assert d.roll_deg == p["roll_deg"] and d.tilt_deg == p["tilt_deg"]
        assert d.record["pp_offset"] == list(p["pp_offset"])
        assert (d.camera.width, d.camera.height) == (p["width"], p["height"])
    _check_resolution_and_aspect(full_draws)
    _check_drawn_fov(full_draws)


def _by_model(draws, model):
    return [d for d in draws if d.record["model"] == model]


def test_model_shares(draws):
    cfg = ManifoldConfig()
    models = [d.record["model"] for d in draws]
    for name, w in cfg.weights.items():
        share = models.count(name) / N
        sd = math.sqrt(w * (1 - w) / N)
        assert abs(share - w) < 4 * sd, (name, share, w)


def test_fov_ranges_and_distributions(draws, aimed_draws):
    cfg = ManifoldConfig()
    for name, (lo, hi) in cfg.fov_ranges_deg.items():
        fov = np.array([d.record["fov_deg"] for d in _by_model(draws, name)])
        assert fov.min() >= lo - 1e-9 and fov.max() <= hi + 1e-9, name
        if name == "equirectangular":
            assert (fov == 360).all()
        elif name in ("opencv", "pinhole"):
            # log-normal around 80 deg (sd 0.32 in log space), clipped to the range
            inside = fov[(fov > lo) & (fov < hi)]
            assert abs(np.median(fov) - 80.0) < 3.0, name
            z = (np.log([lo, hi]) - math.log(80.0)) / 0.32
            from math import erf

            cdf = lambda x: 0.5 * (1 + erf(x / math.sqrt(2)))  # noqa: E731
            assert abs(np.mean(fov <= lo + 1e-9) - cdf(z[0])) < 0.015, name
            assert abs(np.mean(fov >= hi - 1e-9) - (1 - cdf(z[1]))) < 0.015, name
            assert len(inside) > 0.5 * len(fov)
        else:
            # log-uniform: log FoV uniform over [log lo, log hi]
            u = (np.log(fov) - math.log(lo)) / (math.log(hi) - math.log(lo))
            assert abs(u.mean() - 0.5) < 0.03 and abs(np.mean(u < 0.25) - 0.25) < 0.04, name
    # aimed: every lower bound raised to 90 deg, capped at the model's maximum
    for name, (lo, hi) in cfg.fov_ranges_deg.items():
        fov = np.array([d.record["fov_deg"] for d in _by_model(aimed_draws, name)])
        assert len(fov) > 0
        assert fov.min() >= min(max(lo, 90.0), hi) - 1e-9, name
        assert all(d.record["aimed"] for d in _by_model(aimed_draws, name))
    pin = np.array([d.record["fov_deg"] for d in _by_model(aimed_draws, "pinhole")])
    assert np.mean(pin == 90.0) > 0.3 and pin.max() <= 95.0


def _check_drawn_fov(draws):
    for d in draws:
        cam, rec = d.camera, d.record
        if rec["model"] == "equirectangular":
            assert cam.fov_deg == 360.0
        elif rec["model"] in ("opencv", "pinhole") and max(map(abs, rec["pp_offset"])) == 0.0:
            assert cam.fov_deg == pytest.approx(rec["fov_deg"], abs=0.5)
        elif rec["model"] in ("fisheye624", "eucm", "mei", "spherical_crop"):
            assert cam.fov_deg == pytest.approx(rec["fov_deg"], abs=1e-6)


def test_principal_point_prior(draws):
    pp = np.array([d.record["pp_offset"] for d in draws if d.record["model"] != "equirectangular"])
    a = np.abs(pp)
    assert a.max() <= 0.22 + 1e-12
    # per draw one component: 90% Gaussian (sd 1.2%, clipped 5%), 10% uniform to 22%
    big = (a > 0.05).any(axis=1)
    p_uniform_big = 1 - (0.05 / 0.22) ** 2
    assert abs(big.mean() - 0.1 * p_uniform_big) < 0.01
    # per axis: P(|x| <= 1 sd) = 0.9 * 0.6827 + 0.1 * 0.012 / 0.22
    assert abs(np.mean(a <= 0.012) - (0.9 * 0.6827 + 0.1 * 0.012 / 0.22)) < 0.01
    assert abs(np.mean(a == 0.05) - 0.9 * 2 * (1 - 0.5 * (1 + math.erf(0.05 / 0.012 / math.sqrt(2))))) < 0.002
    pano = [d for d in draws if d.record["model"] == "equirectangular"]
    assert all(d.record["pp_offset"] == [0.0, 0.0] for d in pano)


def test_roll_prior(draws):
    roll = np.array([d.roll_deg for d in draws if d.record["model"] != "equirectangular"])
    assert roll.min() >= -180 and roll.max() < 180
    # 90%: Cauchy mixture (scales 0.06 and 5.7 deg, weights 1/3 and 2/3) clipped at 30; 10% uniform
    def cauchy_cdf_abs(x, s):
        return 2 / math.pi * math.atan(x / s)

    for x in (0.1, 1.0, 5.0, 20.0):
        mix = cauchy_cdf_abs(x, 0.06) / 3 + 2 * cauchy_cdf_abs(x, 5.7) / 3
        expected = 0.9 * mix + 0.1 * (2 * x / 360)
        assert abs(np.mean(np.abs(roll) < x) - expected) < 0.012, x
    at_clip = np.mean(np.abs(np.abs(roll) - 30.0) < 1e-9)
    expected_clip = 0.9 * (1 / 3 * (1 - cauchy_cdf_abs(30, 0.06)) + 2 / 3 * (1 - cauchy_cdf_abs(30, 5.7)))
    assert abs(at_clip - expected_clip) < 0.01
    assert abs(np.mean(np.abs(roll) > 30.0) - 0.1 * 300 / 360) < 0.01


def test_tilt_prior(draws):
    tilt = np.array([d.tilt_deg for d in draws if d.record["model"] != "equirectangular"])
    az = np.array([d.tilt_azimuth_deg for d in draws if d.record["model"] != "equirectangular"])
    assert tilt.min() >= 0 and tilt.max() <= 12.0
    for x in (2.0, 4.0, 8.0):
        expected = 0.9 * (1 - math.exp(-(x**2) / (2 * 16.0))) + 0.1 * x / 12
        assert abs(np.mean(tilt < x) - expected) < 0.012, x
    assert abs(np.mean(tilt == 12.0) - 0.9 * math.exp(-144 / 32)) < 0.005
    assert abs(np.mean(az > 0) - 0.5) < 0.02


def _check_resolution_and_aspect(draws):
    for d in draws:
        cam, model = d.camera, d.record["model"]
        assert max(cam.width, cam.height) == 48
        assert d.record["width"] == cam.width and d.record["height"] == cam.height
        if model in ("opencv", "pinhole"):
            a = d.record["aspect"]
            assert min(abs(a - r) for r in (4 / 3, 3 / 2, 16 / 9, 3 / 4, 2 / 3, 9 / 16)) < 1e-12
        elif model in ("fisheye624", "eucm", "mei"):
            assert cam.width == cam.height
        elif model == "equirectangular":
            assert cam.width == 2 * cam.height
        else:  # angular ratio of the crop
            assert cam.vfov_deg == pytest.approx(min(cam.fov_deg * cam.height / cam.width, 180.0), rel=1e-12)
            assert cam.width / cam.height == pytest.approx(d.record["aspect"], rel=0.05)
            assert cam.vfov_deg <= 180.0 + 1e-9
    default = sample_camera(np.random.default_rng(0))
    assert max(default.camera.width, default.camera.height) == 518


def test_portrait_share_and_content_rotation(draws):
    rect = [d.record["aspect"] < 1 for d in draws if d.record["model"] in ("opencv", "pinhole")]
    assert abs(np.mean(rect) - 0.25) < 0.015
    pano = [d for d in draws if d.record["model"] == "equirectangular"]
    Rs = np.stack([d.content_rotation for d in pano])
    assert rotations.is_rotation(Rs)
    assert np.abs(Rs.mean(axis=0)).max() < 0.05
    assert all(d.content_rotation is None for d in draws[:2000] if d.record["model"] != "equirectangular")
    assert all(d.roll_deg == 0 and d.tilt_deg == 0 for d in pano)


def test_every_drawn_camera_is_invertible_over_its_image():
    rng = np.random.default_rng(11)
    seen = set()
    for i in range(150):
        d = sample_camera(rng, aimed=bool(i % 2), long_side=96)
        cam = d.camera
        seen.add(d.record["model"])
        assert is_invertible(cam, grid=65, tol_px=1e-4), d.record
        rays, valid = cam.ray_grid()
        if isinstance(cam, FisheyeModel):
            assert valid[cam.height // 2, cam.width // 2]
            assert cam.theta_limit >= math.radians(d.record["fov_deg"]) / 2 - 1e-9
        else:
            assert valid.all(), d.record
        back, ok = cam.project(rays[valid])
        assert ok.all() and np.abs(back - cam.pixel_grid()[valid]).max() < 1e-4
    assert len(seen) == 7


def test_check_rejects_and_shrinks_folding_distortion():
    from lenscope.camera_models import OpenCV

    bad = OpenCV(width=64, height=48, fx=20.0, fy=20.0, cx=31.5, cy=23.5, k1=-0.3)
    assert not is_invertible(bad)
    # a config whose corner distortion always folds: the draw is shrunk until it is invertible
    cfg = ManifoldConfig(weights={"opencv": 1.0}, opencv_corner_k=((-0.9, -0.8), (-0.3, -0.2), (0.0, 0.0)))
    rng = np.random.default_rng(5)
    for _ in range(20):
        d = sample_camera(rng, long_side=64, config=cfg)
        assert is_invertible(d.camera, grid=65)
        assert d.record["shape"]["c1"] > -0.8  # halved at least once
        assert d.record["params"]["k1"] == pytest.approx(d.record["shape"]["c1"] / math.tan(math.radians(d.record["fov_deg"]) / 2) ** 2)


def test_records_are_json_safe_and_deterministic():
    a = [sample_camera(np.random.default_rng(99), long_side=64).record for _ in range(3)]
    rng1, rng2 = np.random.default_rng(123), np.random.default_rng(123)
    for _ in range(200):
        d1, d2 = sample_camera(rng1, long_side=64), sample_camera(rng2, long_side=64)
        s = json.dumps(d1.record, sort_keys=True)
        assert s == json.dumps(d2.record, sort_keys=True)
        rec = json.loads(s)
        assert camera_from_dict(rec["params"]) == d1.camera
        assert set(rec) >= {"model", "fov_deg", "width", "height", "aspect", "pp_offset", "roll_deg", "tilt_deg", "params", "aimed"}
    assert a[0] == a[1] == a[2]
    with pytest.raises(ValueError, match="rng"):
        sample_camera(5)


def test_camera_rotation_is_tilt_then_roll():
    rng = np.random.default_rng(4)
    d = next(d for d in (sample_camera(rng, long_side=32) for _ in range(200)) if d.tilt_deg > 3 and abs(d.roll_deg) > 1)
    R = camera_rotation(d)
    assert rotations.is_rotation(R)
    z = R @ [0.0, 0.0, 1.0]
    assert math.degrees(math.acos(z[2])) == pytest.approx(d.tilt_deg)
    az = math.radians(d.tilt_azimuth_deg)
    assert math.atan2(z[1], z[0]) == pytest.approx(az)
    np.testing.assert_allclose(R, rotations.tilt_matrix(d.tilt_deg, d.tilt_azimuth_deg) @ rotations.roll_matrix(d.roll_deg), atol=1e-15)
    level = CameraDraw(d.camera, 0.0, 0.0, 0.0, None, d.record)
    np.testing.assert_allclose(camera_rotation(level), np.eye(3), atol=1e-15)


def test_repair_steps_reach_the_target():
    rng = np.random.default_rng(8)
    cfg = ManifoldConfig()
    for model in ("opencv", "pinhole", "fisheye624", "eucm", "mei", "spherical_crop", "equirectangular"):
        d = next(d for d in (sample_camera(rng, long_side=64) for _ in range(2000)) if d.record["model"] == model)
        hi = cfg.fov_ranges_deg[model][1]
        fov0, tilt0, pp0 = d.record["fov_deg"], d.tilt_deg, np.array(d.record["pp_offset"])
        d1 = repair_step(d, 0.5)
        assert d1.record["fov_deg"] == pytest.approx(fov0 + 0.5 * (hi - fov0))
        assert d1.tilt_deg == pytest.approx(0.5 * tilt0)
        np.testing.assert_allclose(d1.record["pp_offset"], 0.5 * pp0)
        d2 = repair_step(d1, 0.8)
        assert d2.record["fov_deg"] == pytest.approx(fov0 + 0.9 * (hi - fov0))
        d3 = repair_step(d2, 1.0)
        for dd in (d1, d2, d3):
            assert dd.record["model"] == model and dd.roll_deg == d.roll_deg
            assert is_invertible(dd.camera, grid=33)
            assert max(dd.camera.width, dd.camera.height) == 64
        assert d3.record["fov_deg"] == pytest.approx(hi) and d3.tilt_deg == 0.0
        assert d3.record["pp_offset"] == [0.0, 0.0]
        if model == "equirectangular":
            assert d3.record["aspect"] == 2.0 and d3.content_rotation is d.content_rotation
        elif model == "spherical_crop":
            assert d3.record["aspect"] == pytest.approx(max(1.0, hi / 180.0))
        else:
            assert d3.record["aspect"] == pytest.approx(1.0) and d3.camera.width == d3.camera.height
    wide = repair_step(d, 1.0, wide_fov_deg=360.0)
    assert wide.record["fov_deg"] == 360.0
    with pytest.raises(ValueError, match="fraction"):
        repair_step(d, 1.5)


def test_with_resolution_keeps_rays():
    rng = np.random.default_rng(9)
    for _ in range(30):
        d = sample_camera(rng, long_side=518)
        small = with_resolution(d, 96)
        assert max(small.camera.width, small.camera.height) == 96
        assert small.record["width"] == small.camera.width and small.record["model"] == d.record["model"]
        assert small.roll_deg == d.roll_deg and small.tilt_deg == d.tilt_deg
        rel = np.array([[0.5, 0.5], [0.25, 0.7], [0.9, 0.1]])
        r1, ok1 = d.camera.unproject(rel * [d.camera.width, d.camera.height] - 0.5)
        r2, ok2 = small.camera.unproject(rel * [small.camera.width, small.camera.height] - 0.5)
        both = ok1 & ok2
        assert both[0] and angle_between(r1[both], r2[both]).max() < 1e-9


def test_angular_resolution_at_the_principal_point():
    from lenscope.camera_models import Equirectangular, Pinhole
    from lenscope.camera_models.manifold import angular_resolution

    pin = Pinhole(width=640, height=480, fx=500.0, fy=500.0, cx=319.5, cy=239.5)
    assert abs(angular_resolution(pin) - 500.0 * np.pi / 180.0) < 1e-3  # f px per radian at the centre
    assert abs(angular_resolution(Equirectangular(width=3072, height=1536)) - 3072 / 360) < 1e-12


def test_the_source_resolution_floor():
    """Paper, camera-model table: no draw finer than the 3072 x 1536 source (8.53 px/deg); today
    about 7% of 518 px draws exceed it. The floor lowers their resolution and draws nothing more."""
    from lenscope.camera_models.manifold import angular_resolution

    floor = 3072 / 360
    ratios, lowered = [], 0
    for i in range(600):
        a = sample_camera(np.random.default_rng(i), long_side=518)
        b = sample_camera(np.random.default_rng(i), long_side=518, max_px_per_deg=floor)
        ratios.append(angular_resolution(a.camera) / floor)
        assert angular_resolution(b.camera) <= floor * (1 + 1e-9)
        if ratios[-1] > 1:
            lowered += 1
            assert b.record["resolution_floor"]["px_per_deg"] == pytest.approx(ratios[-1] * floor)
            assert max(b.camera.width, b.camera.height) < 518 and b.record["fov_deg"] == a.record["fov_deg"]
        else:
            assert b.record == a.record  # untouched
        r1, r2 = np.random.default_rng(i), np.random.default_rng(i)
        sample_camera(r1, long_side=518)
        sample_camera(r2, long_side=518, max_px_per_deg=floor)
        assert r1.random() == r2.random()  # the same draws from the generator
    share = lowered / len(ratios)
    assert 0.02 < share < 0.15 and max(ratios) > 1.3, (share, max(ratios))
