"""Contact sheet of a library's furniture: every CC0 model ray-cast from the front-left, slightly
above (perspective), Lambert-shaded in its materials' colours, labelled with its name, creator and
catalog size. Transparent materials are blended over what lies behind them. Pure numpy + trimesh ray
casts (Embree when installed) + matplotlib; no Blender.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .library import AssetLibrary, AssetMesh

_LIGHT = np.array([0.3, 0.6, 0.75])
_GLASS_ALPHA = 0.35


def render_mesh(mesh: AssetMesh, size: int = 160) -> np.ndarray:
    """(size, size, 3) float image in [0, 1] of one converted model on white."""
    import trimesh

    from lenscope.generator.furniture.gallery import gallery_rays

    vertices = mesh.vertices.astype(np.float64)
    faces = mesh.faces
    group = mesh.face_group
    colours = np.array([g.colour for g in mesh.groups], dtype=np.float64).reshape(-1, 3)
    glass = np.array([g.transparent for g in mesh.groups], dtype=bool)[group]
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    origins, dirs = gallery_rays(lo, hi, size, half_fov_deg=18.0)
    light = _LIGHT / np.linalg.norm(_LIGHT)

    def cast(keep: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per ray: hit flag, distance, shaded colour, against the faces where ``keep``."""
        hit = np.zeros(len(dirs), dtype=bool)
        dist = np.full(len(dirs), np.inf)
        col = np.ones((len(dirs), 3))
        if not keep.any():
            return hit, dist, col
        tm = trimesh.Trimesh(vertices, faces[keep], process=False)
        idx = np.flatnonzero(keep)
        tri, ray, loc = tm.ray.intersects_id(origins, dirs, multiple_hits=False, return_locations=True)
        if len(tri):
            n = tm.face_normals[tri]
            shade = 0.3 + 0.7 * np.abs(n @ light)
            hit[ray] = True
            dist[ray] = np.linalg.norm(loc - origins[ray], axis=1)
            col[ray] = np.clip(colours[group[idx[tri]]] * shade[:, None] * 0.9 + 0.08, 0, 1)
        return hit, dist, col

    _, dist, img = cast(~glass)
    g_hit, g_dist, g_col = cast(glass)
    front = g_hit & (g_dist < dist)
    img[front] = (1 - _GLASS_ALPHA) * img[front] + _GLASS_ALPHA * g_col[front]
    return img.reshape(size, size, 3)


def render_gallery(library: AssetLibrary, out_png: str | os.PathLike, size: int = 160, cols: int = 12,
                   category: str | None = None, show: bool = True) -> Path:
    """Write the contact sheet of ``library``'s furniture (optionally one ``category``) to ``out_png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from tqdm import tqdm

    from lenscope.atomic import write_figure

    entries = library.furniture(category)
    rows = max(1, (len(entries) + cols - 1) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(cols * 1.7, rows * 2.05), dpi=100, squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, e in tqdm(list(zip(axes.ravel(), entries)), desc="assets: gallery", unit="model",
                     disable=not show):
        ax.imshow(render_mesh(library.load_mesh(e.id), size), interpolation="bilinear")
        w, d, h = e.size_m or (0.0, 0.0, 0.0)
        ax.set_title(f"{_short(e.name, 24)}\nby {_short(e.creator, 22)}\n{w:.2f} x {d:.2f} x {h:.2f} m", fontsize=6)
    return write_figure(fig, out_png)


def _short(s: str, n: int) -> str:
    return s if len(s) <= n else s[:n - 1] + "\u2026"
