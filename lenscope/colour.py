"""Colour: Rec.709 luminance and the one conversion from scene-linear Rec.709 to display sRGB.

docs/conventions.md: renders are scene-linear Rec.709 HDR; the trainer's optics layer
(``lenscope.train.optics``) converts them to display sRGB with :func:`to_display_srgb`, and every
preview (the scene preview PNG, shard contact sheets, tuple previews) uses the same function.
Pure numpy (no OpenCV), so that the generator, the shards and the Blender add-on can use it.
"""

from __future__ import annotations

import numpy as np

#: Rec.709 luminance weights of scene-linear RGB.
LUMA_709 = np.array([0.2126, 0.7152, 0.0722])

_LINEAR_LIMIT = np.float32(0.0031308)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec.709 luminance ``(...)`` float64 of scene-linear RGB ``(..., 3)``."""
    rgb = np.asarray(rgb, dtype=np.float64)
    if rgb.shape[-1] != 3:
        raise ValueError(f"rgb: expected (..., 3), got {rgb.shape}")
    return rgb @ LUMA_709


def srgb_oetf(x: np.ndarray) -> np.ndarray:
    """Linear values, clipped to [0, 1] -> sRGB-encoded [0, 1] (IEC 61966-2-1 piecewise curve), float32."""
    x = np.clip(np.asarray(x, dtype=np.float32), 0.0, 1.0)
    hi = np.power(np.maximum(x, _LINEAR_LIMIT), np.float32(1.0 / 2.4))
    hi *= np.float32(1.055)
    hi -= np.float32(0.055)
    out = np.where(x <= _LINEAR_LIMIT, x * np.float32(12.92), hi)
    out[x >= 1.0] = 1.0
    return out


def to_display_srgb(rgb: np.ndarray, exposure_ev: float = 0.0) -> np.ndarray:
    """Scene-linear Rec.709 RGB ``(..., 3)`` -> display sRGB float32 in [0, 1]: times ``2^exposure_ev``,
    clip to [0, 1], sRGB transfer function (no tone curve: values above 1 clip)."""
    rgb = np.asarray(rgb)
    if rgb.shape[-1] != 3:
        raise ValueError(f"rgb must end in 3 channels, got {rgb.shape}")
    return srgb_oetf(rgb.astype(np.float32, copy=False) * np.float32(2.0**exposure_ev))


def to_display_srgb8(rgb: np.ndarray, exposure_ev: float = 0.0) -> np.ndarray:
    """:func:`to_display_srgb` quantised to 8 bits (rounded), uint8, for PNG previews."""
    return np.round(to_display_srgb(rgb, exposure_ev) * np.float32(255.0)).astype(np.uint8)
