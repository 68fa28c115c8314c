"""``lenscope preview DATA --png OUT``: a contact sheet of sampled tuples (views, depth, masks, covisibility).

Scenes with labels (the shard's ``label_modalities``) get one more row per label: normals as RGB
(``(n + 1) / 2`` of the camera-frame normal), semantic classes and instance ids in a fixed palette
(0 black), albedo as display sRGB.

DATA is anything a training config's ``shards`` entry may be: a shard, a dataset folder, a manifest,
a glob or a URL of any of these (:func:`lenscope.shards.dataset.resolve`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lenscope.cli_checks import in_range, output_file, terse_errors

#: label rows of the sheet, in order
LABEL_ROWS = ("normal", "semantic", "instance", "albedo")


def palette(ids: np.ndarray) -> np.ndarray:
    """A fixed colour (h, w, 3) float in [0, 1] for each id (h, w): 0 black, others from a hash of
    the id (the same id the same colour in every view and run)."""
    i = np.asarray(ids, dtype=np.uint32)
    h = (i * np.uint32(2654435761)) >> np.uint32(8)
    rgb = np.stack([(h >> np.uint32(s)) & np.uint32(255) for s in (0, 8, 16)], -1).astype(np.float32)
    rgb = 0.25 + 0.75 * rgb / 255.0
    return np.where((i == 0)[..., None], 0.0, rgb)


def label_image(name: str, x: np.ndarray) -> np.ndarray:
    """A view's label as an (h, w, 3) image in [0, 1] (normals (h, w, 3), ids (h, w), albedo (3, h, w))."""
    from lenscope.colour import srgb_oetf

    if name == "normal":
        n = np.asarray(x, dtype=np.float32)
        return np.where(np.any(n != 0, -1)[..., None], (n + 1.0) / 2.0, 0.0).clip(0, 1)
    if name == "albedo":
        return np.clip(srgb_oetf(np.asarray(x, dtype=np.float32).transpose(1, 2, 0)), 0, 1)
    return palette(x)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    terse_errors(parser)
    parser.add_argument("shard", metavar="DATA", help="shard, dataset folder, manifest, glob or URL")
    parser.add_argument("--png", type=Path, required=True, help="output PNG")
    parser.add_argument("--tuples", type=int, default=4, help="number of tuples")
    parser.add_argument("--k", type=int, default=4, help="views per tuple (2-8)")
    parser.add_argument("--seed", type=int, default=0, help="sampling seed")
    parser.add_argument("--long-side", type=int, default=224, help="long side of the native views (px)")
    parser.add_argument("--scene", default=None, help="scene key (default: every scene in turn)")


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from lenscope.atomic import write_figure
    from lenscope.errors import UserError
    from lenscope.shards.dataset import resolve
    from lenscope.train.engine.rng import counter_rng
    from lenscope.train.engine.tuples import TupleConfig, make_tuple

    in_range("--k", args.k, 2, 8)
    in_range("--tuples", args.tuples, 1, 64)
    in_range("--seed", args.seed, 0)
    in_range("--long-side", args.long_side, 28, 4096)
    output_file(args.png)
    data = resolve(args.shard)
    scenes = [(data.readers[i], key) for i, key in data.scenes]
    if args.scene is not None:
        scenes = [(r, key) for r, key in scenes if key == args.scene]
        if not scenes:
            keys = [key for _, key in data.scenes]
            raise UserError(f"--scene: {args.scene!r} is not in {args.shard} (scenes: {', '.join(keys[:5])})")
    rows = []
    for t in range(args.tuples):
        reader, scene = scenes[t % len(scenes)]
        have = getattr(reader, "label_modalities", None)
        cfg = TupleConfig(long_side=args.long_side, labels=tuple(have(scene)) if have is not None else ())
        rng = counter_rng(data.fingerprint, args.seed, 0, "preview", t)
        views, rec = make_tuple(reader, scene, rng, cfg, K=args.k, bucket=None)
        rows.append((views, rec))
    fig = contact_sheet(rows, args.k)
    write_figure(fig, args.png, dpi=90)
    print(f"wrote {args.png} ({len(rows)} tuples of {args.k} views)")
    return 0


def contact_sheet(rows: list, K: int):
    """The matplotlib figure of ``rows`` (``(views, record)`` of ``make_tuple``, native size): per
    tuple the views, depth and mask rows, then a row per label the views carry."""
    import matplotlib.pyplot as plt

    from lenscope.train.engine.tuples import IMAGENET_MEAN, IMAGENET_STD

    kinds = [["view", "depth", "mask", *(n for n in LABEL_ROWS if n in views[0])] for views, _ in rows]
    starts = np.cumsum([0] + [len(k) for k in kinds])
    n_rows = int(starts[-1])
    fig, ax = plt.subplots(n_rows, K + 1, figsize=(2.3 * (K + 1), 1.9 * n_rows), squeeze=False)
    for r, (views, rec) in enumerate(rows):
        r0 = int(starts[r])
        for i, v in enumerate(views):
            img = np.clip(v["img"].transpose(1, 2, 0) * IMAGENET_STD + IMAGENET_MEAN, 0, 1)
            vr = rec["views"][i]
            ax[r0, i].imshow(img)
            ax[r0, i].set_title(f"{vr['model']} {vr['fov_deg']:.0f}deg" + (f" r{vr['repair_steps']}" if vr["repair_steps"] else ""), fontsize=7)
            d = np.where(v["mask"], v["depth"], np.nan)
            ax[r0 + 1, i].imshow(d, cmap="turbo")
            ax[r0 + 2, i].imshow(v["mask"], cmap="gray", vmin=0, vmax=1)
            for j, name in enumerate(kinds[r][3:]):
                ax[r0 + 3 + j, i].imshow(label_image(name, v[name]))
        c = np.asarray(rec["covisibility"])
        ax[r0, K].imshow(c, vmin=0, vmax=1, cmap="viridis")
        ax[r0, K].set_title(f"{rec['mode']}{' fallback' if rec['fallback'] else ''}\n{rec['scene']} {rec['poses']}", fontsize=7)
        for k, name in enumerate(kinds[r]):
            for a in ax[r0 + k]:
                a.set_xticks([])
                a.set_yticks([])
            if k:
                ax[r0 + k, K].axis("off")
                ax[r0 + k, 0].set_ylabel(name, fontsize=7)
    return fig
