"""The optics probe: sharpness, the MI estimator, and the probe on a real shard."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lenscope.train.engine.optics_probe import equal_frequency_bins, mutual_information_bits, probe, sharpness

from tuple_scenes import make_shard

pytestmark = pytest.mark.timeout(180)


def test_sharpness_falls_with_blur_and_ignores_contrast():
    import cv2

    rng = np.random.default_rng(0)
    img = rng.random((64, 64, 3)).astype(np.float32)
    blurred = cv2.GaussianBlur(img, (0, 0), 2.0)
    assert sharpness(blurred) < 0.2 * sharpness(img)
    assert sharpness(0.5 * img + 0.25) == pytest.approx(sharpness(img), rel=1e-4)
    assert sharpness(np.full((32, 32, 3), 0.3, np.float32)) == 0.0
    mask = np.zeros((64, 64), bool)
    mask[16:48, 16:48] = True
    half = img.copy()
    half[~mask] = 0.0  # a black surround outside the mask does not count
    assert sharpness(half, mask) == pytest.approx(sharpness(img[16:48, 16:48]), rel=0.15)


def test_the_mutual_information_estimator():
    rng = np.random.default_rng(1)
    x, y = rng.normal(size=4000), rng.normal(size=4000)
    assert abs(mutual_information_bits(x, y)) < 0.02  # independent
    assert mutual_information_bits(x, np.exp(x)) == pytest.approx(3.0, abs=0.02)  # a function: log2(8) bits
    rho = 0.8
    z = rho * x + np.sqrt(1 - rho**2) * y
    assert 0.5 < mutual_information_bits(x, z) < -0.5 * np.log2(1 - rho**2)  # binning loses a little
    assert np.bincount(equal_frequency_bins(x, 8)).tolist() == [500] * 8


@pytest.mark.slow
def test_the_probe_on_a_real_shard(tmp_path, capsys):
    from lenscope.cli import main
    from lenscope.shards.dataset import resolve
    from lenscope.train.engine.tuples import TupleConfig

    shard = make_shard(tmp_path, n_scenes=1, n_poses=5, width=256)
    cfg = TupleConfig(long_side=56, check_long_side=48, check_level=0)
    res = probe(resolve(str(shard)), n_tuples=20, config=cfg)
    assert res.views >= 16 and np.isfinite(res.mi_off_bits) and np.isfinite(res.mi_on_bits)
    assert res == probe(resolve(str(shard)), n_tuples=20, config=cfg)  # deterministic
    out = tmp_path / "probe.json"
    assert main(["stats", "--optics-probe", str(shard), "--tuples", "20", "--long-side", "56", "--out", str(out)]) == 0
    assert "bits with the optics layer off" in capsys.readouterr().out
    assert set(json.loads(out.read_text())) == {"views", "mi_off_bits", "mi_on_bits", "bins"}
    assert main(["stats", "--optics-probe", str(shard), "--png", str(tmp_path / "x.png")]) == 2
