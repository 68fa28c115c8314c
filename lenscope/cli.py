"""The ``lenscope`` command line: one entry point, subcommands provided by the subpackages.

Each subcommand lives in a module that defines ``add_arguments(parser)`` and ``run(args) -> int``.
Those modules import their heavy dependencies (bpy, torch, ray) inside ``run`` so that
``lenscope --help`` and the trainer's commands work on a machine without Blender.
A :class:`lenscope.errors.UserError` is printed as one line ``lenscope <cmd>: error: ...`` with
exit code 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from lenscope import __version__
from lenscope.cli_checks import terse_errors
from lenscope.errors import UserError

DESCRIPTION = "Lenscope: seeded indoor scenes, exact panoramas, covisibility shards and a streaming trainer."

#: subcommand -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "scene": ("lenscope.generator.cli_scene", "generate, render and shard one seeded scene"),
    "verify": ("lenscope.generator.cli_verify", "regenerate a scene and compare it with its manifest"),
    "farm": ("lenscope.generator.cli_farm", "build and render many scenes (process pool or Ray)"),
    "shard": ("lenscope.shards.cli", "write, list, verify and inspect shards"),
    "stats": ("lenscope.train.cli_stats", "plot the as-fed distributions of a sampling log"),
    "preview": ("lenscope.train.cli_preview", "a contact sheet of sampled tuples from a shard"),
    "train": ("lenscope.train.cli_train", "fine-tune the reconstruction network from a config file"),
    "interpolate": ("lenscope.train.cli_interpolate", "interpolate the weights of two checkpoints"),
    "infer": ("lenscope.train.cli_infer", "reconstruct pointmaps and poses from images"),
    "eval": ("lenscope.train.cli_eval", "pose and pointmap metrics of predictions against ground truth"),
    "eval-scene": ("lenscope.train.cli_eval_scene", "pose and pointmap metrics on tuples drawn from one rendered scene"),
    "eval-real": ("lenscope.train.cli_eval_real", "inference and metrics on a local folder of 2D3DS panoramas"),
    "export": ("lenscope.train.export.cli", "a scene folder or shard as a WAI, nerfstudio or COLMAP dataset"),
    "assets": ("lenscope.generator.assets.cli", "fetch and list the CC0 asset library"),
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; only the module of subcommand ``only`` (if any) is imported."""
    parser = terse_errors(argparse.ArgumentParser(prog="lenscope", description=DESCRIPTION))
    parser.add_argument("--version", action="version", version=f"lenscope {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_) in COMMANDS.items():
        p = terse_errors(sub.add_parser(name, help=help_, description=help_))
        if name == only:
            importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    only = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(only if only in COMMANDS else None)
    args = parser.parse_args(argv)
    if args.command is None:  # `lenscope` alone: list the commands
        parser.print_help()
        return 0
    try:
        return int(importlib.import_module(COMMANDS[args.command][0]).run(args) or 0)
    except UserError as exc:
        print(f"lenscope {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"lenscope {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
