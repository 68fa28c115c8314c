"""Compiled camera projections: every camera model's ``project`` as one numba pass over the points.

Each point goes through :func:`lenscope.camera_models.compiled.project_point`, the same arithmetic
as the camera models' numpy ``project`` (each model's ``_project`` / ``_to_plane`` and
``CameraModel.project``: the same operations in the same order, no fast-math), so the pixels and
validity flags are bit for bit numpy's (tests/train/test_projection.py compares them model by
model). The online covisibility check (:mod:`.covis_online`) projects every
valid pixel of a view into each other view of the tuple; there the numpy chain's temporaries cost
several times the arithmetic.
"""

from __future__ import annotations

import math

import numpy as np

from lenscope.train.engine import _kernels
from lenscope.train.engine.resample.exact_map import camera_params

if _kernels.AVAILABLE:
    from lenscope.camera_models.compiled import project_point

    @_kernels.jit
    def _project_kernel(model, p, pts, pix, valid):
        """``CameraModel.project`` of every row of ``pts`` (N, 3) into ``pix`` (N, 2), ``valid`` (N,)."""
        for i in range(pts.shape[0]):
            u, v, ok = project_point(model, p, pts[i, 0], pts[i, 1], pts[i, 2])
            ok = ok and math.isfinite(u) and math.isfinite(v)
            valid[i] = ok
            pix[i, 0] = u if ok else 0.0
            pix[i, 1] = v if ok else 0.0


def project_points(camera, points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``camera.project(points)`` for float64 camera-frame points (N, 3): pixels (N, 2) float64 and
    validity (N,) bool, bit for bit the numpy model's; None when numba is missing or the camera's
    model is not one of the kernel's (the caller then calls ``camera.project``)."""
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got {points.shape}")
    spec = camera_params(camera)
    if spec is None:
        return None
    model, p, _, _ = spec
    n = points.shape[0]
    pix = np.empty((n, 2))
    valid = np.empty(n, dtype=np.bool_)
    _project_kernel(model, p, np.ascontiguousarray(points, dtype=np.float64), pix, valid)
    return pix, valid
