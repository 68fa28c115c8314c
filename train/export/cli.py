"""``lenscope export SCENE_DIR_OR_SHARD --format wai|nerfstudio|colmap --out DIR``.

Writes one folder per scene under ``DIR`` (docs/exports.md). The output is built in a temporary folder
beside ``DIR`` and renamed onto it at the end: an error or an interrupt leaves nothing behind.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path

from lenscope.cli_checks import first_missing, in_range, one_of, output_dir
from lenscope.errors import UserError

FORMATS = ("wai", "nerfstudio", "colmap")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", metavar="SCENE_DIR_OR_SHARD", help="a scene folder (out/scenes/<seed>) or a shard (.tar)")
    p.add_argument("--format", required=True, metavar="FORMAT", help="wai, nerfstudio or colmap")
    p.add_argument("--out", required=True, help="output folder (new or empty); one sub-folder per scene")
    p.add_argument("--manifold-views", type=int, default=8, metavar="N",
                   help="manifold views per scene drawn by the tuple engine (default 8; 0: none)")
    p.add_argument("--seed", type=int, default=0, help="seed of the manifold draws and point samples (default 0)")
    p.add_argument("--scene", default=None, metavar="KEY", help="export only this scene of a shard")
    p.add_argument("--long-side", type=int, default=518, help="long side (px) of the manifold views (default 518)")


def _writers(fmt: str):
    from lenscope.train.export import colmap, nerfstudio, wai

    return {"wai": wai, "nerfstudio": nerfstudio, "colmap": colmap}[fmt]


def _check_out(path: str) -> Path:
    out = output_dir(path)
    if out.exists() and any(out.iterdir()):
        raise UserError(f"{out}: the output folder exists and is not empty")
    return out


def export(source: str | Path, fmt: str, out: str | Path, manifold_views: int = 8, seed: int = 0,
           scene: str | None = None, long_side: int = 518, progress: bool = True) -> dict[str, int]:
    """Export ``source`` (scene folder or shard) as ``fmt`` into ``out`` (new or empty): ``{scene key:
    frames written}``. Raises UserError for bad input, before anything is written."""
    from tqdm import tqdm

    from lenscope.train.export.source import SceneFrames, open_source

    one_of("--format", fmt, FORMATS)
    in_range("--manifold-views", manifold_views, 0, 10000)
    in_range("--long-side", long_side, 16, 8192)
    out = _check_out(os.fspath(out))
    writer = _writers(fmt)
    with open_source(source, progress) as reader:
        keys = reader.scenes()
        if scene is not None:
            if scene not in keys:
                raise UserError(f"--scene: {scene!r} is not in {source} (scenes: {', '.join(keys)})")
            keys = [scene]
        scenes = [SceneFrames(reader, k) for k in keys]
        draws = {s.scene: s.manifold_draws(manifold_views, seed, long_side) for s in scenes}
        counts = {s.scene: writer.frame_count(s, len(draws[s.scene])) for s in scenes}
        empty = [k for k, n in counts.items() if n == 0]
        if empty:
            raise UserError(f"scene {empty[0]}: nothing to export as {fmt} (no direct views it holds and "
                            f"--manifold-views 0)")
        created = first_missing(out.parent)  # folders on the way to DIR that an error must take away again
        tmp = out.parent / f".{out.name}.export-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        done = False
        try:
            with tqdm(total=sum(counts.values()), desc=f"export {fmt}", unit="frame", disable=not progress,
                      dynamic_ncols=True) as bar:
                written = {s.scene: writer.write_scene(s, tmp / s.scene, draws[s.scene], seed, bar.update)
                           for s in scenes}
            if out.exists():
                out.rmdir()
            os.replace(tmp, out)
            done = True
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
            if not done and created is not None:
                shutil.rmtree(created, ignore_errors=True)
    return written


def run(args: argparse.Namespace) -> int:
    written = export(args.source, args.format, args.out, args.manifold_views, args.seed, args.scene, args.long_side,
                     progress=sys.stderr.isatty())
    for key, n in written.items():
        print(f"{key}: {n} frames -> {Path(args.out) / key}")
    return 0
