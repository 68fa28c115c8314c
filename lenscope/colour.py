"""Colour: Rec.709 luminance and the one conversion from scene-linear Rec.709 to display sRGB.

docs/conventions.md: renders are scene-linear Rec.709 HDR; the trainer's optics layer
(``lenscope.train.engine.optics``) converts them to display sRGB with :func:`to_display_srgb`, and every
preview (the scene preview PNG, shard contact sheets, tuple previews) uses the same function.
Pure numpy (no OpenCV), so that the generator, the shards and the Blender add-on can use it.
"""

from __future__ import annotations

import numpy as np

#: Rec.709 luminance weights of scene-linear RGB.
LUMA_709 = np.array([0.2126, 0.7152, 0.0722])

_LINEAR_LIMIT = np.float32(0.0031308)
_AT_ONE = np.float32(1.055) * np.power(np.float32(1.0), np.float32(1.0 / 2.4)) - np.float32(0.055)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec.709 luminance ``(...)`` float64 of scene-linear RGB ``(..., 3)``."""
    rgb = np.asarray(rgb, dtype=np.float64)
    if rgb.shape[-1] != 3:
        raise ValueError(f"rgb: expected (..., 3), got {rgb.shape}")
    return rgb @ LUMA_709


def srgb_oetf(x: np.ndarray, *, inplace: bool = False) -> np.ndarray:
    """Linear values, clipped to [0, 1] -> sRGB-encoded [0, 1] (IEC 61966-2-1 piecewise curve), float32.

    ``inplace=True`` lets the function clip a float32 ``x`` in place (the caller gives it up), which
    saves a copy on the training hot path; the result is the same either way.
    """
    if inplace:
        if not isinstance(x, np.ndarray) or x.dtype != np.float32:
            raise ValueError("x: inplace needs a float32 numpy array")
    else:
        x = np.array(x, dtype=np.float32, copy=True)
    np.clip(x, np.float32(0.0), np.float32(1.0), out=x)
    out = np.maximum(x, _LINEAR_LIMIT)
    np.power(out, np.float32(1.0 / 2.4), out=out)
    out *= np.float32(1.055)
    out -= np.float32(0.055)
    np.multiply(x, np.float32(12.92), out=out, where=x <= _LINEAR_LIMIT)  # few pixels: cheap
    # the curve gives 1 - 2^-24 at x = 1 in float32; adding exactly that gap there (0 elsewhere) makes it 1
    fix = np.greater_equal(x, np.float32(1.0)).view(np.uint8).astype(np.float32)
    fix *= np.float32(1.0) - _AT_ONE
    out += fix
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
