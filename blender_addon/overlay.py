"""Viewport overlay of the covisibility graph: a line between two poses with c >= 0.40, width by value."""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

from lenscope import scene_folder as sf

THRESHOLD = 0.40
POSES_COLLECTION = "Lenscope Poses"
_handle = None
_cache: dict[str, tuple[float, np.ndarray]] = {}


def covisibility_segments(positions: np.ndarray, cov: np.ndarray, threshold: float = THRESHOLD
                          ) -> list[tuple[tuple[float, float, float], tuple[float, float, float], float]]:
    """Segments ``(p_k, p_l, width_px)`` for each pose pair k < l with ``cov[k, l] >= threshold``.

    ``positions`` (K, 3) world metres, ``cov`` (K, K) in [0, 1]; widths grow from 1 px at the threshold
    to 6 px at c = 1.
    """
    positions = np.asarray(positions, dtype=np.float64)
    cov = np.asarray(cov, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError(f"positions: expected (K, 3), got {positions.shape}")
    if cov.shape != (len(positions), len(positions)):
        raise ValueError(f"cov: expected ({len(positions)}, {len(positions)}), got {cov.shape}")
    out = []
    for k, l in zip(*np.nonzero(np.triu(cov >= threshold, 1))):
        width = 1.0 + 5.0 * (cov[k, l] - threshold) / max(1.0 - threshold, 1e-9)
        out.append((tuple(positions[k]), tuple(positions[l]), float(width)))
    return out


def _covisibility(scene_dir: str) -> np.ndarray | None:
    path = Path(bpy.path.abspath(scene_dir)) / sf.COVISIBILITY
    if not path.is_file():
        return None
    mtime = path.stat().st_mtime
    hit = _cache.get(str(path))
    if hit is None or hit[0] != mtime:
        _cache[str(path)] = (mtime, np.load(path))
    return _cache[str(path)][1]


def _draw() -> None:
    import gpu
    from gpu_extras.batch import batch_for_shader

    context = bpy.context
    settings = getattr(context.scene, "lenscope", None)
    coll = bpy.data.collections.get(POSES_COLLECTION)
    if settings is None or not settings.show_covisibility or coll is None or not settings.scene_dir:
        return
    cov = _covisibility(settings.scene_dir)
    empties = sorted((o for o in coll.objects if "lenscope_pose" in o), key=lambda o: o["lenscope_pose"])
    if cov is None or len(empties) != len(cov):
        return
    positions = np.array([o.matrix_world.translation[:] for o in empties])
    shader = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")
    shader.uniform_float("viewportSize", gpu.state.viewport_get()[2:])
    shader.uniform_float("color", (1.0, 0.55, 0.1, 0.9))
    gpu.state.blend_set("ALPHA")
    by_width: dict[float, list] = {}
    for p, q, width in covisibility_segments(positions, cov):  # one batch per half-pixel of width
        by_width.setdefault(round(width * 2.0) / 2.0, []).extend((p, q))
    for width, points in sorted(by_width.items()):
        shader.uniform_float("lineWidth", width)
        batch_for_shader(shader, "LINES", {"pos": points}).draw(shader)
    gpu.state.blend_set("NONE")


def enable() -> None:
    """Install the draw handler (no-op in background mode, where nothing is drawn)."""
    global _handle
    if _handle is None and not bpy.app.background:
        _handle = bpy.types.SpaceView3D.draw_handler_add(_draw, (), "WINDOW", "POST_VIEW")


def disable() -> None:
    """Remove the draw handler."""
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
    _cache.clear()


CLASSES: list = []
