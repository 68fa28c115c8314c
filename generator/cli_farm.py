"""`lenscope farm`: build, render and shard many seeds on a local process pool or a Ray cluster."""

from __future__ import annotations

import argparse
from pathlib import Path

from lenscope.cli_checks import in_range, one_of, output_dir, terse_errors
from lenscope.errors import UserError
from lenscope.generator.presets import DEVICES, PRESETS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    terse_errors(parser)
    parser.add_argument("--seeds", required=True, help="seeds, e.g. 0-99 or 1,4,7-9")
    parser.add_argument("--preset", default="final", help=f"render preset: {', '.join(PRESETS)} (default final)")
    parser.add_argument("--density", default="dense", help="furnishing: sparse or dense (default dense)")
    parser.add_argument("--out", default="out", help="output root (default out)")
    parser.add_argument("--device", default="auto", help=f"Cycles device: {', '.join(DEVICES)} (default auto)")
    parser.add_argument("--workers", type=int, default=None, help="concurrent tasks of the local pool (default: cores)")
    parser.add_argument("--ray-address", default=None,
                        help="run the tasks through Ray: a cluster address, or 'auto' (attach or start locally)")
    parser.add_argument("--max-retries", type=int, default=2, help="Ray retries of a task whose worker died")
    parser.add_argument("--block", type=int, default=8, help="poses per render task (default 8)")
    parser.add_argument("--config", default=None, help="SceneConfig file (.toml, .yaml or .json)")
    parser.add_argument("--generation", type=int, default=2,
                        help="2: panoramas only (default); 1: panoramas plus direct pinhole and fisheye views")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from lenscope.generator.cli_scene import scene_config
    from lenscope.generator.farm import parse_seeds, run_farm
    from lenscope.generator.pipeline import DENSITIES, GENERATIONS

    seeds = parse_seeds(args.seeds)
    one_of("--preset", args.preset, tuple(PRESETS))
    one_of("--density", args.density, DENSITIES)
    one_of("--device", args.device, DEVICES)
    if args.generation not in GENERATIONS:
        raise UserError(f"--generation: expected 1 or 2, got {args.generation}")
    if args.workers is not None:
        in_range("--workers", args.workers, 1)
    in_range("--max-retries", args.max_retries, 0)
    in_range("--block", args.block, 1)
    output_dir(args.out)
    output_dir(Path(args.out) / "scenes")
    config = scene_config(args.config)
    report = run_farm(seeds, preset=args.preset, density=args.density, out=args.out,
                      device=args.device, workers=args.workers, ray_address=args.ray_address,
                      max_retries=args.max_retries, block=args.block, config=config, show=not args.quiet,
                      generation=args.generation)
    print(report.table())
    for r in report.failed:
        print(f"failed: seed {r.task.seed}, task {r.task.name}: {r.error.splitlines()[0] if r.error else ''}")
    return 1 if report.failed else 0
