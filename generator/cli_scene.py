"""`lenscope scene`: generate, render and shard one seeded scene into ``<out>/scenes/<seed>/``."""

from __future__ import annotations

import argparse
import time
from typing import TYPE_CHECKING

from lenscope.cli_checks import existing_file, output_dir, terse_errors
from lenscope.errors import UserError
from lenscope.generator.presets import DEVICES, PRESETS

if TYPE_CHECKING:
    from lenscope.generator.config import SceneConfig


def add_arguments(parser: argparse.ArgumentParser) -> None:
    terse_errors(parser)
    parser.add_argument("--seed", type=int, required=True, help="scene seed (a non-negative integer)")
    parser.add_argument("--density", default="dense", help="furnishing: sparse or dense (default dense)")
    parser.add_argument("--preset", default="preview", help=f"render preset: {', '.join(PRESETS)} (default preview)")
    parser.add_argument("--out", default="out", help="output root; the scene goes to OUT/scenes/SEED (default out)")
    parser.add_argument("--device", default="auto", help=f"Cycles device: {', '.join(DEVICES)} (default auto)")
    parser.add_argument("--config", default=None, help="SceneConfig file (.toml, .yaml or .json)")
    parser.add_argument("--generation", type=int, default=2,
                        help="2: panoramas only (default); 1: panoramas plus direct pinhole and fisheye views")
    parser.add_argument("--steps", default=None,
                        help="comma-separated subset of the steps (default all; see docs/rendering.md)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def parse_steps(text: str | None) -> list[str] | None:
    """The ``--steps`` list (None: all), every name checked against the pipeline's steps."""
    from lenscope.generator.pipeline import STEPS

    if text is None:
        return None
    steps = [s.strip() for s in text.split(",") if s.strip()]
    if not steps:
        raise UserError(f"--steps: no step named in {text!r}")
    bad = [s for s in steps if s not in STEPS]
    if bad:
        raise UserError(f"--steps: unknown {', '.join(map(repr, bad))}, expected some of {', '.join(STEPS)}")
    return steps


def scene_config(path: str | None) -> SceneConfig | None:
    """The SceneConfig read from ``--config``, or None (the defaults) without one."""
    from lenscope.generator.config import SceneConfig

    if path is None:
        return None
    existing_file(path, "config file")
    try:
        return SceneConfig.from_file(path)
    except UserError as exc:  # a field's check names the field only
        if str(exc).startswith(str(path)):
            raise
        raise UserError(f"{path}: {exc}") from None


def run(args: argparse.Namespace) -> int:
    from lenscope.generator.pipeline import make_job, run_scene, summary_table

    output_dir(args.out)
    steps = parse_steps(args.steps)
    job = make_job(args.seed, density=args.density, preset=args.preset, out=args.out, device=args.device,
                   config=scene_config(args.config), generation=args.generation)
    output_dir(job.scene_dir)
    t0 = time.perf_counter()
    results = run_scene(job, steps, show=not args.quiet)
    print(summary_table(results))
    print(f"scene {job.seed}: {job.scene_dir} ({time.perf_counter() - t0:.1f} s)")
    return 0
