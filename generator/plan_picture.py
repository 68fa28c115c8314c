"""plan.png: a labelled top-down floor plan of a scene (matplotlib, Agg backend).

World XY in metres, +X right, +Y up. Rooms are labelled with their type and floor area, walls drawn
with their thickness, doors with their leaf and swing arc, windows as double lines, furniture as
oriented footprints labelled by category; optional camera poses as dots with their view direction.
"""

from __future__ import annotations

import io
import math
import os
from typing import TYPE_CHECKING

import numpy as np

from lenscope.atomic import write_bytes, write_figure

from .records import SceneObject
from .vocabulary import DENSITIES

if TYPE_CHECKING:
    from .spec import SceneSpec

ROOM_COLOURS = {"living_room": "#f3e6c8", "kitchen": "#d8ecd2", "bedroom": "#dfe3f5", "bathroom": "#d4eef2",
                "office": "#efe0ec", "corridor": "#ececec", "meeting_room": "#f5dcd0"}


def _footprint_corners(ob: SceneObject, size) -> np.ndarray:
    """World XY corners (4, 2) of an object's oriented footprint box of ``size`` (sx, sy) metres."""
    sx, sy = size[0], size[1]
    th = math.radians(ob.yaw_deg)
    c, s = math.cos(th), math.sin(th)
    loc = np.array([[-sx / 2, -sy / 2], [sx / 2, -sy / 2], [sx / 2, sy / 2], [-sx / 2, sy / 2]])
    R = np.array([[c, -s], [s, c]])
    return loc @ R.T + np.asarray(ob.position[:2])


