"""Manifold cameras of every model, drawn once for the kernels' equivalence tests."""

from __future__ import annotations

import functools

import numpy as np

from lenscope.camera_models.manifold import sample_camera

#: every model the compiled kernels know
MODELS = ("pinhole", "opencv", "fisheye624", "eucm", "mei", "spherical_crop", "equirectangular")


@functools.lru_cache(maxsize=None)
def manifold_cameras(n_each: int = 4, seed: int = 0, long_side: int = 96) -> dict[str, tuple]:
    """Up to ``n_each`` cameras of each of :data:`MODELS` from the manifold (aimed and native draws);
    drawn once per argument set (each draw takes ~0.2 s and every model's test asks for all)."""
    rng = np.random.default_rng(seed)
    out: dict[str, list] = {m: [] for m in MODELS}
    for _ in range(3000):
        d = sample_camera(rng, long_side=long_side, aimed=bool(rng.random() < 0.5))
        if len(out[d.camera.model_name]) < n_each:
            out[d.camera.model_name].append(d.camera)
        if all(len(v) == n_each for v in out.values()):
            break
    return {m: tuple(v) for m, v in out.items()}
