"""``lenscope stats LOG --png OUT``: the as-fed distributions of a sampling log (paper, Figure 6).

Panels: camera-model share (with the fallback bar), FoV density per model, tuple size, native
aspect, roll and tilt, principal-point offset (log density where the tails matter).

``lenscope stats --optics-probe DATA [--tuples N]``: the mutual information between FoV and
sharpness with the optics layer off and on (:mod:`lenscope.train.engine.optics_probe`).
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np

from lenscope.camera_models.manifold import FAMILIES, camera_family
from lenscope.cli_checks import existing_file, in_range, output_file, terse_errors
from lenscope.errors import UserError

MODELS = ("opencv", "pinhole", "fisheye624", "eucm", "mei", "spherical_crop", "equirectangular")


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
RECORD_FIELDS = {"views": list, "fallback": bool, "K": int, "mode": str}
VIEW_FIELDS = {"model": str, "fov_deg": (int, float), "aspect": (int, float), "roll_deg": (int, float),
               "tilt_deg": (int, float), "pp_offset": list}
_KINDS = {list: "a list", bool: "true or false", int: "an integer", str: "a string"}


def check_records(records: list, log: Path) -> None:
    """UserError naming the log, the record and the field when a record lacks what the plots read."""
    for i, r in enumerate(records):
        where = f"{log}: record {i + 1}"
        if not isinstance(r, dict):
            raise UserError(f"{where}: expected a JSON object, got {type(r).__name__}")
        for key, kind in RECORD_FIELDS.items():
            if not isinstance(r.get(key), kind):
                raise UserError(f"{where}: field {key!r} missing or not {_KINDS[kind]}")
        for j, v in enumerate(r["views"]):
            if not isinstance(v, dict):
                raise UserError(f"{where}: views[{j}]: expected a JSON object")
            for key, kind in VIEW_FIELDS.items():
                if not isinstance(v.get(key), kind) or isinstance(v.get(key), bool):
                    raise UserError(f"{where}: views[{j}]: field {key!r} missing or of the wrong type")
            if v["model"] not in MODELS:
                raise UserError(f"{where}: views[{j}]: unknown camera model {v['model']!r}")
            pp = v["pp_offset"]
            if len(pp) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in pp):
                raise UserError(f"{where}: views[{j}]: field 'pp_offset' must hold two numbers")


def summarise(records: list[dict]) -> dict:
    """Counts and arrays behind the plots (also printed as text)."""
    views = [(v, r["fallback"]) for r in records for v in r["views"]]
    share = Counter(v["model"] for v, fb in views if not fb)
    return {
        "tuples": len(records),
        "views": len(views),
        "fallback_views": sum(1 for _, fb in views if fb),
        "model_share": {m: share.get(m, 0) for m in MODELS},
        "fov": {m: np.array([v["fov_deg"] for v, fb in views if v["model"] == m and not fb]) for m in MODELS},
        "K": np.array([r["K"] for r in records]),
        "aspect": np.array([v["aspect"] for v, fb in views if not fb]),
        "roll": np.array([v["roll_deg"] for v, fb in views if not fb and v["model"] != "equirectangular"]),
        "tilt": np.array([v["tilt_deg"] for v, fb in views if not fb and v["model"] != "equirectangular"]),
        "pp": np.array([np.hypot(*v["pp_offset"]) for v, fb in views if not fb and v["model"] != "equirectangular"]),
        "modes": Counter(r["mode"] for r in records),
        "repaired": sum(1 for v, _ in views if v.get("repair_steps", 0) > 0),
        "sources": Counter(v.get("source") or ("fallback" if fb else "resampled") for v, fb in views),
        "families": Counter(camera_family(v["model"]) for v, _ in views),
        "direct_families": Counter(camera_family(v["model"]) for r in records if r["mode"] == "direct"
                                   for v in r["views"]),
    }


def family_shares(counts: Counter) -> str:
    """``pinhole 57.3%, fisheye 29.7%, ...``: each camera family's share of the counted views."""
    n = max(1, sum(counts.values()))
    return ", ".join(f"{f} {100 * counts.get(f, 0) / n:.1f}%" for f in FAMILIES if counts.get(f, 0))


def plot(summary: dict, png: Path, dpi: int = 110) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lenscope.atomic import write_figure

    fig, ax = plt.subplots(2, 3, figsize=(14, 7.5))
    n = max(1, summary["views"])
    names = list(MODELS) + ["fallback"]
    vals = [summary["model_share"][m] / n for m in MODELS] + [summary["fallback_views"] / n]
    a = ax[0, 0]
    a.bar(range(len(names)), vals, color=["C0"] * len(MODELS) + ["C3"])
    a.set_xticks(range(len(names)), names, rotation=35, ha="right")
    a.set_ylabel("share of views")
    a.set_title(f"camera models ({summary['views']} views, {summary['tuples']} tuples)")
    a = ax[0, 1]
    for i, m in enumerate(MODELS):
        f = summary["fov"][m]
        if len(f) > 1 and m != "equirectangular":
            a.hist(f, bins=30, density=True, histtype="step", label=m, color=f"C{i}")
    a.set_xlabel("FoV parameter (deg)")
    a.set_ylabel("density")
    a.set_title("FoV per model")
    if a.get_legend_handles_labels()[0]:
        a.legend(fontsize=7)
    a = ax[0, 2]
    ks = np.arange(2, 9)
    a.bar(ks, [np.mean(summary["K"] == k) if len(summary["K"]) else 0 for k in ks])
    a.set_xlabel("tuple size K")
    a.set_title("tuple size")
    a = ax[1, 0]
    if len(summary["aspect"]):
        a.hist(np.log(summary["aspect"]), bins=30, density=True)
    a.set_xlabel("log(W/H) of the native view")
    a.set_title("aspect")
    a = ax[1, 1]
    if len(summary["roll"]):
        a.hist(summary["roll"], bins=60, density=True, alpha=0.6, label="roll", log=True)
        a.hist(summary["tilt"], bins=30, density=True, alpha=0.6, label="tilt", log=True)
    a.set_xlabel("degrees")
    a.set_title("roll and tilt (log density)")
    if a.get_legend_handles_labels()[0]:
        a.legend()
    a = ax[1, 2]
    if len(summary["pp"]):
        a.hist(100 * summary["pp"], bins=40, density=True, log=True)
    a.set_xlabel("principal-point offset (% of image size)")
    a.set_title("principal point (log density)")
    fig.suptitle("Lenscope sampling log: as fed   modes " + ", ".join(f"{k} {v}" for k, v in sorted(summary["modes"].items())))
    write_figure(fig, png, dpi=dpi)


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