def draw_plan(spec: SceneSpec, ax=None, poses: np.ndarray | None = None, *, registry: dict | None = None,
              labels: bool = True):
    """Draw the floor plan of ``spec`` on ``ax`` (a new figure if None).

    ``poses``: optional (N, 4, 4) camera-to-world matrices (OpenCV camera axes), drawn as dots with an
    arrow along the camera's +z. Returns the axes.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Arc, Polygon, Rectangle

    plan = spec.plan()
    objects = spec.objects
    if registry is None:
        from .furniture import REGISTRY as registry  # noqa: N811
    if ax is None:
        fp = plan.building.footprint
        w, h = fp[2] - fp[0], fp[3] - fp[1]
        scale = 9.0 / max(w, h)
        _fig, ax = plt.subplots(figsize=(max(4.0, w * scale + 1.0), max(4.0, h * scale + 1.0)), dpi=110)
    t = plan.building.wall_thickness
    fp = plan.building.footprint
    # walls: the footprint grown by half a wall, rooms cut out of it
    ax.add_patch(Rectangle((fp[0] - t / 2, fp[1] - t / 2), fp[2] - fp[0] + t, fp[3] - fp[1] + t,
                           facecolor="#444444", edgecolor="none", zorder=0))
    for r in plan.rooms:
        x0, y0, x1, y1 = r.rect
        ax.add_patch(Polygon(np.asarray(r.polygon), closed=True, facecolor=ROOM_COLOURS.get(r.type, "white"),
                             edgecolor="none", zorder=1))
        for st in r.structures:
            bx0, by0, _z0, bx1, by1, _z1 = st["box"]
            ax.add_patch(Rectangle((bx0, by0), bx1 - bx0, by1 - by0, facecolor="#666666" if st["kind"] == "column"
                                   else "none", edgecolor="#666666", hatch=None if st["kind"] == "column" else "//",
                                   lw=0.6, zorder=2))
        if labels:
            lx, ly = (x0 + x1) / 2, y1 - 0.25
            if not r.is_rectangle:  # a point inside the L / U, near its top
                top = max((p for p in r.polygon), key=lambda p: (p[1], -p[0]))
                nxt = r.polygon[(r.polygon.index(top) + 1) % len(r.polygon)]
                lx, ly = (top[0] + nxt[0]) / 2, top[1] - 0.25
            ax.text(lx, ly, f"{r.type.replace('_', ' ')} {r.id}\n{r.area:.1f} m²",
                    ha="center", va="top", fontsize=7, weight="bold", zorder=6)
    for o in plan.openings:
        a0, a1, c = o.lo, o.hi, o.coord
        def P(along, across):
            return (across, along) if o.axis == "x" else (along, across)
        if o.kind == "window":
            for off in (-t / 4, t / 4):
                xs, ys = zip(P(a0, c + off), P(a1, c + off))
                ax.plot(xs, ys, color="#3b8fd9", lw=1.2, zorder=3)
            lo = P(a0, c - t / 2)
            hi = P(a1, c + t / 2)
            ax.add_patch(Rectangle((min(lo[0], hi[0]), min(lo[1], hi[1])), abs(hi[0] - lo[0]), abs(hi[1] - lo[1]),
                                   facecolor="#cfe8fb", edgecolor="none", zorder=2))
            continue
        lo, hi = P(a0, c - t / 2), P(a1, c + t / 2)
        ax.add_patch(Rectangle((min(lo[0], hi[0]), min(lo[1], hi[1])), abs(hi[0] - lo[0]), abs(hi[1] - lo[1]),
                               facecolor="white" if o.kind == "door" else "#f8f8f8", edgecolor="none", zorder=2))
        leaf = o.leaf
        if o.kind == "door" and leaf:
            s = leaf.swing
            across = c + s * t / 2
            hinge_a, sign_l = (a0, 1.0) if leaf.hinge == "start" else (a1, -1.0)
            w = a1 - a0
            th = math.radians(leaf.open_deg)
            tip = (hinge_a + sign_l * w * math.cos(th), across + s * w * math.sin(th))
            hx, hy = P(hinge_a, across)
            tx, ty = P(*tip)
            ax.plot([hx, tx], [hy, ty], color="#8a5a2b", lw=1.5, zorder=4)
            # swing arc from closed to open
            ang_closed = math.degrees(math.atan2(*(np.subtract(P(hinge_a + sign_l * w, across), (hx, hy))[::-1])))
            ang_open = math.degrees(math.atan2(ty - hy, tx - hx))
            a_lo, a_hi = sorted((ang_closed, ang_open))
            if a_hi - a_lo > 180:
                a_lo, a_hi = a_hi, a_lo + 360
            ax.add_patch(Arc((hx, hy), 2 * w, 2 * w, theta1=a_lo, theta2=a_hi, color="#8a5a2b", lw=0.6,
                             ls="--", zorder=4))
    for ob in objects:
        typ = registry.get(ob.category)
        if typ is None:
            continue
        from .meshes import furniture_size

        size = furniture_size(registry, ob.category, ob.params)
        corners = _footprint_corners(ob, size)
        on_top = ob.parent is not None
        hung = typ.placement in ("wall_hung", "ceiling")
        ax.add_patch(Polygon(corners, closed=True, facecolor="none" if hung else ("#ffffff" if on_top else "#b9a58a"),
                             edgecolor="#5b4a35", lw=0.5, ls=":" if hung else "-", alpha=0.9, zorder=5 if on_top else 4))
        if labels and not on_top:
            cx, cy = corners.mean(axis=0)
            ax.text(cx, cy, ob.category.replace("_", " "), fontsize=4.5, ha="center", va="center", zorder=7,
                    color="#2b2116")
    if poses is not None:
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
        for i, T in enumerate(poses):
            x, y = T[0, 3], T[1, 3]
            d = T[:3, 2]
            ax.plot([x], [y], "o", color="#d62728", ms=3, zorder=8)
            ax.arrow(x, y, 0.35 * d[0], 0.35 * d[1], head_width=0.08, color="#d62728", lw=0.6, zorder=8)
            ax.text(x + 0.08, y + 0.08, str(i), fontsize=5, color="#d62728", zorder=8)
    ax.set_aspect("equal")
    ax.set_xlim(fp[0] - 0.5, fp[2] + 0.5)
    ax.set_ylim(fp[1] - 0.5, fp[3] + 0.5)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"seed {spec.seed} · {spec.density} · {len(spec.rooms)} rooms · {len(spec.objects)} objects",
                 fontsize=9)
    return ax


def plan_png_bytes(spec: SceneSpec, poses: np.ndarray | None = None, *, registry: dict | None = None) -> bytes:
    """PNG bytes of the plan (no timestamp or software metadata)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    ax = draw_plan(spec, poses=poses, registry=registry)
    fig = ax.figure
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def save_plan(spec: SceneSpec, path: str | os.PathLike, poses: np.ndarray | None = None, *, registry: dict | None = None) -> None:
    """Write plan.png atomically."""
    write_bytes(path, plan_png_bytes(spec, poses, registry=registry))


def contact_sheet(path: str | os.PathLike, seeds=(0, 3), densities=DENSITIES) -> None:
    """A grid of plans (rows: seeds, columns: densities) written to ``path`` (docs/generator_plans.png)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from .config import SceneConfig
    from .spec import generate_spec

    fig, axs = plt.subplots(len(seeds), len(densities), figsize=(7 * len(densities), 6 * len(seeds)), dpi=80,
                            squeeze=False)
    for i, seed in enumerate(seeds):
        for j, density in enumerate(densities):
            draw_plan(generate_spec(seed, SceneConfig(density=density)), ax=axs[i][j])
    write_figure(fig, path, metadata={"Software": None})


if __name__ == "__main__":
    import sys

    contact_sheet(sys.argv[1] if len(sys.argv) > 1 else "docs/generator_plans.png")
