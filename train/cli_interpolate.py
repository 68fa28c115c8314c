"""``lenscope interpolate A B --weights 0.25 0.75 --out C``: weighted average of checkpoint weights."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("checkpoints", nargs="+", help="two or more checkpoints (lenscope train or state dicts)")
    parser.add_argument("--weights", type=float, nargs="+", required=True, help="one weight per checkpoint, sum 1")
    parser.add_argument("--out", required=True, help="output checkpoint")


def run(args) -> int:
    from lenscope.errors import UserError
    from lenscope.train.checkpoint import interpolate_state_dicts, load_checkpoint, save_checkpoint

    if len(args.checkpoints) < 2:
        raise UserError("interpolate needs at least two checkpoints")
    if len(args.weights) != len(args.checkpoints):
        raise UserError(f"--weights: {len(args.weights)} weights for {len(args.checkpoints)} checkpoints")
    cks = [load_checkpoint(p) for p in args.checkpoints]
    try:
        state = interpolate_state_dicts([c["model"] for c in cks], list(args.weights))
    except ValueError as exc:
        raise UserError(f"interpolate: {exc}") from exc
    out = {"model": state, "interpolated_from": [str(p) for p in args.checkpoints], "weights": list(args.weights)}
    if "model_config" in cks[0]:
        out["model_config"] = cks[0]["model_config"]
    save_checkpoint(args.out, out)
    print(f"wrote {args.out}")
    return 0
