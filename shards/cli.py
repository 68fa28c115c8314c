"""``lenscope shard``: write, list, verify and inspect shards.

    lenscope shard write SCENE_DIRS... --out DIR [--scenes-per-shard N] [--prefix NAME]
    lenscope shard ls PATH...            (shards, directories of shards or manifest.json files)
    lenscope shard verify PATH... [--no-geometry]
    lenscope shard inspect SHARD --png OUT [--scene KEY]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="shard_command", metavar="SUBCOMMAND", required=True)
    w = sub.add_parser("write", help="pack scene directories into shards and write the dataset manifest")
    w.add_argument("scene_dirs", nargs="+", type=Path, metavar="SCENE_DIR")
    w.add_argument("--out", type=Path, required=True, help="output directory of shards and manifest.json")
    w.add_argument("--scenes-per-shard", type=int, default=1, help="scenes per shard (a scene is never split)")
    w.add_argument("--prefix", default="shard", help="shard file name prefix: <prefix>-<nnnnnn>.tar")
    ls = sub.add_parser("ls", help="list the scenes and members of shards")
    ls.add_argument("paths", nargs="+", metavar="PATH")
    ls.add_argument("--members", action="store_true", help="also list every member")
    v = sub.add_parser("verify", help="verify checksums, the tar layout and the geometry")
    v.add_argument("paths", nargs="+", metavar="PATH")
    v.add_argument("--no-geometry", action="store_true", help="checksums and layout only")
    i = sub.add_parser("inspect", help="summary table and a contact sheet PNG")
    i.add_argument("shard", metavar="SHARD")
    i.add_argument("--png", type=Path, required=True, help="contact sheet output path")
    i.add_argument("--scene", default=None, help="scene key (default: the first)")


def _expand(paths: list[str]) -> tuple[list[str], dict | None]:
    """Shard paths named directly, found in directories, or listed by manifest files."""
    from lenscope.errors import UserError
    from lenscope.shards.manifest import MANIFEST_NAME, open_dataset

    out, dataset = [], None
    for p in paths:
        if p.endswith(".json"):
            dataset = open_dataset(p)
            out += [e["url"] for e in dataset.shards]
        elif "://" not in p and os.path.isdir(p):
            m = os.path.join(p, MANIFEST_NAME)
            if os.path.exists(m):
                dataset = open_dataset(m)
                out += [e["url"] for e in dataset.shards]
            else:
                out += sorted(str(x) for x in Path(p).glob("*.tar"))
        elif "://" in p or os.path.exists(p):
            out.append(p)
        else:
            raise UserError(f"{p}: no such shard, directory or manifest")
    return out, dataset


def _write(args) -> int:
    import json

    from rich.progress import Progress

    from lenscope.errors import UserError
    from lenscope.shards.manifest import MANIFEST_NAME, build_manifest, write_manifest
    from lenscope.shards.writer import write_shard

    if args.scenes_per_shard < 1:
        raise UserError(f"--scenes-per-shard: must be >= 1, got {args.scenes_per_shard}")
    for d in args.scene_dirs:
        if not (d / "poses.json").exists():
            raise UserError(f"{d}: not a scene directory (no poses.json)")
    groups = [args.scene_dirs[i:i + args.scenes_per_shard] for i in range(0, len(args.scene_dirs), args.scenes_per_shard)]
    total = sum(len(json.loads((d / "poses.json").read_text())["poses"]) for d in args.scene_dirs)
    known = {}
    with Progress(transient=True) as bar:
        task = bar.add_task("writing shards", total=total)
        for n, group in enumerate(groups):
            info = write_shard(group, args.out / f"{args.prefix}-{n:06d}.tar", progress=lambda: bar.advance(task))
            known[str(info.path)] = info.sha256
            print(f"{info.path}  {len(info.scenes)} scene(s)  {info.bytes / 1e6:.2f} MB  sha256 {info.sha256[:16]}")
    shards = sorted(args.out.glob("*.tar"))
    fp = write_manifest(args.out / MANIFEST_NAME, build_manifest(shards, args.out, known))
    print(f"{args.out / MANIFEST_NAME}: {len(shards)} shard(s), fingerprint {fp}")
    return 0


def _ls(args) -> int:
    from lenscope.shards import format as fmt
    from lenscope.shards.reader import ShardReader

    paths, dataset = _expand(args.paths)
    if dataset is not None:
        print(f"dataset {dataset.manifest_url}  fingerprint {dataset.fingerprint}")
    for p in paths:
        r = ShardReader(p, cache_bytes=0)
        print(f"{p}  v{r.index['version']}  {r.size} bytes  {len(r.index['scenes'])} scene(s)")
        for s in r.index["scenes"]:
            ms = r.members(s)
            poses = {e["pose"] for e in ms if e["pose"] is not None}
            print(f"  {s}  {len(poses)} poses  {len(ms)} members  {sum(e['length'] for e in ms)} bytes")
            if args.members:
                for e in ms:
                    print(f"    {e['name']}  {e['codec']}  {e['dtype']}{e['shape']}  {e['length']}  {e[fmt.CHECKSUM][:12]}")
    return 0


def _verify(args) -> int:
    from lenscope.shards.verify import Problem, verify_shard

    paths, dataset = _expand(args.paths)
    problems: list[Problem] = []
    if dataset is not None:
        problems += [Problem(u, None, None, "sha256 differs from the manifest") for u in dataset.verify_hashes()]
    for p in paths:
        found = verify_shard(p, geometry=not args.no_geometry)
        print(f"{p}: {'ok' if not found else f'{len(found)} problem(s)'}")
        problems += found
    for pr in problems:
        print(f"  {pr}")
    return 1 if problems else 0


def _inspect(args) -> int:
    from lenscope.shards.inspect import inspect_shard

    inspect_shard(args.shard, args.png, args.scene)
    print(f"wrote {args.png}")
    return 0


def run(args) -> int:
    return {"write": _write, "ls": _ls, "verify": _verify, "inspect": _inspect}[args.shard_command](args)
