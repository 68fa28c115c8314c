"""The as-fed distributions of a sampling log (paper, Figure 6): the records' check, their summary
and the plot.

Panels: camera-model share (with the fallback bar), FoV density per model, tuple size, native
aspect, roll and tilt, principal-point offset (log density where the tails matter).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from lenscope.camera_models.manifold import FAMILIES, camera_family
from lenscope.errors import UserError

MODELS = ("opencv", "pinhole", "fisheye624", "eucm", "mei", "spherical_crop", "equirectangular")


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
