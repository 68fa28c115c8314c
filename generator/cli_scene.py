"""`lenscope scene`: generate, render and shard one seeded scene into ``<out>/scenes/<seed>/``."""

from __future__ import annotations

import argparse
import time

from lenscope.generator.presets import DEVICES, PRESETS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, required=True, help="scene seed (a non-negative integer)")
    parser.add_argument("--density", default="dense", help="furnishing: sparse or dense (default dense)")
    parser.add_argument("--preset", default="preview", help=f"render preset: {', '.join(PRESETS)} (default preview)")
    parser.add_argument("--out", default="out", help="output root; the scene goes to OUT/scenes/SEED (default out)")
    parser.add_argument("--device", default="auto", help=f"Cycles device: {', '.join(DEVICES)} (default auto)")
    parser.add_argument("--config", default=None, help="SceneConfig file (.toml, .yaml or .json)")
    parser.add_argument("--steps", default=None,
                        help="comma-separated subset of the steps (default all; see docs/rendering.md)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    from lenscope.generator.pipeline import make_job, run_scene, summary_table

    job = make_job(args.seed, density=args.density, preset=args.preset, out=args.out, device=args.device,
                   config=args.config)
    steps = None if args.steps is None else [s.strip() for s in args.steps.split(",") if s.strip()]
    t0 = time.perf_counter()
    results = run_scene(job, steps, show=not args.quiet)
    print(summary_table(results))
    print(f"scene {job.seed}: {job.scene_dir} ({time.perf_counter() - t0:.1f} s)")
    return 0
