"""lenscope.colour: the one display conversion (docs/conventions.md, Colour) and Rec.709 luminance."""

from __future__ import annotations

import colour
import numpy as np
import pytest

from lenscope import colour as lc


def test_oetf_matches_colour_science_and_clips():
    x = np.linspace(-0.5, 1.5, 2001)
    ref = colour.cctf_encoding(np.clip(x, 0.0, 1.0), function="sRGB")
    out = lc.srgb_oetf(x)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, ref, atol=2e-6)
    assert out[x >= 1.0].min() == 1.0 and out[x <= 0.0].max() == 0.0


def test_display_conversion_exposure_and_8_bit():
    rng = np.random.default_rng(0)
    rgb = rng.uniform(0.0, 2.0, (4, 5, 3))
    np.testing.assert_array_equal(lc.to_display_srgb(rgb, exposure_ev=-1.0), lc.to_display_srgb(rgb * 0.5))
    u8 = lc.to_display_srgb8(rgb)
    assert u8.dtype == np.uint8
    np.testing.assert_array_equal(u8, np.round(lc.srgb_oetf(rgb) * 255).astype(np.uint8))
    with pytest.raises(ValueError, match="3 channels"):
        lc.to_display_srgb(np.zeros((4, 4)))


def test_luminance_is_rec709():
    assert lc.luminance([1.0, 1.0, 1.0]) == pytest.approx(1.0)
    np.testing.assert_allclose(lc.luminance(np.eye(3)), [0.2126, 0.7152, 0.0722])
    with pytest.raises(ValueError, match="rgb"):
        lc.luminance(np.zeros((2, 4)))


def test_every_part_uses_the_same_function():
    from lenscope.shards import inspect
    from lenscope.train.engine import optics

    assert optics.to_display_srgb is lc.to_display_srgb and optics.srgb_encode is lc.srgb_oetf
    assert inspect.to_display_srgb is lc.to_display_srgb
