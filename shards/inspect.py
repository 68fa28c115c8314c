"""A human look at a shard: a summary table (rich) and a contact sheet PNG (matplotlib); semantic and
instance labels, when the scene has them, in the fixed palette of :func:`label_colours`."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lenscope.colour import to_display_srgb
from lenscope.shards.reader import ShardReader

#: pose-graph edges drawn on the contact sheet (the paper's walk threshold)
GRAPH_THRESHOLD = 0.40


def label_colours(labels: np.ndarray) -> np.ndarray:
    """A fixed palette for class or instance ids: ``(H, W) uint16`` -> ``(H, W, 3) uint8`` sRGB, id 0
    black, every other id its own colour (hue steps of the golden ratio, three levels of saturation and
    value), the same in every sheet."""
    ids = np.arange(1 << 16, dtype=np.float64)
    hue = (ids * 0.6180339887) % 1.0
    sat = 0.55 + 0.2 * (ids % 3)
    val = 0.95 - 0.2 * ((ids // 3) % 2)
    k = (hue[:, None] * 6 + np.array([5.0, 3.0, 1.0])) % 6  # HSV to RGB, vectorised
    rgb = val[:, None] * (1 - sat[:, None] * np.clip(np.minimum(k, 4 - k), 0, 1))
    palette = np.round(rgb * 255).astype(np.uint8)
    palette[0] = 0
    return palette[labels]


def summary(reader: ShardReader) -> list[dict]:
    """One row per scene: generation, poses, direct views, resolution, bytes per modality, covisibility
    statistics."""
    rows = []
    for scene in reader.scenes():
        meta = reader.metadata(scene)
        cov = reader.covisibility(scene)
        by_kind: dict[str, int] = {}
        for e in reader.members(scene):
            by_kind[e["kind"]] = by_kind.get(e["kind"], 0) + e["length"]
        off = cov[~np.eye(len(cov), dtype=bool)]
        rows.append({
            "scene": scene, "seed": meta.get("seed"), "generation": int(meta.get("generation", 2)),
            "poses": len(meta["poses"]), "views": len(meta.get("views", [])),
            "size": f"{meta['width']}x{meta['height']}", "rays": "analytic" if meta["rays"]["analytic"] else "stored",
            "labels": list(reader.label_modalities(scene)),
            "bytes": by_kind, "cov_mean": float(off.mean()) if off.size else 1.0,
            "edges": int((off >= GRAPH_THRESHOLD).sum() // 2),
        })
    return rows


def print_summary(reader: ShardReader, console=None) -> list[dict]:
    """Print the summary table of a shard; returns its rows."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    rows = summary(reader)
    t = Table(title=f"{reader.name}  ({reader.size / 1e6:.2f} MB, format v{reader.index['version']})")
    labelled = any(r["labels"] for r in rows)  # the labels column only where there are labels
    for col in ("scene", "seed", "gen", "poses/views", "size", "rays", "MB rgb/depth/mask",
                *(["labels MB"] if labelled else []), "c mean", f"edges c>={GRAPH_THRESHOLD}"):
        t.add_column(col)
    for r in rows:
        b = r["bytes"]
        mb = "/".join(f"{b.get(k, 0) / 1e6:.2f}" for k in ("rgb", "depth", "mask"))
        # initials of the labels (n normal, s semantic, i instance, a albedo) and their megabytes
        labels = f"{''.join(k[0] for k in r['labels'])} {sum(b.get(k, 0) for k in r['labels']) / 1e6:.2f}" \
            if r["labels"] else "-"
        t.add_row(r["scene"], str(r["seed"]), str(r["generation"]), f"{r['poses']}/{r['views']}", r["size"],
                  r["rays"], mb, *([labels] if labelled else []), f"{r['cov_mean']:.2f}", str(r["edges"]))
    console.print(t)
    return rows


