"""``lenscope shard``: write, list, verify and inspect shards.

    lenscope shard write SCENE_DIRS... --out DIR [--scenes-per-shard N] [--prefix NAME]
    lenscope shard ls PATH...            (shards, dataset folders, manifests, globs or URLs of these)
    lenscope shard verify PATH... [--no-geometry]
    lenscope shard inspect SHARD --png OUT [--scene KEY]
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from lenscope.cli_checks import (
    existing_dir,
    existing_file,
    file_or_url,
    first_missing,
    is_url,
    output_dir,
    output_file,
    reachable_url,
    read_json,
    terse_errors,
)
from lenscope.errors import UserError
from lenscope.scene_records import read_poses


def add_arguments(parser: argparse.ArgumentParser) -> None:
    terse_errors(parser)
    sub = parser.add_subparsers(dest="shard_command", metavar="SUBCOMMAND", required=True)
    w = sub.add_parser("write", help="pack scene directories into shards; the folder gets manifest.json and splits.json")
    w.add_argument("scene_dirs", nargs="+", type=Path, metavar="SCENE_DIR")
    w.add_argument("--out", type=Path, required=True, help="output dataset folder (shards, manifest.json, splits.json)")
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
    for p in (w, ls, v, i):
        terse_errors(p)


def _expand(paths: list[str]) -> tuple[list[str], list]:
    """Shards named by ``paths`` (any entry :func:`lenscope.shards.dataset.expand` takes) in order,
    each once, and the datasets of the manifests among them."""
    from lenscope.shards.dataset import expand
    from lenscope.shards.manifest import open_dataset

    out, datasets = [], []
    for p in paths:
        try:
            found = expand(p)
        except UserError:
            raise
        except (OSError, ValueError) as exc:
            raise UserError(f"{p}: cannot be read: {exc}") from None
        for kind, url in found:
            if kind == "manifest":
                if not is_url(url):
                    read_json(existing_file(url, "manifest"), dict, "manifest")
                ds = open_dataset(url)
                datasets.append(ds)
                out += [e["url"] for e in ds.shards]
            else:
                out.append(reachable_url(url) if is_url(url) else url)
    return list(dict.fromkeys(out)), datasets


def _scene_poses(d: Path) -> int:
    """The number of poses of scene directory ``d`` (its poses.json checked)."""
    existing_dir(d, "scene directory")
    return len(read_poses(d)[1])


def _write(args) -> int:
    import json
    import shutil

    from rich.progress import Progress

    from lenscope.shards.dataset import write_dataset_index
    from lenscope.shards.manifest import fingerprint
    from lenscope.shards.writer import write_shard

    if args.scenes_per_shard < 1:
        raise UserError(f"--scenes-per-shard: must be >= 1, got {args.scenes_per_shard}")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", args.prefix):
        raise UserError(f"--prefix: must be a plain file name (letters, digits, '.', '_', '-'), got {args.prefix!r}")
    seen: dict[Path, Path] = {}
    for d in args.scene_dirs:
        if d.resolve() in seen:
            again = "" if seen[d.resolve()] == d else f" (also as {seen[d.resolve()]})"
            raise UserError(f"{d}: scene directory given twice{again}")
        seen[d.resolve()] = d
    total = sum(_scene_poses(d) for d in args.scene_dirs)
    output_dir(args.out)
    groups = [args.scene_dirs[i:i + args.scenes_per_shard] for i in range(0, len(args.scene_dirs), args.scenes_per_shard)]
    names = [args.out / f"{args.prefix}-{n:06d}.tar" for n in range(len(groups))]
    for name in names:
        output_file(name)
    created = first_missing(args.out)
    fresh = [p for n in names for p in (n, Path(str(n) + ".index.json")) if not p.exists()]
    known = {}
    try:
        with Progress(transient=True) as bar:
            task = bar.add_task("writing shards", total=total)
            for group, name in zip(groups, names):
                info = write_shard(group, name, progress=lambda: bar.advance(task))
                known[str(info.path)] = info.sha256
                print(f"{info.path}  {len(info.scenes)} scene(s)  {info.bytes / 1e6:.2f} MB  sha256 {info.sha256[:16]}")
    except BaseException:
        # what this run wrote goes with it: no half-written dataset under --out
        if created is not None:
            shutil.rmtree(created, ignore_errors=True)
        else:
            for p in fresh:
                p.unlink(missing_ok=True)
        raise
    manifest, splits = write_dataset_index(args.out, known)
    n = len(list(args.out.glob("*.tar")))
    print(f"{manifest}: {n} shard(s), fingerprint {fingerprint(json.loads(manifest.read_text()))}; splits in {splits.name}")
    return 0


def _ls(args) -> int:
    from lenscope.errors import IntegrityError
    from lenscope.shards import format as fmt
    from lenscope.shards.reader import ShardReader

    paths, datasets = _expand(args.paths)
    for ds in datasets:
        print(f"dataset {ds.manifest_url}  fingerprint {ds.fingerprint}")
    for p in paths:
        r = ShardReader(p, cache_bytes=0)
        print(f"{p}  v{r.index['version']}  {r.size} bytes  {len(r.index['scenes'])} scene(s)")
        for s in r.index["scenes"]:
            ms = r.members(s)
            poses = {e["pose"] for e in ms if e["pose"] is not None}
            views = {(e["pose"], e["view"]) for e in ms if e.get("view") is not None}
            try:
                gen, labels = str(r.generation(s)), ",".join(r.label_modalities(s)) or "none"
            except IntegrityError as exc:  # ls lists what the index says; verify reports the damage
                gen, labels = f"? ({exc})", "?"
            print(f"  {s}  {len(poses)} poses  {len(views)} views  generation {gen}  {len(ms)} members  "
                  f"{sum(e['length'] for e in ms)} bytes  labels {labels}")
            if args.members:
                for e in ms:
                    print(f"    {e['name']}  {e['codec']}  {e['dtype']}{e['shape']}  {e['length']}  {e[fmt.CHECKSUM][:12]}")
    return 0


def _verify(args) -> int:
    from lenscope.shards.verify import Problem, verify_shard

    paths, datasets = _expand(args.paths)
    problems: list[Problem] = []
    for ds in datasets:
        problems += [Problem(u, None, None, "sha256 differs from the manifest") for u in ds.verify_hashes()]
    for p in paths:
        found = verify_shard(p, geometry=not args.no_geometry)
        print(f"{p}: {'ok' if not found else f'{len(found)} problem(s)'}")
        problems += found
    for pr in problems:
        print(f"  {pr}")
    return 1 if problems else 0


def _inspect(args) -> int:
    from lenscope.shards.inspect import inspect_shard

    output_file(args.png)
    file_or_url(args.shard, "shard")
    inspect_shard(args.shard, args.png, args.scene)
    print(f"wrote {args.png}")
    return 0


def run(args) -> int:
    return {"write": _write, "ls": _ls, "verify": _verify, "inspect": _inspect}[args.shard_command](args)
