"""``lenscope eval-real ROOT --checkpoint C --out DIR``: inference and metrics on a local folder of
Stanford 2D3DS panoramas (``lenscope.train.realdata``: layout, conventions and how tuples are formed).

For every tuple: one forward pass over its panoramas (as ``lenscope infer``), the ground truth on the
prediction's bucket grid (each pixel the measured point of the panorama pixel under its centre), and
the pose and pointmap metrics (as ``lenscope eval``). Writes into DIR::

    tuples.json                 the tuples evaluated (a tuple file for --tuples)
    pred/<id>/                  lenscope infer's outputs (poses.json, pointmaps.npz, view_<i>.ply)
    gt/<id>/                    poses.json (c2w in view 0's frame, metres) and pointmaps.npz
    pred/poses.json, gt/poses.json   every tuple, pointmaps named relative to them
    metrics.json                per tuple and pooled; ``lenscope eval DIR/pred/poses.json DIR/gt/poses.json``
                                computes the same

and ``gt_check`` in metrics.json: per view, the median distance between these world points and the
folder's own ``global_xyz`` images where it has them (``realdata.global_xyz_residual``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lenscope.cli_checks import (
    checkpoint_file,
    existing_dir,
    existing_file,
    in_range,
    loading,
    one_of,
    output_dir,
    terse_errors,
)
from lenscope.train.evaluation import combine_poses, write_ground_truth

#: a global_xyz residual above this (metres) is reported: the conventions do not match the data
XYZ_WARN_M = 0.05


def add_arguments(parser: argparse.ArgumentParser) -> None:
    terse_errors(parser)
    parser.add_argument("root", help="2D3DS folder (area_<n>/pano/{rgb,depth,pose}) or one area_<n> folder")
    parser.add_argument("--checkpoint", required=True, help="lenscope train checkpoint or a state dict")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--tuples", default=None, help='tuple file: {"tuples": [{"id", "views": [names]}]}')
    parser.add_argument("--bucket-scale", type=float, default=1.0, help="scale the 518 px buckets (CPU tests)")
    parser.add_argument("--preset", default=None, help="model preset for checkpoints without a config")
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument("--seed", type=int, default=0, help="seed of the pointmap subsampling")






def run(args) -> int:
    # every check of the arguments and the data comes before the first file is written
    in_range("--bucket-scale", args.bucket_scale, 0.01, 4)
    in_range("--seed", args.seed, 0)
    existing_dir(args.root, "2D3DS folder")
    output_dir(args.out)
    if args.tuples is not None:
        existing_file(args.tuples, "tuple file")
    checkpoint_file(args.checkpoint)
    from lenscope.cli_checks import check_device

    check_device(args.device)

    from lenscope.atomic import write_json
    from lenscope.train.evaluation import evaluate_written, print_table
    from lenscope.train.infer import load_inference_model, read_image, reconstruct, write_outputs
    from lenscope.train.model import PRESETS
    from lenscope.train.realdata import global_xyz_residual, load_2d3ds_tuples, tuple_file_doc, tuple_ground_truth

    if args.preset is not None:
        one_of("--preset", args.preset, sorted(PRESETS))
    tuples = load_2d3ds_tuples(args.root, args.tuples)
    with loading(args.checkpoint):
        model = load_inference_model(args.checkpoint, args.preset, args.device)
    out = Path(args.out)
    pred_files, gt_files, checks = {}, {}, {}
    for t in tuples:
        names = [str(v.rgb) for v in t.views]
        result = reconstruct(model, [read_image(p) for p in names], bucket_scale=args.bucket_scale, device=args.device)
        gt = tuple_ground_truth(t, tuple(result["bucket"]))
        pred_files[t.id] = write_outputs(result, out / "pred" / t.id, names, t.id)
        gt_files[t.id] = write_ground_truth(out / "gt" / t.id, t.id, gt, names)
        residuals = {v.name: global_xyz_residual(v, c2w) for v, c2w in zip(t.views, t.c2w)}
        checks[t.id] = {k: r for k, r in residuals.items() if r is not None}
        h, w = result["bucket"]
        print(f"{t.id}: {len(t.views)} panoramas, bucket {h}x{w}")
        for name, r in checks[t.id].items():
            if r > XYZ_WARN_M:
                print(f"{t.id}: {name}: ground-truth points are {r:.3f} m (median) from the folder's global_xyz")
    write_json(out / "tuples.json", tuple_file_doc(tuples))
    pred = combine_poses(pred_files, out / "pred" / "poses.json")
    gt = combine_poses(gt_files, out / "gt" / "poses.json")
    res = evaluate_written(pred, gt, args.seed, "eval-real")
    res["gt_check"] = {"global_xyz_median_m": checks}
    print_table(res)
    write_json(out / "metrics.json", res)
    print(f"wrote {out / 'metrics.json'}")
    return 0