def contact_sheet(reader: ShardReader, scene: str, png: str | os.PathLike, max_poses: int = 4) -> Path:
    """Write a contact sheet of ``scene``: RGB, depth and mask (and semantic and instance labels when the
    scene has them, :func:`label_colours`) of up to ``max_poses`` poses, the covisibility heat map and
    the pose graph (c >= 0.40) over the floor plan."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lenscope.atomic import write_figure

    meta = reader.metadata(scene)
    k_count = len(meta["poses"])
    poses = list(range(min(k_count, max_poses)))
    level = 1 if meta["width"] >= 512 else 0
    labels = [k for k in ("semantic", "instance") if k in reader.label_modalities(scene)]
    views = reader.read(scene, poses, ("rgb", "depth", "mask", *labels), level=level)
    cov = reader.covisibility(scene)
    c2w = reader.poses(scene)
    n = len(poses)
    n_rows = 3 + len(labels)
    fig = plt.figure(figsize=(4 * n + 8, 7 * n_rows / 3), dpi=100)
    grid = fig.add_gridspec(n_rows, n + 2)
    for j, p in enumerate(poses):
        d = views["depth"][j]
        vmax = float(np.percentile(d[views["mask"][j]], 99)) if views["mask"][j].any() else 1.0
        for row, (img, kw, title) in enumerate([
            (to_display_srgb(views["rgb"][j]), {}, f"pose {p} rgb"),
            (np.ma.masked_where(~views["mask"][j], d), {"cmap": "turbo", "vmin": 0, "vmax": vmax}, "depth (m)"),
            (views["mask"][j], {"cmap": "gray", "vmin": 0, "vmax": 1}, "mask"),
            *[(label_colours(views[k][j]), {"interpolation": "nearest"}, f"{k} ids") for k in labels],
        ]):
            ax = fig.add_subplot(grid[row, j])
            im = ax.imshow(img, **kw)
            ax.set_title(title, fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 1:
                fig.colorbar(im, ax=ax, fraction=0.03)
    ax = fig.add_subplot(grid[:, n])
    im = ax.imshow(cov, cmap="viridis", vmin=0, vmax=1)
    ax.set_title("offline covisibility c_kl")
    ax.set_xlabel("pose l")
    ax.set_ylabel("pose k")
    fig.colorbar(im, ax=ax, fraction=0.046)
    ax = fig.add_subplot(grid[:, n + 1])
    plan = reader.floorplan(scene)
    if plan is not None and len(plan):
        from matplotlib.collections import LineCollection

        ax.add_collection(LineCollection(plan, colors="0.3", linewidths=0.8))
    else:
        for room in (meta.get("spec") or {}).get("rooms", []):
            x0, y0, x1, y1 = room["rect"]
            poly = room.get("polygon") or [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]  # older specs: the rect
            ax.plot([p[0] for p in poly] + [poly[0][0]], [p[1] for p in poly] + [poly[0][1]], color="0.3", lw=0.8)
    xy = c2w[:, :2, 3]
    for k in range(k_count):
        for m in range(k + 1, k_count):
            if cov[k, m] >= GRAPH_THRESHOLD:
                ax.plot(xy[[k, m], 0], xy[[k, m], 1], color=plt.cm.viridis(float(cov[k, m])), lw=0.5 + 2 * float(cov[k, m]))
    ax.scatter(xy[:, 0], xy[:, 1], s=18, color="crimson", zorder=3)
    for k in range(k_count):
        ax.annotate(str(k), xy[k], fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.set_aspect("equal")
    ax.autoscale()
    ax.set_title(f"pose graph c >= {GRAPH_THRESHOLD:.2f} over the floor plan")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.suptitle(f"{reader.name} / {scene}: {k_count} poses, {meta['width']}x{meta['height']}, seed {meta.get('seed')}")
    return write_figure(fig, png)


def inspect_shard(path: str | os.PathLike, png: str | os.PathLike | None = None, scene: str | None = None,
                  console=None) -> list[dict]:
    """Print the shard's summary table and, with ``png``, write the contact sheet of ``scene`` (default:
    the first scene). Returns the summary rows."""
    from lenscope.errors import UserError

    reader = ShardReader(path)
    scenes = reader.scenes()
    if png is not None:
        if not scenes:
            raise UserError(f"{reader.url}: the shard holds no scene")
        if scene is None:
            scene = scenes[0]
        elif scene not in scenes:
            raise UserError(f"--scene: {scene!r} is not in {reader.name} (has {', '.join(scenes)})")
    rows = print_summary(reader, console)
    if png is not None:
        contact_sheet(reader, scene, png)
    return rows


