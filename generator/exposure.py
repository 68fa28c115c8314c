"""The exposure rule: one linear scale per scene so that renders are neither black nor blown out.

Pure numpy. ``build_blend`` renders a tiny probe panorama of the finished scene (CPU, fixed seed, no clamping)
and multiplies every emitter (lights, sky, emission shaders) by ``exposure_scale(median luminance)``:
the median Rec.709 luminance of a render of the scene then sits near ``KEY`` (a mid grey). The
RGB written to ``rgb.exr`` stays scene-linear, relative to the spec's watts by that factor, which is
recorded on the scene as ``lenscope_exposure``. Scaling the emitters rather than the film keeps
Cycles' indirect clamp at the same place relative to the image for every scene.
"""

from __future__ import annotations

import numpy as np

#: Target median luminance of a scene-linear render (photographic mid grey).
KEY = 0.18
#: Limits of the scale, against degenerate probes (a black probe gives the maximum).
SCALE_MIN, SCALE_MAX = 1e-4, 1e4

LUMA_709 = np.array([0.2126, 0.7152, 0.0722])


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec.709 luminance of linear RGB ``(..., 3)``."""
    rgb = np.asarray(rgb, dtype=np.float64)
    if rgb.shape[-1] != 3:
        raise ValueError(f"rgb: expected (..., 3), got {rgb.shape}")
    return rgb @ LUMA_709


def exposure_scale(median_luminance: float, key: float = KEY) -> float:
    """Linear scale that maps ``median_luminance`` to ``key``, clamped, rounded to 6 significant digits."""
    m = float(median_luminance)
    scale = SCALE_MAX if not np.isfinite(m) or m <= 0.0 else float(np.clip(key / m, SCALE_MIN, SCALE_MAX))
    return float(f"{scale:.6g}")


def srgb_oetf(x: np.ndarray) -> np.ndarray:
    """Linear [0, 1] -> sRGB-encoded [0, 1] (IEC 61966-2-1)."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def tonemap_srgb(rgb: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """Scene-linear Rec.709 ``(H, W, 3)`` -> display sRGB uint8: scale, clip, sRGB transfer function."""
    rgb = np.asarray(rgb, dtype=np.float64)
    if rgb.ndim != 3 or rgb.shape[-1] != 3:
        raise ValueError(f"rgb: expected (H, W, 3), got {rgb.shape}")
    return np.round(srgb_oetf(rgb * float(exposure)) * 255.0).astype(np.uint8)
