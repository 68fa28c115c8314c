"""Pose and pointmap metrics of written predictions (``lenscope infer``'s poses.json and pointmaps)
against ground truth in the same schema, per tuple and pooled, and ground truth written in that
schema; ``lenscope eval``, ``eval-real`` and ``eval-scene`` share them.

A tuple's ``pointmaps`` entry is a file name relative to the folder of its poses.json: an ``.npz``
with per view i ``points_<iii>`` (H, W, 3) (metres, the file's view-0 frame) and ``valid_<iii>``
(H, W) bool. Predicted pointmaps on another grid than the ground truth's are resampled to it by
nearest neighbour (``metrics.resize_nearest``); their normals are taken on the predicted grid first.
"""

from __future__ import annotations

import io
from pathlib import Path

from lenscope.cli_checks import existing_file
from lenscope.errors import UserError

POSE_KEYS = ["RRA@30", "RTA@30", "mAA@30", "AUC@30", "ATE"]


def pointmap_files(path: str | Path) -> dict[str, Path | None]:
    """``{tuple id: its pointmaps file, or None}`` of a poses JSON file (already read by
    ``infer.read_poses``); the name resolves against the file's folder."""
    from lenscope.cli_checks import read_json

    path = Path(path)
    out: dict[str, Path | None] = {}
    for t in read_json(path, dict, "poses file").get("tuples", []):
        name = t.get("pointmaps")
        if name is not None and (not isinstance(name, str) or not name.strip()):
            raise UserError(f"{path}: tuple {t.get('id')!r}: pointmaps must be a file name, got {name!r}")
        out[str(t["id"])] = None if name is None else path.parent / name
    return out


def read_pointmaps(path: Path, views: int):
    """Pointmaps (V, H, W, 3) float32 and validity (V, H, W) bool of a pointmaps file of ``views``
    views; UserError naming the file and the array for anything else."""
    import zipfile
    import zlib

    import numpy as np

    existing_file(path, "pointmaps file")
    if not zipfile.is_zipfile(path):
        raise UserError(f"{path}: not a pointmaps file (an .npz archive of points_<iii> and valid_<iii>)")
    try:
        npz = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise UserError(f"{path}: not a readable pointmaps file ({why})") from None
    points, valid = [], []
    with npz:
        for i in range(views):
            arrays = []
            for key in (f"points_{i:03d}", f"valid_{i:03d}"):
                if key not in npz.files:
                    raise UserError(f"{path}: missing array {key!r} (the tuple has {views} views)")
                try:
                    arrays.append(npz[key])
                except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
                    raise UserError(f"{path}: {key}: cannot read ({exc})") from None
            p, v = arrays
            if p.ndim != 3 or p.shape[2] != 3 or not np.issubdtype(p.dtype, np.floating):
                raise UserError(f"{path}: points_{i:03d}: expected (H, W, 3) floats, got {p.shape} {p.dtype}")
            if v.shape != p.shape[:2] or v.dtype != bool:
                raise UserError(f"{path}: valid_{i:03d}: expected {p.shape[:2]} bool, got {v.shape} {v.dtype}")
            if points and p.shape != points[0].shape:
                raise UserError(f"{path}: points_{i:03d}: grid {p.shape[:2]} differs from view 0's "
                                f"{points[0].shape[:2]}")
            if not np.all(np.isfinite(p[v])):
                raise UserError(f"{path}: points_{i:03d}: non-finite points at valid pixels")
            points.append(p.astype(np.float32))
            valid.append(v)
    return np.stack(points), np.stack(valid)


def tuple_pointmap_metrics(pred_file: Path, gt_file: Path, views: int, seed: int = 0) -> dict:
    """The pointmap metrics of one tuple from its two pointmaps files (the prediction resampled to
    the ground truth's grid by nearest neighbour when the grids differ), with both grids (H, W)."""
    from lenscope.train.metrics import grid_normals, pointmap_metrics, resize_nearest

    pp, pv = read_pointmaps(pred_file, views)
    gp, gv = read_pointmaps(gt_file, views)
    pn = grid_normals(pp, pv)
    pred_grid, grid = pp.shape[1:3], gp.shape[1:3]
    if pred_grid != grid:
        pp, pv, pn = (resize_nearest(a, grid) for a in (pp, pv, pn))
    row = pointmap_metrics(pp, pv, gp, gv, seed=seed, pred_normals=pn).to_dict()
    row.update(pred_grid=list(pred_grid), gt_grid=list(grid))
    return row


