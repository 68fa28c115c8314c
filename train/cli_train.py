"""``lenscope train CONFIG``: fine-tune the network from a TOML config (configs/*.toml).

A run in an existing ``run.out_dir`` resumes from its newest checkpoint; a checkpoint trained on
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
    from lenscope.train.trainer import Trainer

    cfg = load_config(args.config)
    if args.out:
        cfg.run.out_dir = args.out
    trainer = Trainer(cfg, progress=not args.no_progress)
    rows = trainer.fit(args.max_steps)
    if trainer.is_main and rows:
        print(f"step {trainer.step}: loss {rows[-1]['loss']:.4f} ({cfg.run.out_dir})")
    return 0
