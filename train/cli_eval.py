"""``lenscope eval PRED GT``: RRA@30, RTA@30, mAA@30, AUC@30 and ATE of predicted poses (poses.json
written by ``lenscope infer``) against ground truth in the same schema, per tuple and pooled; and
accuracy, completeness, normal consistency and the metric-scale ratio of the pointmaps of every
tuple whose prediction and ground truth both name a ``pointmaps`` file (``lenscope.train.metrics``).

A tuple's ``pointmaps`` entry is a file name relative to the folder of its poses.json: an ``.npz``
with per view i ``points_<iii>`` (H, W, 3) (metres, the file's view-0 frame) and ``valid_<iii>``
(H, W) bool. Predicted pointmaps on another grid than the ground truth's are resampled to it by
nearest neighbour (``metrics.resize_nearest``); their normals are taken on the predicted grid first.
"""

from __future__ import annotations

import argparse

from lenscope.cli_checks import existing_file, in_range, output_file, terse_errors
from lenscope.train.evaluation import evaluate_files, print_table


def add_arguments(parser: argparse.ArgumentParser) -> None:
    terse_errors(parser)
    parser.add_argument("pred", help="predicted poses.json")
    parser.add_argument("gt", help="ground-truth poses JSON (same schema)")
    parser.add_argument("--out", default=None, help="write the metrics as JSON here")
    parser.add_argument("--seed", type=int, default=0, help="seed of the pointmap subsampling")














def run(args) -> int:
    from lenscope.atomic import write_json

    existing_file(args.pred, "poses file")
    existing_file(args.gt, "poses file")
    in_range("--seed", args.seed, 0)
    if args.out:
        output_file(args.out)
    res = evaluate_files(args.pred, args.gt, args.seed)
    print_table(res)
    if args.out:
        write_json(args.out, res)
    return 0
