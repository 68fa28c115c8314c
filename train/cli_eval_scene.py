"""``lenscope eval-scene SCENE --checkpoint C --out DIR``: pose and pointmap metrics of a network on
mixed-camera tuples drawn from one held-out scene's renders, in one command.

SCENE is a scene folder that ``lenscope scene`` rendered (its shard is written into a temporary
folder first) or a shard file. The tuple engine draws ``--tuples`` tuples of ``--views`` views with
the camera families of ``--cameras`` (``panorama``: equirectangular; ``pinhole``: pinhole and
OpenCV; ``fisheye``: Fisheye624, EUCM and Mei; ``crop``: spherical crops; the manifold's own shares
within each family), each tuple's random draws from ``--seed`` and its number. Each tuple goes through
the network once (its views in the engine's display colours, panorama flags from the cameras); the
ground truth is the engine's exact depth, rays, mask and poses in view 0's frame. Writes into DIR::

    pred/<id>/, gt/<id>/        poses.json and pointmaps.npz (metres, view 0's frame; ``lenscope eval``'s schema)
    pred/poses.json, gt/poses.json   every tuple (``lenscope eval DIR/pred/poses.json DIR/gt/poses.json``
                                computes the same metrics)
    tuples.jsonl                the engine's record of every tuple (cameras, poses, covisibility)
    metrics.json                per tuple and pooled (RRA, RTA, mAA, AUC at 30 degrees, ATE; Acc, Comp, NC, scale)
    report.md, report.png       the table, and the first tuple's predicted points against the true ones
                                from above

MapAnything's public weights work through ``--preset`` (a state dict matched by name, as
``init_checkpoint`` loads it in training).
"""

from __future__ import annotations

import argparse
import io
import json
import tempfile
from pathlib import Path

import numpy as np

from lenscope import scene_folder as sf
from lenscope.camera_models.manifold import FAMILIES
from lenscope.cli_checks import checkpoint_file, in_range, loading, one_of, output_dir, terse_errors
from lenscope.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    terse_errors(parser)
    parser.add_argument("scene", help="a rendered scene folder (lenscope scene) or a shard file")
    parser.add_argument("--checkpoint", required=True, help="lenscope train checkpoint or a state dict (--preset)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--tuples", type=int, default=8, help="tuples to draw (default 8)")
    parser.add_argument("--views", type=int, default=4, help="views per tuple, 2-8 (default 4)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the tuples' draws and the metrics' subsampling")
    parser.add_argument("--cameras", default="panorama,pinhole,fisheye",
                        help=f"camera families to draw, comma-separated from {', '.join(FAMILIES)}")
    parser.add_argument("--bucket-scale", type=float, default=1.0, help="scale the 518 px buckets (CPU runs)")
    parser.add_argument("--preset", default=None, help="model preset for state dicts without a config")
    parser.add_argument("--device", default="cpu", help="cpu or cuda")


def camera_weights(cameras: str, base: dict[str, float]) -> dict[str, float]:
    """The manifold's model weights restricted to the families named in ``cameras`` (their own
    shares kept within each family); UserError naming ``--cameras`` for an unknown or empty list."""
    names = [c.strip() for c in cameras.split(",") if c.strip()]
    if not names:
        raise UserError("--cameras: name at least one camera family")
    for name in names:
        if name not in FAMILIES:
            raise UserError(f"--cameras: unknown family {name!r}, expected some of {', '.join(FAMILIES)}")
    keep = {m for name in names for m in FAMILIES[name]}
    return {m: (float(w) if m in keep else 0.0) for m, w in base.items()}


