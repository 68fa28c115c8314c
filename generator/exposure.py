"""The exposure rule: one linear scale per scene so that renders are neither black nor blown out.

Pure numpy. ``build_blend`` renders a tiny probe panorama of the finished scene (CPU, fixed seed, no clamping)
and multiplies every emitter (lights, sky, emission shaders) by ``exposure_scale(median luminance)``:
the median Rec.709 luminance of a render of the scene then sits near ``KEY`` (a mid grey). The
RGB written to ``rgb.exr`` stays scene-linear, relative to the spec's watts by that factor, which is
recorded on the scene as ``lenscope_exposure``. Scaling the emitters rather than the film keeps
Cycles' indirect clamp at the same place relative to the image for every scene. Luminance
(``lenscope.colour.luminance``) and the display conversion of previews live in ``lenscope.colour``.
"""

from __future__ import annotations

import numpy as np

#: Target median luminance of a scene-linear render (photographic mid grey).
KEY = 0.18
#: Limits of the scale, against degenerate probes (a black probe gives the maximum).
SCALE_MIN, SCALE_MAX = 1e-4, 1e4


def exposure_scale(median_luminance: float, key: float = KEY) -> float:
    """Linear scale that maps ``median_luminance`` to ``key``, clamped, rounded to 6 significant digits."""
    m = float(median_luminance)
    scale = SCALE_MAX if not np.isfinite(m) or m <= 0.0 else float(np.clip(key / m, SCALE_MIN, SCALE_MAX))
    return float(f"{scale:.6g}")
