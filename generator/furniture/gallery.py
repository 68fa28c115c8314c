"""Contact sheet of the furniture library: every category at a few seeds, ray-cast and shaded.

``python -m lenscope.generator.furniture.gallery OUT.png [--seeds 3] [--size 160]`` writes a PNG grid
(rows: categories, columns: seeds). Pure numpy + trimesh ray casts (embree when installed) + matplotlib;
no Blender. Each view looks at the object's front (+Y) from the front-left, slightly above.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh

from .base import FurnitureType

# one grey level per material slot, so parts read apart in the picture
_SLOT_SHADES = np.linspace(0.45, 0.95, 7)


#: where the gallery cameras look from (towards the object's centre): front-left, slightly above
VIEW = np.array([-0.55, 1.0, 0.45])


def gallery_rays(lo: np.ndarray, hi: np.ndarray, size: int, half_fov_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Origins and unit directions (size * size, 3), row-major from the top-left pixel, of a square
    perspective camera looking at the box ``[lo, hi]`` from :data:`VIEW` at 3.2 times its half
    diagonal, Z up, half field of view ``half_fov_deg``."""
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo)) / 2 + 1e-6
    view = VIEW / np.linalg.norm(VIEW)
    eye = centre + view * radius * 3.2
    fwd = -view
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    half = np.tan(np.radians(half_fov_deg))
    u = (np.arange(size) + 0.5) / size * 2 - 1
    uu, vv = np.meshgrid(u, -u)
    dirs = fwd + half * (uu[..., None] * right + vv[..., None] * up)
    dirs = (dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)).reshape(-1, 3)
    return np.tile(eye, (len(dirs), 1)), dirs


def render_object(t: FurnitureType, params: dict, size: int = 160) -> np.ndarray:
    """(size, size, 3) float image in [0, 1] of one built object, lambert-shaded, emitters in yellow."""
    parts = t.build(params)
    mesh = trimesh.util.concatenate([p.mesh for p in parts])
    part_of_face = np.concatenate([np.full(len(p.mesh.faces), i) for i, p in enumerate(parts)])
    lo, hi = mesh.bounds
    origins, dirs = gallery_rays(lo, hi, size, half_fov_deg=20.0)
    tri, ray, _ = mesh.ray.intersects_id(origins, dirs, multiple_hits=False, return_locations=True)
    img = np.ones((size * size, 3))
    if len(tri):
        n = mesh.face_normals[tri]
        light = np.array([0.3, 0.6, 0.75])
        light /= np.linalg.norm(light)
        shade = 0.35 + 0.65 * np.abs(n @ light)
        slots = sorted({p.slot for p in parts})
        base = np.array([_SLOT_SHADES[slots.index(parts[k].slot) % len(_SLOT_SHADES)] for k in part_of_face[tri]])
        col = (shade * base)[:, None] * np.array([0.55, 0.62, 0.75])[None] + 0.15
        emit = np.array([parts[k].emitter for k in part_of_face[tri]])
        col[emit] = [1.0, 0.85, 0.3]
        img[ray] = np.clip(col, 0, 1)
    return img.reshape(size, size, 3)


def render_gallery(out_png: str | Path, seeds: int = 3, size: int = 160, names: list[str] | None = None) -> Path:
    """Write a grid PNG: one row per category (name and footprint as labels), one column per seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lenscope.atomic import write_figure

    from . import REGISTRY

    names = names or list(REGISTRY)
    cols = 6
    cells = [(n, s) for n in names for s in range(seeds)]
    rows = (len(cells) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(cols * 1.9, rows * 2.05), dpi=100)
    for ax in np.ravel(axes):
        ax.axis("off")
    for ax, (name, s) in zip(np.ravel(axes), cells):
        t = REGISTRY[name]
        p = t.sample_params(np.random.default_rng(s), room_type=t.rooms[s % len(t.rooms)])
        ax.imshow(render_object(t, p, size))
        fp = t.footprint(p)
        ax.set_title(f"{name} #{s}\n{fp[0]:.2f} x {fp[1]:.2f} x {fp[2]:.2f} m", fontsize=7)
    return write_figure(fig, out_png)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="PNG to write")
    ap.add_argument("--seeds", type=int, default=3, help="columns per category")
    ap.add_argument("--size", type=int, default=160, help="pixels per view")
    args = ap.parse_args(argv)
    render_gallery(args.out, seeds=args.seeds, size=args.size)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