def open_scene(path: Path, work: Path):
    """(ShardReader, scene key) of a rendered scene folder (its shard written under ``work``) or of a
    shard file holding one scene; UserError naming the path when it holds no renders."""
    from lenscope.shards.reader import ShardReader
    from lenscope.shards.writer import write_shard

    if path.is_dir():
        if not (path / sf.POSES).is_file():
            raise UserError(f"{path}: not a scene folder (no {sf.POSES}); make it with `lenscope scene`")
        if not (path / sf.MANIFEST).is_file():
            raise UserError(f"{path}: the scene has no renders yet (no manifest.json); finish it with `lenscope scene`")
        shard = work / "scene.tar"
        write_shard([path], shard)
    elif path.is_file():
        shard = path
    else:
        raise UserError(f"{path}: no such scene folder or shard")
    reader = ShardReader(shard)
    scenes = reader.scenes()
    if len(scenes) != 1:
        raise UserError(f"{path}: expected one scene, the shard holds {len(scenes)}; evaluate one at a time")
    return reader, scenes[0]


def tuple_truth(views: list[dict]) -> dict:
    """Ground truth of one tuple from the engine's views: c2w (K, 4, 4) in view 0's frame (metres),
    world points (K, h, w, 3) float32 and their validity (the mask)."""
    c2w = np.tile(np.eye(4), (len(views), 1, 1))
    points, valid = [], []
    for i, v in enumerate(views):
        R, t = v["cam_R"].astype(np.float64), v["cam_t"].astype(np.float64)
        c2w[i, :3, :3], c2w[i, :3, 3] = R, t
        points.append(((v["rays"] * v["depth"][..., None]) @ R.T + t).astype(np.float32))
        valid.append(v["mask"].astype(bool))
    return {"c2w": c2w, "points": np.stack(points), "valid": np.stack(valid)}


def predict(model, batch, device: str) -> dict:
    """The network's metric prediction for a one-tuple Batch: c2w (K, 4, 4), points (K, h, w, 3)
    in view 0's frame (metres) and validity (mask probability above 0.5)."""
    import torch

    from lenscope.train.model import quat_to_rotmat

    dev = torch.device(device)
    b = batch.to(dev)
    with torch.no_grad(), torch.autocast(dev.type, dtype=torch.bfloat16, enabled=dev.type == "cuda"):
        out = model(b.img, b.aspect, b.is_pano)
    scale = out["scale"][0].float()
    k = b.img.shape[1]
    c2w = torch.eye(4, dtype=torch.float64).repeat(k, 1, 1)
    c2w[:, :3, :3] = quat_to_rotmat(out["quat"][0].float()).double().cpu()
    c2w[:, :3, 3] = (out["trans"][0].float() * scale).double().cpu()
    return {"c2w": c2w.numpy(), "points": out["metric_world_points"][0].float().cpu().numpy(),
            "valid": (torch.sigmoid(out["mask_logit"][0].float()) > 0.5).cpu().numpy()}


