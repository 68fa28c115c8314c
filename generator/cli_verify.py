"""`lenscope verify --seed n`: the command line of :mod:`lenscope.generator.verify`."""

from __future__ import annotations

import argparse

from lenscope.cli_checks import terse_errors
from lenscope.generator.verify import format_rows, verify_scene


def add_arguments(parser: argparse.ArgumentParser) -> None:
    terse_errors(parser)
    parser.add_argument("--seed", type=int, required=True, help="scene seed")
    parser.add_argument("--out", default="out", help="output root holding scenes/SEED (default out)")
    parser.add_argument("--workdir", default=None, help="regenerate into this folder (kept) instead of a temporary one")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    rows = verify_scene(args.seed, args.out, workdir=args.workdir, show=not args.quiet)
    print(format_rows(rows))
    failed = [r.category for r in rows if r.status == "FAIL"]
    print("verify: FAIL (" + ", ".join(failed) + ")" if failed else "verify: PASS")
    return 1 if failed else 0
