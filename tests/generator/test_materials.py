"""Material families: deterministic JSON-safe draws, perceptual palettes, blackbody colours (pure Python)."""

import json

import colour
import numpy as np
import pytest

from lenscope.errors import UserError
from lenscope.generator.materials import (
    ARCHITECTURE_SLOTS,
    FAMILIES,
    LUMA_709,
    blackbody_rgb,
    is_solid,
    sample_material,
)


def _rng(seed):
    return np.random.default_rng(np.random.SeedSequence([seed, 5]))


def _colours(params):
    return {k: v for k, v in params.items() if isinstance(v, list) and len(v) == 3}


def test_at_least_fifteen_families_and_slots_use_known_families():
    assert len(FAMILIES) >= 15 and len(set(FAMILIES)) == len(FAMILIES)
    for slot in ("floor", "wall", "ceiling", "skirting", "door_frame", "door_leaf", "window_frame", "glass"):
        assert ARCHITECTURE_SLOTS[slot] and set(ARCHITECTURE_SLOTS[slot]) <= set(FAMILIES)


@pytest.mark.parametrize("family", FAMILIES)
def test_sample_is_deterministic_json_safe_and_in_gamut(family):
    a, b = sample_material(family, _rng(3)), sample_material(family, _rng(3))
    assert json.dumps(a, sort_keys=True, allow_nan=False) == json.dumps(b, sort_keys=True, allow_nan=False)
    assert a["family"] == family
    for name, c in _colours(a["params"]).items():
        if name == "color" and family == "emission":
            assert abs(float(np.dot(c, LUMA_709)) - 1.0) < 1e-3
        else:
            assert all(0.0 <= x <= 1.0 for x in c), (family, name, c)


def test_seeds_vary_the_draws():
    for family in FAMILIES:
        draws = {json.dumps(sample_material(family, _rng(s)), sort_keys=True) for s in range(6)}
        assert len(draws) >= 3, family


def test_wall_paints_are_light_and_muted_woods_are_warm():
    def lch(rgb):
        lab = colour.XYZ_to_Lab(colour.sRGB_to_XYZ(np.asarray(rgb), apply_cctf_decoding=False))
        return lab[0], float(np.hypot(lab[1], lab[2])), float(np.degrees(np.arctan2(lab[2], lab[1])) % 360)

    for s in range(30):
        L, C, _ = lch(sample_material("painted_plaster", _rng(s))["params"]["base_color"])
        assert L > 55 and C < 25, (L, C)
        L, C, h = lch(sample_material("wood_oak", _rng(s))["params"]["base_color"])
        assert 40 < L < 75 and 50 < h < 90, (L, h)
        L, _, _ = lch(sample_material("wood_walnut", _rng(s))["params"]["base_color"])
        assert L < 45


def test_unknown_family_and_bad_rng():
    with pytest.raises(UserError, match="velour"):
        sample_material("velour", _rng(0))
    with pytest.raises(UserError, match="velour"):
        is_solid("velour")
    with pytest.raises(ValueError, match="rng"):
        sample_material("plastic", 7)


def test_is_solid():
    assert not is_solid("glass") and not is_solid("emission")
    assert is_solid("screen") and is_solid("wood_oak") and is_solid("metal_chrome")


def test_blackbody_luminance_one_and_warm_to_cool():
    prev_ratio = None
    for t in (2700.0, 3000.0, 4000.0, 5000.0, 6500.0):
        rgb = np.asarray(blackbody_rgb(t))
        assert abs(float(rgb @ LUMA_709) - 1.0) < 1e-4 and (rgb >= 0).all()
        ratio = rgb[2] / rgb[0]
        assert prev_ratio is None or ratio > prev_ratio  # bluer as the temperature rises
        prev_ratio = ratio
    assert blackbody_rgb(2700)[0] > 1.5 * blackbody_rgb(2700)[2]
    # 6500 K is close to the D65 white of Rec.709
    assert np.allclose(blackbody_rgb(6500.0), [1, 1, 1], atol=0.08)
    with pytest.raises(ValueError, match="temperature_k"):
        blackbody_rgb(50.0)