def report_png(pred: dict, gt: dict, title: str) -> bytes:
    """Predicted (blue) against true (grey) points of one tuple seen from above (x right, z up the
    page: view 0's ground plane), metres, as PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(0)

    def some(points: np.ndarray, valid: np.ndarray, n: int = 6000) -> np.ndarray:
        p = points[valid]
        return p[rng.choice(len(p), size=min(n, len(p)), replace=False)] if len(p) else p

    g, p = some(gt["points"], gt["valid"]), some(pred["points"], pred["valid"])
    fig, ax = plt.subplots(figsize=(5.5, 5.0))
    if len(g):
        ax.scatter(g[:, 0], g[:, 2], s=1, c="0.6", label="true")
    if len(p):
        ax.scatter(p[:, 0], p[:, 2], s=1, c="tab:blue", alpha=0.5, label="predicted")
    for c2w, colour in ((gt["c2w"], "k"), (pred["c2w"], "tab:red")):
        ax.plot(c2w[:, 0, 3], c2w[:, 2, 3], "^", c=colour, ms=6)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(title, fontsize=8)
    ax.legend(loc="upper right", markerscale=6, fontsize=7)
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def report_md(res: dict, args: argparse.Namespace, scene: str) -> str:
    """The metrics as a markdown table, with what was evaluated."""
    from lenscope.train.evaluation import POSE_KEYS
    from lenscope.train.metrics import POINTMAP_KEYS

    keys = POSE_KEYS + (list(POINTMAP_KEYS) if "NC" in res["pooled"] else [])
    lines = [f"# eval-scene: {scene}", "",
             f"Checkpoint `{args.checkpoint}`; {args.tuples} tuples of {args.views} views, cameras "
             f"{args.cameras}, seed {args.seed}. Pose metrics at 30 degrees; Acc and Comp in metres.", "",
             "| tuple | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
    for name, row in list(res["per_tuple"].items()) + [("pooled", res["pooled"])]:
        lines.append(f"| {name} | " + " | ".join("-" if row.get(k) is None else f"{row[k]:.3f}" for k in keys) + " |")
    return "\n".join(lines) + "\n\n![first tuple](report.png)\n"


def run(args) -> int:
    in_range("--tuples", args.tuples, 1, 10_000)
    in_range("--views", args.views, 2, 8)
    in_range("--seed", args.seed, 0)
    in_range("--bucket-scale", args.bucket_scale, 0.01, 4)
    output_dir(args.out)
    checkpoint_file(args.checkpoint)
    from lenscope.cli_checks import check_device

    check_device(args.device)
    from lenscope.camera_models.manifold import ManifoldConfig

    weights = camera_weights(args.cameras, ManifoldConfig().weights)

    from dataclasses import replace

    from tqdm import tqdm

    from lenscope.atomic import write_bytes, write_json, write_text
    from lenscope.train.batch import Batch
    from lenscope.train.engine import buckets as bk
    from lenscope.train.engine.tuples import TupleConfig, make_tuple
    from lenscope.train.evaluation import combine_poses, evaluate_written, print_table, write_ground_truth
    from lenscope.train.infer import load_inference_model
    from lenscope.train.model import PRESETS

    if args.preset is not None:
        one_of("--preset", args.preset, sorted(PRESETS))
    long_side = max(14, 14 * int(round(518 * args.bucket_scale / 14)))
    config = TupleConfig(long_side=long_side, manifold=replace(ManifoldConfig(), weights=weights))
    out = Path(args.out)
    with tempfile.TemporaryDirectory(prefix="lenscope-eval-scene-") as tmp:
        reader, scene = open_scene(Path(args.scene), Path(tmp))
        with loading(args.checkpoint):
            model = load_inference_model(args.checkpoint, args.preset, args.device)
        choices = bk.buckets(long_side)
        pred_files, gt_files, records, first = {}, {}, [], None
        for n in tqdm(range(args.tuples), desc="eval-scene", unit="tuple"):
            rng = np.random.default_rng([args.seed, n])
            bucket = choices[int(rng.integers(len(choices)))]
            views, rec = make_tuple(reader, scene, rng, config, K=args.views, bucket=bucket)
            tid = f"tuple_{n:04d}"
            batch = Batch.from_views([views], [{"scene": scene, "record": rec}], [rec["scale"]])
            pred, gt = predict(model, batch, args.device), tuple_truth(views)
            names = [f"{tid}/view_{i}_{v['model']}" for i, v in enumerate(rec["views"])]
            pred_files[tid] = write_ground_truth(out / "pred" / tid, tid, pred, names)
            gt_files[tid] = write_ground_truth(out / "gt" / tid, tid, gt, names)
            records.append(json.dumps({"id": tid, **rec}, sort_keys=True))
            first = first or (pred, gt, f"{scene} {tid}: " + ", ".join(v["model"] for v in rec["views"]))
    write_text(out / "tuples.jsonl", "\n".join(records) + "\n")
    pred_all = combine_poses(pred_files, out / "pred" / "poses.json")
    gt_all = combine_poses(gt_files, out / "gt" / "poses.json")
    res = evaluate_written(pred_all, gt_all, args.seed, "eval-scene")
    res["setup"] = {"scene": scene, "checkpoint": str(args.checkpoint), "tuples": args.tuples, "views": args.views,
                    "cameras": args.cameras, "seed": args.seed, "bucket_long_side": long_side}
    print_table(res)
    write_json(out / "metrics.json", res)
    write_bytes(out / "report.png", report_png(*first))
    write_text(out / "report.md", report_md(res, args, scene))
    print(f"wrote {out / 'metrics.json'} and {out / 'report.md'}")
    return 0
