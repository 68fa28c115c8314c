"""``lenscope interpolate A B --weights 0.25 0.75 --out C``: weighted average of checkpoint weights."""

from __future__ import annotations

import argparse
import math

from lenscope.cli_checks import checkpoint_file, loading, output_file, terse_errors
from lenscope.errors import UserError

#: how far the weights' sum may be from 1 (interpolate_state_dicts' tolerance)
SUM_TOL = 1e-6


def add_arguments(parser: argparse.ArgumentParser) -> None:
    terse_errors(parser)
    parser.add_argument("checkpoints", nargs="+", help="two or more checkpoints (lenscope train or state dicts)")
    parser.add_argument("--weights", type=float, nargs="+", required=True, help="one weight per checkpoint, sum 1")
    parser.add_argument("--out", required=True, help="output checkpoint")


def run(args) -> int:
    if len(args.checkpoints) < 2:
        raise UserError(f"checkpoints: need at least two, got {len(args.checkpoints)}")
    if len(args.weights) != len(args.checkpoints):
        raise UserError(f"--weights: got {len(args.weights)} weight(s) for {len(args.checkpoints)} checkpoints")
    if not all(math.isfinite(w) for w in args.weights):
        raise UserError(f"--weights: must be finite numbers, got {' '.join(map(str, args.weights))}")
    if abs(sum(args.weights) - 1.0) > SUM_TOL:
        raise UserError(f"--weights: must sum to 1, got {sum(args.weights):g}")
    output_file(args.out)
    for p in args.checkpoints:
        checkpoint_file(p)

    from lenscope.train.checkpoint import interpolate_state_dicts, load_checkpoint, save_checkpoint

    cks = []
    for p in args.checkpoints:
        with loading(p):
            cks.append(load_checkpoint(p))
    for p, c in zip(args.checkpoints, cks):
        if not isinstance(c["model"], dict):
            raise UserError(f"{p}: not a checkpoint ('model' is not a state dict)")
    try:
        state = interpolate_state_dicts([c["model"] for c in cks], list(args.weights))
    except ValueError as exc:
        raise UserError(f"checkpoints: {exc}") from None
    out = {"model": state, "interpolated_from": [str(p) for p in args.checkpoints], "weights": list(args.weights)}
    if "model_config" in cks[0]:
        out["model_config"] = cks[0]["model_config"]
    save_checkpoint(args.out, out)
    print(f"wrote {args.out}")
    return 0
