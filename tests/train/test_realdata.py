"""The 2D3DS loader on a tiny 2D3DS-style folder written from ray-cast box rooms, and
``lenscope eval-real`` on it with a tiny model trained for two steps."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from lenscope.errors import UserError
from lenscope.train import realdata
from lenscope.train.box_rooms import BoxRoom, box_room_view, random_pose
from lenscope.train.realdata import (
    RealView,
    global_xyz_residual,
    load_2d3ds_tuples,
    read_2d3ds_depth,
    read_2d3ds_pose,
    room_tuples,
    tuple_ground_truth,
)

H, W = 32, 64
ROOMS = ("office_1", "conferenceRoom_1")


def write_2d3ds(root: Path, seed: int = 11, views: int = 3) -> dict[str, dict]:
    """A 2D3DS-style folder ``root/area_1/pano/{rgb,depth,pose}`` of two box rooms with ``views``
    panoramas each (H x W, 2D3DS's file formats); returns the exact values per panorama name."""
    rng = np.random.default_rng(seed)
    pano = root / "area_1" / "pano"
    for sub in ("rgb", "depth", "pose"):
        (pano / sub).mkdir(parents=True, exist_ok=True)
    truth = {}
    for room_name in ROOMS:
        room = BoxRoom.random(rng)
        for _ in range(views):
            c2w = random_pose(rng, room)
            v = box_room_view(room, c2w, "equirect", H, W, 360.0)
            uuid = "".join(f"{x:02x}" for x in rng.integers(0, 256, 16))
            name = f"camera_{uuid}_{room_name}_frame_equirectangular_domain"
            valid = v["mask"].copy()
            valid[:2, :5] = False  # a patch without depth (65535)
            raw = np.where(valid, np.round(v["depth"] * 512), 65535).astype(np.uint16)
            rgb8 = (v["rgb"] * 255 + 0.5).astype(np.uint8)
            cv2.imwrite(str(pano / "rgb" / f"{name}_rgb.png"), cv2.cvtColor(rgb8, cv2.COLOR_RGB2BGR))
            cv2.imwrite(str(pano / "depth" / f"{name}_depth.png"), raw)
            w2c = np.linalg.inv(c2w)
            pose = {"camera_rt_matrix": w2c[:3].tolist(), "camera_location": c2w[:3, 3].tolist(),
                    "camera_uuid": uuid, "room": f"{room_name}_1", "frame_num": "equirectangular",
                    "field_of_view_rads": math.pi / 2}
            (pano / "pose" / f"{name}_pose.json").write_text(json.dumps(pose))
            truth[name] = {"c2w": c2w, "depth": v["depth"], "rays": v["rays"], "valid": valid, "uuid": uuid,
                           "room": room_name}
    return truth


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> tuple[Path, dict]:
    root = tmp_path_factory.mktemp("s2d3ds")
    return root, write_2d3ds(root)


@pytest.mark.timeout(60)
def test_loader_round_trip_to_the_exact_values(folder):
    root, truth = folder
    tuples = load_2d3ds_tuples(root)
    assert [t.id for t in tuples] == ["area_1_conferenceRoom_1", "area_1_office_1"]
    for t in tuples:
        names = [v.name for v in t.views]
        assert names == sorted(n for n in truth if truth[n]["room"] == t.views[0].room) and len(names) == 3
        for v, c2w in zip(t.views, t.c2w):
            exact = truth[v.name]
            assert v.uuid == exact["uuid"] and v.area == "area_1"
            np.testing.assert_allclose(c2w, exact["c2w"], atol=1e-12)
            depth, valid = read_2d3ds_depth(v.depth)
            assert np.array_equal(valid, exact["valid"]) and np.all(depth[~valid] == 0)
            assert np.abs(depth - exact["depth"])[valid].max() <= 0.5 / 512 + 1e-6  # 2D3DS's 1/512 m steps
        # the ground truth: exact points in view 0's frame, up to the depth quantisation
        gt = tuple_ground_truth(t)
        ref = np.linalg.inv(truth[t.views[0].name]["c2w"])
        for i, v in enumerate(t.views):
            exact = truth[v.name]
            rel = ref @ exact["c2w"]
            np.testing.assert_allclose(gt["c2w"][i], rel, atol=1e-12)
            pts = (exact["depth"][..., None] * exact["rays"]) @ rel[:3, :3].T + rel[:3, 3]
            err = np.linalg.norm(gt["points"][i] - pts, axis=-1)[exact["valid"]]
            assert err.max() <= 0.5 / 512 + 1e-5 and np.array_equal(gt["valid"][i], exact["valid"])


@pytest.mark.timeout(60)
def test_ground_truth_on_a_coarser_grid_takes_the_pixel_under_each_centre(folder):
    root, truth = folder
    t = load_2d3ds_tuples(root)[0]
    gt = tuple_ground_truth(t, (8, 16))
    full = tuple_ground_truth(t)
    assert gt["points"].shape == (3, 8, 16, 3)
    # 4x coarser: target pixel (u, v) is source pixel (4u + 2, 4v + 2)
    np.testing.assert_array_equal(gt["points"], full["points"][:, 2::4, 2::4])


@pytest.mark.timeout(60)
def test_a_tuple_file_names_panoramas_by_name_or_uuid(folder, tmp_path):
    root, truth = folder
    names = sorted(truth)
    doc = {"tuples": [{"id": "mixed", "views": [names[4], truth[names[0]]["uuid"]]}, {"views": [names[1]]}]}
    (tmp_path / "t.json").write_text(json.dumps(doc))
    tuples = load_2d3ds_tuples(root, tmp_path / "t.json")
    assert [t.id for t in tuples] == ["mixed", "tuple_001"]
    assert [v.name for v in tuples[0].views] == [names[4], names[0]] and len(tuples[1].views) == 1
    (tmp_path / "bad.json").write_text(json.dumps({"tuples": [{"views": ["camera_nothing"]}]}))
    with pytest.raises(UserError, match=r"bad.json: tuples\[0\]: no panorama 'camera_nothing'"):
        load_2d3ds_tuples(root, tmp_path / "bad.json")


def test_room_tuples_hold_2_to_13_views():
    def views(room, n):
        return [RealView(f"camera_{room}{k:03d}", f"{k}", "area_2", room, Path("a"), Path("b"), Path("c"))
                for k in range(n)]

    got = room_tuples(views("big", 27) + views("pair", 2) + views("lone", 1) + views("mid", 14))
    assert [(tid, len(v)) for tid, v in got] == [
        ("area_2_big_part1", 9), ("area_2_big_part2", 9), ("area_2_big_part3", 9),
        ("area_2_mid_part1", 7), ("area_2_mid_part2", 7), ("area_2_pair", 2)]
    assert got[1][1][0].name == "camera_big009"  # consecutive runs of the sorted names
    assert room_tuples(list(reversed(views("big", 27)))) == room_tuples(views("big", 27))


def test_bad_pose_and_depth_files_name_the_file(tmp_path):
    pose = tmp_path / "p_pose.json"
    c2w = np.eye(4)
    c2w[:3, 3] = [1.0, 2.0, 3.0]
    w2c = np.linalg.inv(c2w)
    pose.write_text(json.dumps({"camera_rt_matrix": w2c[:3].tolist(), "camera_location": [1.0, 2.0, 3.0]}))
    np.testing.assert_allclose(read_2d3ds_pose(pose), c2w)
    pose.write_text(json.dumps({"camera_rt_matrix": w2c[:3].tolist(), "camera_location": [1.0, 2.5, 3.0]}))
    with pytest.raises(UserError, match="p_pose.json: camera_location"):
        read_2d3ds_pose(pose)
    pose.write_text(json.dumps({"camera_rt_matrix": (2 * w2c[:3]).tolist()}))
    with pytest.raises(UserError, match="not a rotation"):
        read_2d3ds_pose(pose)
    pose.write_text(json.dumps({"camera_location": [0, 0, 0]}))
    with pytest.raises(UserError, match="missing field 'camera_rt_matrix'"):
        read_2d3ds_pose(pose)
    depth = tmp_path / "d_depth.png"
    cv2.imwrite(str(depth), np.zeros((4, 8), np.uint8))
    with pytest.raises(UserError, match="d_depth.png: expected a single-channel 16-bit"):
        read_2d3ds_depth(depth)


@pytest.mark.timeout(60)
def test_global_xyz_residual_measures_the_conventions(folder, tmp_path, monkeypatch):
    from lenscope.shards.exr import write_exr

    root, truth = folder
    t = load_2d3ds_tuples(root)[0]
    v = t.views[0]
    assert global_xyz_residual(v, t.c2w[0]) is None  # no global_xyz folder
    exact = truth[v.name]
    world = (exact["depth"][..., None] * exact["rays"]) @ exact["c2w"][:3, :3].T + exact["c2w"][:3, 3]
    world = np.where(exact["valid"][..., None], world, 0.0)
    xyz = root / "area_1" / "pano" / "global_xyz" / f"{v.name}_global_xyz.exr"
    write_exr(xyz, {c: world[..., k].astype(np.float16) for k, c in enumerate("RGB")})
    try:
        assert global_xyz_residual(v, t.c2w[0], (H, W)) < 0.01  # half-float precision
        # panoramas whose centre column looked along another axis would be metres off
        monkeypatch.setattr(realdata, "PANO_AXES", np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]))
        assert global_xyz_residual(v, t.c2w[0], (H, W)) > 0.5
    finally:
        xyz.unlink()


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory) -> Path:
    """The tiny model after two optimiser steps on synthetic box rooms."""
    import torch

    from lenscope.train.config import TrainConfig
    from lenscope.train.trainer import Trainer

    out = tmp_path_factory.mktemp("run")
    cfg = TrainConfig.from_dict({
        "data": {"image_budget": 4, "k_min": 2, "k_max": 2, "buckets": [[28, 56]], "pool": 4},
        "optim": {"lr": 2e-3, "encoder_lr": 1e-3, "epochs": 1, "steps_per_epoch": 2, "warmup_epochs": 0.5},
        "run": {"out_dir": str(out), "checkpoint_every": 1000, "bf16": False, "seed": 0},
    })
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        Trainer(cfg, progress=False).fit()
    finally:
        torch.set_num_threads(n)
    return out / "checkpoints" / "step_000000002.pt"


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_eval_real_writes_predictions_ground_truth_and_finite_metrics(folder, tiny_checkpoint, tmp_path, one_thread):
    from lenscope.cli import main
    from lenscope.train.infer import read_poses

    root, truth = folder
    out = tmp_path / "eval"
    assert main(["eval-real", str(root), "--checkpoint", str(tiny_checkpoint), "--out", str(out),
                 "--bucket-scale", "0.1"]) == 0
    ids = ["area_1_conferenceRoom_1", "area_1_office_1"]
    assert json.loads((out / "tuples.json").read_text())["tuples"][0]["id"] == ids[0]
    for side in ("pred", "gt"):
        assert sorted(read_poses(out / side / "poses.json")) == ids
        for tid in ids:
            with np.load(out / side / tid / "pointmaps.npz") as maps:
                assert maps["points_002"].shape == (28, 56, 3) and maps["valid_002"].dtype == bool
    m = json.loads((out / "metrics.json").read_text())
    pooled = m["pooled"]
    assert pooled["pairs"] == 12 and pooled["pointmap_tuples"] == 2
    for k in ("RRA@30", "RTA@30", "mAA@30", "AUC@30", "ATE", "Acc", "Comp", "NC", "scale"):
        assert pooled[k] is not None and math.isfinite(pooled[k]), k
    assert 0 <= pooled["NC"] <= 1 and pooled["Acc"] > 0 and pooled["scale"] > 0
    assert m["gt_check"] == {"global_xyz_median_m": {ids[0]: {}, ids[1]: {}}}
    # the ground truth is what the loader makes of the folder, and lenscope eval scores the same files
    t = load_2d3ds_tuples(root)[0]
    with np.load(out / "gt" / ids[0] / "pointmaps.npz") as maps:
        np.testing.assert_array_equal(maps["points_001"], tuple_ground_truth(t, (28, 56))["points"][1])
    assert main(["eval", str(out / "pred" / "poses.json"), str(out / "gt" / "poses.json"),
                 "--out", str(tmp_path / "again.json")]) == 0
    again = json.loads((tmp_path / "again.json").read_text())
    assert again["per_tuple"] == m["per_tuple"] and again["pooled"] == pooled
    assert main(["eval", str(out / "gt" / "poses.json"), str(out / "gt" / "poses.json"),
                 "--out", str(tmp_path / "self.json")]) == 0
    self_ = json.loads((tmp_path / "self.json").read_text())["pooled"]
    assert self_["Acc"] == pytest.approx(0, abs=1e-6) and self_["NC"] == pytest.approx(1, abs=1e-6)
    assert self_["scale"] == pytest.approx(1, abs=1e-6)


@pytest.mark.timeout(60)
def test_eval_resamples_predicted_pointmaps_to_the_ground_truth_grid(folder, tmp_path, capsys):
    from lenscope.cli import main
    from lenscope.train.evaluation import write_ground_truth

    root, _ = folder
    t = load_2d3ds_tuples(root)[0]
    names = [v.name for v in t.views]
    write_ground_truth(tmp_path / "gt", t.id, tuple_ground_truth(t), names)
    # the prediction: measured points on half the grid
    write_ground_truth(tmp_path / "pred", t.id, tuple_ground_truth(t, (16, 32)), names)
    assert main(["eval", str(tmp_path / "pred" / "poses.json"), str(tmp_path / "gt" / "poses.json"),
                 "--out", str(tmp_path / "m.json")]) == 0
    assert "resampled from 16x32 to the ground truth's 32x64 (nearest neighbour)" in capsys.readouterr().out
    row = json.loads((tmp_path / "m.json").read_text())["per_tuple"][t.id]
    assert row["pred_grid"] == [16, 32] and row["gt_grid"] == [32, 64]
    assert row["Acc"] < 0.01 and 0 < row["Comp"] < 0.5 and row["scale"] == pytest.approx(1.0, abs=0.02)
