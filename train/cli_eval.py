"""``lenscope eval PRED GT``: RRA@30, RTA@30, mAA@30, AUC@30 and ATE of predicted poses (poses.json
written by ``lenscope infer``) against ground truth in the same schema; per tuple and pooled."""

from __future__ import annotations

import argparse

from lenscope.cli_checks import existing_file, output_file, terse_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    terse_errors(parser)
    parser.add_argument("pred", help="predicted poses.json")
    parser.add_argument("gt", help="ground-truth poses JSON (same schema)")
    parser.add_argument("--out", default=None, help="write the metrics as JSON here")


def run(args) -> int:
    from lenscope.atomic import write_json
    from lenscope.errors import UserError
    from lenscope.train.infer import read_poses
    from lenscope.train.metrics import evaluate_tuples

    existing_file(args.pred, "poses file")
    existing_file(args.gt, "poses file")
    if args.out:
        output_file(args.out)
    pred, gt = read_poses(args.pred), read_poses(args.gt)
    if not gt:
        raise UserError(f"{args.gt}: holds no tuples")
    missing = sorted(set(gt) - set(pred))
    if missing:
        raise UserError(f"{args.pred}: no prediction for tuple {missing[0]!r}")
    ids = sorted(gt)
    for i in ids:
        if pred[i].shape != gt[i].shape:
            raise UserError(f"{args.pred}: tuple {i!r} has {len(pred[i])} views, ground truth {len(gt[i])}")
    res = evaluate_tuples([pred[i] for i in ids], [gt[i] for i in ids])
    res["per_tuple"] = dict(zip(ids, res["per_tuple"]))
    keys = ["RRA@30", "RTA@30", "mAA@30", "AUC@30", "ATE"]
    print("tuple".ljust(16) + "".join(k.rjust(9) for k in keys))
    for name, row in list(res["per_tuple"].items()) + [("pooled", res["pooled"])]:
        print(name[:16].ljust(16) + "".join("        -" if row[k] is None else f"{row[k]:9.3f}" for k in keys))
    if args.out:
        write_json(args.out, res)
    return 0
