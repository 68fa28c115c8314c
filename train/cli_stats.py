"""``lenscope stats LOG --png OUT``: the as-fed distributions of a sampling log (paper, Figure 6).

Panels: camera-model share (with the fallback bar), FoV density per model, tuple size, native
aspect, roll and tilt, principal-point offset (log density where the tails matter).

``lenscope stats --optics-probe DATA [--tuples N]``: the mutual information between FoV and
sharpness with the optics layer off and on (:mod:`lenscope.train.engine.optics_probe`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lenscope.cli_checks import existing_file, in_range, output_file, terse_errors
from lenscope.errors import UserError
from lenscope.train.sampling_stats import check_records, family_shares, plot, summarise


def add_arguments(parser: argparse.ArgumentParser) -> None:
    terse_errors(parser)
    parser.add_argument("log", type=Path, nargs="?", help="sampling log (JSON lines, one tuple a line)")
    parser.add_argument("--png", type=Path, help="output PNG (with LOG)")
    parser.add_argument("--dpi", type=int, default=110, help="PNG resolution")
    parser.add_argument("--optics-probe", metavar="DATA", default=None,
                        help="instead of a log: MI(FoV; sharpness) on tuples drawn from DATA (shards, folder, URL)")
    parser.add_argument("--tuples", type=int, default=200, help="optics probe: tuples drawn per setting")
    parser.add_argument("--k", type=int, default=2, help="optics probe: views per tuple (2-8)")
    parser.add_argument("--seed", type=int, default=0, help="optics probe: sampling seed")
    parser.add_argument("--long-side", type=int, default=224, help="optics probe: long side of the views (px)")
    parser.add_argument("--out", type=Path, default=None, help="optics probe: write the numbers as JSON here")


#: fields of a record and of each of its views that the summary reads, with their JSON types


def run_probe(args: argparse.Namespace) -> int:
    """``--optics-probe DATA``: print (and with --out write) the probe's numbers."""
    from lenscope.atomic import write_json
    from lenscope.shards.dataset import resolve
    from lenscope.train.engine.optics_probe import probe
    from lenscope.train.engine.tuples import TupleConfig

    if args.log is not None or args.png is not None:
        raise UserError("--optics-probe: takes no LOG and no --png")
    in_range("--tuples", args.tuples, 1, 100000)
    in_range("--k", args.k, 2, 8)
    in_range("--seed", args.seed, 0)
    in_range("--long-side", args.long_side, 28, 4096)
    if args.out is not None:
        output_file(args.out)
    data = resolve(args.optics_probe)
    try:
        res = probe(data, args.tuples, args.seed, TupleConfig(long_side=args.long_side), k=args.k)
    except ValueError as exc:
        raise UserError(f"--optics-probe: {exc}") from None
    print(f"{args.optics_probe}: {res.views} augmented views; MI(FoV; sharpness) {res.mi_off_bits:.3f} bits "
          f"with the optics layer off, {res.mi_on_bits:.3f} bits with it on ({res.bins} x {res.bins} bins)")
    if args.out is not None:
        write_json(args.out, res.to_dict())
    return 0


def run(args: argparse.Namespace) -> int:
    from lenscope.train.engine.sampling_log import read_log

    if args.optics_probe is not None:
        return run_probe(args)
    if args.log is None or args.png is None:
        raise UserError("LOG and --png are needed (or --optics-probe DATA)")
    in_range("--dpi", args.dpi, 10, 1200)
    existing_file(args.log, "sampling log")
    output_file(args.png)
    try:
        recs = read_log(args.log)
    except UnicodeDecodeError:
        raise UserError(f"{args.log}: not UTF-8 text") from None
    if not recs:
        raise UserError(f"{args.log}: the sampling log holds no records")
    check_records(recs, args.log)
    s = summarise(recs)
    plot(s, args.png, args.dpi)
    share = ", ".join(f"{m} {100 * c / max(1, s['views']):.1f}%" for m, c in s["model_share"].items())
    print(f"{args.log}: {s['tuples']} tuples, {s['views']} views; {share}; fallback "
          f"{100 * s['fallback_views'] / max(1, s['views']):.1f}%; repaired views {s['repaired']}")
    print("sources: " + ", ".join(f"{k} {100 * c / max(1, s['views']):.1f}%" for k, c in sorted(s["sources"].items())))
    print("camera families: " + family_shares(s["families"]))
    if s["direct_families"]:
        print("camera families of direct tuples: " + family_shares(s["direct_families"]))
    print(f"wrote {args.png}")
    return 0