def evaluate_files(pred_path: str | Path, gt_path: str | Path, seed: int = 0) -> dict:
    """``{"per_tuple": {id: metrics}, "pooled": metrics}`` of two poses files: the pose metrics of
    every ground-truth tuple, the pointmap metrics where both name pointmaps. UserError naming the
    file and the field for bad input."""
    from lenscope.train.infer import read_poses
    from lenscope.train.metrics import POINTMAP_KEYS, evaluate_tuples, pool_pointmap_metrics

    pred, gt = read_poses(pred_path), read_poses(gt_path)
    if not gt:
        raise UserError(f"{gt_path}: holds no tuples")
    missing = sorted(set(gt) - set(pred))
    if missing:
        raise UserError(f"{pred_path}: no prediction for tuple {missing[0]!r}")
    ids = sorted(gt)
    for i in ids:
        if pred[i].shape != gt[i].shape:
            raise UserError(f"{pred_path}: tuple {i!r} has {len(pred[i])} views, ground truth {len(gt[i])}")
    pred_maps, gt_maps = pointmap_files(pred_path), pointmap_files(gt_path)
    res = evaluate_tuples([pred[i] for i in ids], [gt[i] for i in ids])
    res["per_tuple"] = dict(zip(ids, res["per_tuple"]))
    rows = {i: tuple_pointmap_metrics(pred_maps[i], gt_maps[i], len(gt[i]), seed)
            for i in ids if pred_maps.get(i) is not None and gt_maps.get(i) is not None}
    if rows:
        for i in ids:
            res["per_tuple"][i].update(rows.get(i, dict.fromkeys(POINTMAP_KEYS)))
        res["pooled"].update(pool_pointmap_metrics(list(rows.values())))
    return res


def evaluate_written(pred_path: str | Path, gt_path: str | Path, seed: int, command: str) -> dict:
    """:func:`evaluate_files` of poses files that ``command`` itself wrote: a file it cannot read is
    its own fault (RuntimeError), not the user's input."""
    try:
        return evaluate_files(pred_path, gt_path, seed)
    except UserError as exc:
        raise RuntimeError(f"{command} wrote unreadable outputs: {exc}") from exc


def print_table(res: dict) -> None:
    """The metrics as a table on stdout: one row per tuple and the pooled row; the pointmap columns
    (Acc, Comp in metres; NC; scale) when any tuple has them."""
    from lenscope.train.metrics import POINTMAP_KEYS

    keys = POSE_KEYS + (list(POINTMAP_KEYS) if "NC" in res["pooled"] else [])
    width = max([16] + [len(name) + 1 for name in res["per_tuple"]])
    print("tuple".ljust(width) + "".join(k.rjust(9) for k in keys))
    for name, row in list(res["per_tuple"].items()) + [("pooled", res["pooled"])]:
        print(name.ljust(width) + "".join("        -" if row.get(k) is None else f"{row[k]:9.3f}" for k in keys))
    for name, row in res["per_tuple"].items():
        if row.get("pred_grid") and row["pred_grid"] != row["gt_grid"]:
            print(f"{name}: predicted pointmaps resampled from {row['pred_grid'][0]}x{row['pred_grid'][1]} to the "
                  f"ground truth's {row['gt_grid'][0]}x{row['gt_grid'][1]} (nearest neighbour)")


def write_ground_truth(out_dir: Path, tuple_id: str, gt: dict, images: list[str]) -> Path:
    """``poses.json`` (c2w in view 0's frame, metres) and ``pointmaps.npz`` (``points_<iii>`` float32
    in view 0's frame, ``valid_<iii>``) of one tuple's ground truth in ``out_dir``; the JSON path."""
    import numpy as np

    from lenscope.atomic import write_bytes, write_json
    from lenscope.train.infer import POSES_FORMAT

    arrays = {}
    for i in range(len(images)):
        arrays[f"points_{i:03d}"] = gt["points"][i].astype(np.float32)
        arrays[f"valid_{i:03d}"] = gt["valid"][i].astype(bool)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    write_bytes(out_dir / "pointmaps.npz", buf.getvalue())
    views = [{"image": name, "c2w": c2w.tolist()} for name, c2w in zip(images, gt["c2w"])]
    doc = {"format": POSES_FORMAT, "tuples": [{"id": tuple_id, "bucket": list(gt["points"].shape[1:3]),
                                               "views": views, "pointmaps": "pointmaps.npz"}]}
    write_json(out_dir / "poses.json", doc)
    return out_dir / "poses.json"


def combine_poses(paths: dict[str, Path], out: Path) -> Path:
    """One poses file ``out`` of the single-tuple poses files ``{id: <out's folder>/<id>/poses.json}``,
    their ``pointmaps`` and ``ply`` names made relative to ``out``'s folder."""
    import json

    from lenscope.atomic import write_json
    from lenscope.train.infer import POSES_FORMAT

    tuples = []
    for tid, path in paths.items():
        for t in json.loads(path.read_text())["tuples"]:
            t["pointmaps"] = f"{tid}/{t['pointmaps']}"
            for v in t["views"]:
                if "ply" in v:
                    v["ply"] = f"{tid}/{v['ply']}"
            tuples.append(t)
    write_json(out, {"format": POSES_FORMAT, "tuples": tuples})
    return out
