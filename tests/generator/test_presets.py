"""Render presets (no Blender): final and gen1 use adaptive sampling + OpenImageDenoise, the -plain presets
keep plain sampling; the new settings are validated and recorded."""

import pytest

from lenscope.errors import UserError
from lenscope.generator.presets import PRESETS, RenderSettings, preset


def test_final_and_gen1_use_adaptive_sampling_with_oidn():
    for name, size, samples in (("final", (3072, 1536), 16), ("gen1", (2160, 1080), 8)):
        s = preset(name)
        assert (s.width, s.height) == size
        assert s.samples == samples
        assert s.adaptive and s.adaptive_threshold == 0.01 and s.adaptive_min_samples == 0
        assert s.denoise and s.denoise_passes == "RGB_ALBEDO_NORMAL"
        assert s.denoise_prefilter == "ACCURATE" and s.denoise_quality == "HIGH"
        assert s.light_tree


def test_plain_presets_are_plain():
    for name, size, samples in (("final-plain", (3072, 1536), 128), ("gen1-plain", (2160, 1080), 64)):
        s = preset(name)
        assert (s.width, s.height, s.samples) == (*size, samples)
        assert not s.adaptive and not s.denoise
        base = preset(name.removesuffix("-plain"))
        assert s.replace(samples=base.samples, adaptive=True, denoise=True) == base  # only the sampling differs


def test_test_and_preview_keep_their_behaviour():
    assert preset("test") == RenderSettings(width=64, height=32, samples=4)
    assert preset("preview") == RenderSettings(width=768, height=384, samples=16, denoise=True)
    assert set(PRESETS) >= {"test", "preview", "final", "gen1", "final-plain", "gen1-plain"}


def test_new_settings_are_recorded_and_validated():
    d = preset("final").to_dict()
    for key in ("adaptive_min_samples", "denoise_passes", "denoise_prefilter", "denoise_quality", "light_tree"):
        assert key in d
    assert RenderSettings(**d) == preset("final")
    bad = [dict(adaptive_threshold=0.0), dict(adaptive_threshold=2.0), dict(adaptive_min_samples=-1),
           dict(samples=8, adaptive_min_samples=9), dict(denoise_passes="RGB_NORMAL"),
           dict(denoise_prefilter="SLOW"), dict(denoise_quality="ULTRA")]
    for kw in bad:
        with pytest.raises(UserError, match=next(iter(kw)) if "samples" not in kw else "adaptive_min_samples"):
            RenderSettings(**kw)
