"""``lenscope preview DATA --png OUT``: a contact sheet of sampled tuples (views, depth, masks, covisibility).

DATA is anything a training config's ``shards`` entry may be: a shard, a dataset folder, a manifest,
a glob or a URL of any of these (:func:`lenscope.shards.dataset.resolve`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lenscope.cli_checks import in_range, output_file, terse_errors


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
    import matplotlib.pyplot as plt
    import numpy as np

    from lenscope.atomic import write_figure
    from lenscope.errors import UserError
    from lenscope.shards.dataset import resolve
    from lenscope.train.engine.rng import counter_rng
    from lenscope.train.engine.tuples import IMAGENET_MEAN, IMAGENET_STD, TupleConfig, make_tuple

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
    cfg = TupleConfig(long_side=args.long_side)
    rows = []
    for t in range(args.tuples):
        reader, scene = scenes[t % len(scenes)]
        rng = counter_rng(data.fingerprint, args.seed, 0, "preview", t)
        views, rec = make_tuple(reader, scene, rng, cfg, K=args.k, bucket=None)
        rows.append((views, rec))
    K = args.k
    fig, ax = plt.subplots(3 * len(rows), K + 1, figsize=(2.3 * (K + 1), 1.9 * 3 * len(rows)), squeeze=False)
    for r, (views, rec) in enumerate(rows):
        for i, v in enumerate(views):
            img = np.clip(v["img"].transpose(1, 2, 0) * IMAGENET_STD + IMAGENET_MEAN, 0, 1)
            vr = rec["views"][i]
            ax[3 * r, i].imshow(img)
            ax[3 * r, i].set_title(f"{vr['model']} {vr['fov_deg']:.0f}deg" + (f" r{vr['repair_steps']}" if vr["repair_steps"] else ""), fontsize=7)
            d = np.where(v["mask"], v["depth"], np.nan)
            ax[3 * r + 1, i].imshow(d, cmap="turbo")
            ax[3 * r + 2, i].imshow(v["mask"], cmap="gray", vmin=0, vmax=1)
        c = np.asarray(rec["covisibility"])
        ax[3 * r, K].imshow(c, vmin=0, vmax=1, cmap="viridis")
        ax[3 * r, K].set_title(f"{rec['mode']}{' fallback' if rec['fallback'] else ''}\n{rec['scene']} {rec['poses']}", fontsize=7)
        for k in range(3):
            for a in ax[3 * r + k]:
                a.set_xticks([])
                a.set_yticks([])
        ax[3 * r + 1, K].axis("off")
        ax[3 * r + 2, K].axis("off")
        ax[3 * r + 1, 0].set_ylabel("depth", fontsize=7)
        ax[3 * r + 2, 0].set_ylabel("mask", fontsize=7)
    write_figure(fig, args.png, dpi=90)
    print(f"wrote {args.png} ({len(rows)} tuples of {K} views)")
    return 0
