"""Compile the tuple engine's numba passes before the first batch (``lenscope train``, ``make setup``).

numba compiles each pass on its first call and keeps it in its cache (``cache=True``: once per
machine and source version); compiling them all takes about a minute on two cores. :func:`warm_up`
makes those first calls on a small synthetic panorama in the calling process, so that the DataLoader
workers started afterwards load every pass from the cache instead of each compiling the same code,
and the wait happens once, announced, instead of inside the first batch.

``python -m lenscope.train.engine.warmup`` does it from the command line (``make setup`` runs it).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from lenscope.camera_models import Equirectangular
from lenscope.camera_models.manifold import sample_camera
from lenscope.camera_models.rotations import axis_angle
from lenscope.train.engine import _kernels
from lenscope.train.engine.covis_online import covisibility_matrix
from lenscope.train.engine.resample import Panorama, prepare_panorama, resample
from lenscope.train.engine.tuples import (
    TupleConfig,
    check_view,
    finalise_view,
    relative_pose,
    tuple_scale,
    view_pose,
)

#: the room of the synthetic panorama: an axis-aligned box (metres), the camera at the origin
_ROOM = (np.array([-3.0, -2.0, -1.5]), np.array([4.0, 2.5, 1.2]))
#: what a caller says before :func:`warm_up` (which may take a minute)
ANNOUNCE = "tuple engine: preparing its numba passes (compiled once per machine, about a minute on two cores; then cached)"
#: draws of the manifold at most, while looking for a camera of every model it draws
_MAX_DRAWS = 2000


@dataclass(frozen=True)
class WarmUp:
    """What :func:`warm_up` did."""

    seconds: float  #: wall time, seconds
    compiled: int  #: passes compiled in this call (numba's cache did not hold them)
    loaded: int  #: passes loaded from numba's cache
    models: tuple[str, ...]  #: the camera models whose views were rendered

    def summary(self) -> str:
        """One line for a log."""
        how = (f"{self.compiled} compiled and kept in numba's cache for later runs" if self.compiled else "")
        how += (", " if how and self.loaded else "") + (f"{self.loaded} loaded from numba's cache" if self.loaded else "")
        return f"tuple engine: compiled passes ready in {self.seconds:.1f} s ({how or 'already in this process'})"


def _modules() -> list[ModuleType]:
    """Every module with compiled passes: the camera models' kernels and the engine's."""
    from lenscope.camera_models import compiled
    from lenscope.train.engine import (
        bucket_kernels,
        ca_kernels,
        covis_kernels,
        optics_kernels,
        projection,
        weights_kernels,
    )
    from lenscope.train.engine.resample import exact_map, lattice_pass, panorama_lookups, view_pass

    return [compiled, optics_kernels, ca_kernels, weights_kernels, covis_kernels, bucket_kernels, projection,
            exact_map, lattice_pass, panorama_lookups, view_pass]


def compiled_passes() -> dict[str, object]:
    """The engine's numba dispatchers by qualified name (``module.function``, each under the module that
    defines it), without the helpers that are always inlined into them (those have no compiled code
    of their own)."""
    from numba.core.dispatcher import Dispatcher

    out = {}
    for mod in _modules():
        for name, obj in sorted(vars(mod).items()):
            if (isinstance(obj, Dispatcher) and obj.targetoptions.get("inline") != "always"
                    and obj.py_func.__module__ == mod.__name__):
                out[f"{mod.__name__}.{name}"] = obj
    return out


def box_room_panoramas(width: int = 256) -> tuple[Panorama, Panorama]:
    """A synthetic panorama of :data:`_ROOM` seen from the origin, ``width`` x ``width / 2`` (RGB,
    radial depth in metres and a mask with a masked window), and its depth at a quarter of the width:
    ``(full, low)`` prepared as the shard stream prepares its levels."""
    rays, _ = Equirectangular(width=width, height=width // 2).ray_grid()
    with np.errstate(divide="ignore"):
        t = np.where(rays > 0, _ROOM[1] / rays, _ROOM[0] / rays)
    depth = np.min(np.where(np.isfinite(t) & (t > 0), t, np.inf), axis=-1).astype(np.float32)
    mask = ~((rays[..., 2] > 0.9) & (np.abs(rays[..., 0]) < 0.2))  # a window ahead: no ground truth
    rgb = (0.5 + 0.4 * rays * np.cos(3.0 * depth)[..., None]).astype(np.float32)
    low_depth = depth[2::4, 2::4]
    return prepare_panorama(rgb, depth, mask), prepare_panorama(None, low_depth, mask[2::4, 2::4])


def warm_up(config: TupleConfig = TupleConfig(), seed: int = 0) -> WarmUp | None:
    """Call every compiled pass of the tuple engine once, as :func:`~lenscope.train.engine.tuples.make_tuple`
    calls them: a check render, a final render and its finishing (optics, bucket, weights) of a view
    of every camera model the manifold of ``config`` draws, Eq. 1 between views of two poses and the
    tuple's scale. Random draws come from ``seed``; the results are discarded. None without numba."""
    if not _kernels.AVAILABLE:
        return None
    passes = compiled_passes()
    before = {name: (sum(d.stats.cache_hits.values()), sum(d.stats.cache_misses.values()))
              for name, d in passes.items()}
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    full, low = box_room_panoramas()
    wanted = {m for m, w in config.manifold.weights.items() if w > 0}
    done: list[str] = []
    checks, views, rel = [], [], []
    for n in range(_MAX_DRAWS):
        draw = sample_camera(rng, aimed=bool(n % 2), long_side=config.long_side, config=config.manifold)
        model = draw.camera.model_name
        if model in done:
            continue
        done.append(model)
        R = axis_angle(rng.normal(size=3), float(rng.uniform(0.0, 0.5)))
        pose = np.eye(4)
        pose[:3, 3] = (0.0, 0.3 * len(checks), 0.0)
        checks.append(check_view(low, draw, R, pose, config))
        native = resample(full, draw.camera, R, supersample=config.supersample, step=config.step, with_rays=True)
        native["camera"] = draw.camera
        v = finalise_view(native, (56, 112), rng, config)
        rel.append(relative_pose(np.eye(3), np.zeros(3), R, pose[:3, 3]))
        v.update(view_pose(*rel[-1]))
        views.append(v)
        if wanted <= set(done):
            break
    covisibility_matrix(checks)
    tuple_scale(views, rel)
    compiled = loaded = 0
    for name, d in passes.items():
        hits, misses = sum(d.stats.cache_hits.values()), sum(d.stats.cache_misses.values())
        loaded += hits - before[name][0]
        compiled += misses - before[name][1]
    return WarmUp(time.perf_counter() - t0, compiled, loaded, tuple(done))


def main() -> int:
    """``python -m lenscope.train.engine.warmup``: compile (or load) the passes and say so."""
    print(ANNOUNCE, flush=True)
    res = warm_up()
    print("tuple engine: numba is not installed; the numpy passes need no compiling" if res is None
          else res.summary())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
