"""Inference on image files: detector routing, bucket choice, PLY + JSON outputs, and eval on them."""

import json
import math

import cv2
import numpy as np
import pytest
import trimesh

from lenscope.cli import main
from lenscope.train.box_rooms import BoxRoom, box_room_view, random_pose
from lenscope.train.checkpoint import save_checkpoint
from lenscope.train.infer import choose_bucket, read_poses
from lenscope.train.model import build_model

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/train/conftest.py


def test_bucket_closest_to_the_mean_log_aspect():
    assert choose_bucket([math.log(2.0)]) == (252, 518)  # w/h 2.06 is nearest to 2
    assert choose_bucket([0.0, 0.0]) == (518, 518)
    assert choose_bucket([math.log(2.0), math.log(4 / 3), 0.0]) == (392, 518)  # mean 0.327 ~ log 1.32
    assert choose_bucket([math.log(2.0), math.log(4 / 3), 0.0], scale=0.1) == (42, 56)


def _write_tuple(tmp_path):
    rng = np.random.default_rng(4)
    room = BoxRoom.random(rng)
    specs = [("equirect", 128, 256, 360.0), ("pinhole", 120, 160, 70.0), ("fisheye", 128, 128, 180.0)]
    paths = []
    for i, (kind, h, w, fov) in enumerate(specs):
        pose = random_pose(rng, room, pitch_deg=0.0, roll_deg=0.0)
        v = box_room_view(room, pose, kind, h, w, fov)
        p = tmp_path / f"v{i}_{kind}.png"
        cv2.imwrite(str(p), cv2.cvtColor((v["rgb"] * 255 + 0.5).astype(np.uint8), cv2.COLOR_RGB2BGR))
        paths.append(str(p))
    return paths


def test_infer_writes_pointmaps_and_poses_and_eval_reads_them(tmp_path, capsys):
    paths = _write_tuple(tmp_path)
    model = build_model("tiny", seed=0)
    ck = save_checkpoint(tmp_path / "ck.pt", {"model": model.state_dict(), "model_config": model.cfg.to_dict()})
    out = tmp_path / "out"
    assert main(["infer", *paths, "--checkpoint", str(ck), "--out", str(out), "--bucket-scale", "0.1"]) == 0
    doc = json.loads((out / "poses.json").read_text())
    t = doc["tuples"][0]
    assert t["bucket"] == [42, 56]
    assert [v["is_pano"] for v in t["views"]] == [True, False, False]
    assert np.allclose([v["aspect"] for v in t["views"]], [math.log(2), math.log(160 / 120), 0.0])
    c2w = np.array([v["c2w"] for v in t["views"]])
    assert c2w.shape == (3, 4, 4) and np.allclose(c2w[:, 3], [0, 0, 0, 1])
    assert np.allclose(c2w[:, :3, :3] @ c2w[:, :3, :3].transpose(0, 2, 1), np.eye(3), atol=1e-5)
    for v in t["views"]:
        cloud = trimesh.load(out / v["ply"])
        assert len(cloud.vertices) <= 42 * 56 and np.isfinite(cloud.vertices).all()
    assert t["pointmaps"] == "pointmaps.npz"
    with np.load(out / "pointmaps.npz") as maps:
        assert sorted(maps.files) == [f"{k}_{i:03d}" for k in ("points", "valid") for i in range(3)]
        assert maps["points_002"].shape == (42, 56, 3) and maps["points_002"].dtype == np.float32
        assert maps["valid_001"].dtype == bool
        assert maps["valid_001"].sum() == len(trimesh.load(out / "view_001.ply").vertices)
    # eval: the prediction against itself is perfect; a missing tuple is a user error
    assert main(["eval", str(out / "poses.json"), str(out / "poses.json"), "--out", str(tmp_path / "m.json")]) == 0
    m = json.loads((tmp_path / "m.json").read_text())["pooled"]
    assert m["RRA@30"] == 1.0 and m["RTA@30"] == 1.0 and m["AUC@30"] == pytest.approx(1.0, abs=1e-3)
    assert m["pairs"] == 6
    if m["pointmap_tuples"] and m["Acc"] is not None:  # an untrained network may mask every pixel
        assert m["Acc"] == pytest.approx(0, abs=1e-6) and m["scale"] == pytest.approx(1.0, abs=1e-6)
    gt = dict(doc)
    gt["tuples"] = [dict(t, id="other")]
    (tmp_path / "gt.json").write_text(json.dumps(gt))
    assert main(["eval", str(out / "poses.json"), str(tmp_path / "gt.json")]) == 2
    assert read_poses(out / "poses.json")["tuple_000"].shape == (3, 4, 4)
