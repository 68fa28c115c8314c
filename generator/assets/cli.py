"""`lenscope assets`: fetch, list and draw the CC0 asset library (see docs/assets.md).

``lenscope assets fetch [--dir DIR] [--strict]`` builds or repairs the library, ``lenscope assets ls [--json] [--excluded]``
lists it, ``lenscope assets gallery --png OUT`` draws its furniture. ``DIR`` defaults to
``$LENSCOPE_ASSETS``, else ``${XDG_CACHE_HOME:-~/.cache}/lenscope/assets``.
"""

from __future__ import annotations

import argparse
import json
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    dir_help = "library folder (default $LENSCOPE_ASSETS, else ${XDG_CACHE_HOME:-~/.cache}/lenscope/assets)"
    p = sub.add_parser("fetch", help="download, check, convert and ledger the library (resumable)")
    p.add_argument("--dir", default=None, help=dir_help)
    p.add_argument("--deb", default=None,
                   help="use this local sweethome3d-furniture .deb instead of `apt-get download`")
    p.add_argument("--deb-sha256", default=None, help="the sha256 expected of --deb (default: the pinned one)")
    p.add_argument("--npm-tgz", default=None,
                   help="use this local @pmndrs/assets 1.7.0 tarball instead of `npm pack`")
    p.add_argument("--npm-integrity", default=None,
                   help="the npm sha512 integrity expected of --npm-tgz (default: the pinned one)")
    p.add_argument("--no-npm", action="store_true", help="leave out the HDRIs of @pmndrs/assets")
    p.add_argument("--strict", action="store_true",
                   help="fail (exit 2) when a source cannot be fetched (no npm, no network) instead of leaving it out")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p = sub.add_parser("ls", help="list the library's assets")
    p.add_argument("--dir", default=None, help=dir_help)
    p.add_argument("--json", action="store_true", help="print the ledger entries as JSON")
    p.add_argument("--kind", default=None, help="only this kind (furniture or hdri)")
    p.add_argument("--excluded", action="store_true",
                   help="list the catalog models left out and why, instead of the assets")
    p = sub.add_parser("gallery", help="a contact-sheet PNG of every furniture model")
    p.add_argument("--dir", default=None, help=dir_help)
    p.add_argument("--png", required=True, help="PNG to write")
    p.add_argument("--category", default=None, help="only this catalog category")
    p.add_argument("--size", type=int, default=160, help="pixels per model (default 160)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    return {"fetch": _fetch, "ls": _ls, "gallery": _gallery}[args.action](args)


def _root(args: argparse.Namespace):
    from pathlib import Path

    from .fetch import default_dir

    return Path(args.dir) if args.dir else default_dir()


def _fetch(args: argparse.Namespace) -> int:
    from .fetch import fetch

    r = fetch(_root(args), deb=args.deb, deb_sha256=args.deb_sha256, npm=not args.no_npm, npm_tgz=args.npm_tgz,
              npm_integrity=args.npm_integrity, strict=args.strict, show=not args.quiet)
    size = f"{r.files} files, {r.bytes / 1e6:.1f} MB"
    hdris = f"{r.hdris} HDRIs ({r.npm_hdris} from @pmndrs/assets)"
    if r.up_to_date:
        print(f"{r.root}: up to date ({r.furniture} furniture, {hdris}, {size} verified in {r.seconds:.1f} s)")
        return 0
    print(f"{r.root}: {r.furniture} CC0 furniture models, {hdris}, {size} "
          f"({len(r.excluded)} catalog models excluded, {len(r.failed)} failed to convert"
          + (f", {len(r.rebuilt)} files rebuilt" if r.rebuilt else "") + f") in {r.seconds:.1f} s")
    for e in r.excluded:
        print(f"  excluded {e['id']}: {e['reason']}", file=sys.stderr)
    for e in r.failed:
        print(f"  failed {e['id']}: {e['error']}", file=sys.stderr)
    return 1 if r.failed and not r.furniture else 0


def _ls(args: argparse.Namespace) -> int:
    from lenscope.errors import UserError

    from .library import AssetLibrary

    if args.kind is not None and args.kind not in ("furniture", "hdri"):
        raise UserError(f"--kind {args.kind}: use furniture or hdri")
    root = _root(args)
    if args.excluded:
        from .ledger import read_ledger

        excluded = read_ledger(root).get("excluded", [])
        if args.json:
            print(json.dumps(excluded, indent=2, sort_keys=True))
        else:
            width = max([len(e["id"]) for e in excluded] + [2])
            print("\n".join([f"{e['id']:<{width}}  {e['reason']}" for e in excluded]
                            + [f"{len(excluded)} catalog models excluded"]))
        return 0
    lib = AssetLibrary.open(root)
    entries = [e for e in lib.entries if args.kind is None or e.kind == args.kind]
    if args.json:
        print(json.dumps([e.record for e in entries], indent=2, sort_keys=True))
        return 0
    print(format_table(entries))
    return 0


def format_table(entries) -> str:
    """The ``ls`` table: id, kind, category, size (m), creator, title."""
    rows = [("id", "kind", "category", "size (m)", "creator", "title")]
    for e in entries:
        size = "-" if e.size_m is None else " x ".join(f"{v:.2f}" for v in e.size_m)
        rows.append((e.id, e.kind, e.category, size, e.creator, e.title))
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r[:5], widths)) + "  " + r[5] for r in rows]
    return "\n".join(lines + [f"{len(entries)} assets"])


def _gallery(args: argparse.Namespace) -> int:
    from .gallery import render_gallery
    from .library import AssetLibrary

    lib = AssetLibrary.open(_root(args))
    out = render_gallery(lib, args.png, size=args.size, category=args.category, show=not args.quiet)
    print(out)
    return 0
