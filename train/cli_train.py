"""``lenscope train CONFIG``: fine-tune the network from a TOML config (configs/*.toml).

A run in an existing ``run.out_dir`` resumes from its newest checkpoint (a run with
``run.segment_epochs`` trains its segments in order: :mod:`lenscope.train.segments`); a checkpoint trained on
another dataset (fingerprint) is refused. Under ``torchrun`` (WORLD_SIZE set) every rank runs DDP.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", help="TOML training config")
    parser.add_argument("--out", default=None, help="override run.out_dir")
    parser.add_argument("--max-steps", type=int, default=None, help="stop after this many steps")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from lenscope.train.config import load_config
    from lenscope.train.segments import train_segments

    cfg = load_config(args.config)
    if args.out:
        cfg.run.out_dir = args.out
    try:
        trainer, rows = train_segments(cfg, args.max_steps, progress=not args.no_progress)
    finally:
        close_process_group()
    if trainer is not None and trainer.is_main and rows:
        print(f"step {trainer.step}: loss {rows[-1]['loss']:.4f} ({trainer.cfg.run.out_dir})")
    return 0


def close_process_group() -> None:
    """Under torchrun: wait for every rank, then destroy the process group. A gloo group left to the
    interpreter's exit can end a rank in std::terminate while its threads are still running."""
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()
