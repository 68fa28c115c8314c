"""``lenscope eval-scene``: one command from a rendered scene folder to metrics and a report."""

import json

import numpy as np
import pytest
import torch

from lenscope.cli import main
from lenscope.errors import UserError
from lenscope.train.cli_eval_scene import camera_weights, tuple_truth
from lenscope.train.model import build_model

from synthetic_scenes import make_scene_dir

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/train/conftest.py


def test_camera_weights_keep_the_named_families_only():
    base = {"opencv": 0.4, "pinhole": 0.15, "fisheye624": 0.13, "eucm": 0.07, "mei": 0.05, "spherical_crop": 0.05,
            "equirectangular": 0.15}
    w = camera_weights("panorama, fisheye", base)
    assert w == {**{m: 0.0 for m in base}, "fisheye624": 0.13, "eucm": 0.07, "mei": 0.05, "equirectangular": 0.15}
    for bad in ("", "sonar", "pinhole,sonar"):
        with pytest.raises(UserError, match="--cameras"):
            camera_weights(bad, base)


def test_tuple_truth_puts_each_pixel_at_its_world_point():
    rng = np.random.default_rng(0)
    rays = rng.normal(size=(2, 3, 3)).astype(np.float32)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], np.float32)
    views = [{"cam_R": np.eye(3, dtype=np.float32), "cam_t": np.zeros(3, np.float32), "rays": rays,
              "depth": np.full((2, 3), 2.0, np.float32), "mask": np.ones((2, 3), bool)},
             {"cam_R": R, "cam_t": np.array([1.0, 0.0, 0.0], np.float32), "rays": rays,
              "depth": np.full((2, 3), 1.0, np.float32), "mask": np.eye(2, 3, dtype=bool)}]
    gt = tuple_truth(views)
    np.testing.assert_allclose(gt["points"][0], 2.0 * rays, rtol=1e-6)
    np.testing.assert_allclose(gt["points"][1], rays @ R.T + [1.0, 0.0, 0.0], rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(gt["c2w"][1, :3, 3], [1.0, 0.0, 0.0])
    assert gt["valid"][1].sum() == 2


@pytest.mark.timeout(600)
def test_eval_scene_writes_metrics_and_a_report(tmp_path, capsys):
    scene = make_scene_dir(tmp_path, "s0", width=256, height=128, n_poses=4)
    weights = tmp_path / "tiny.pt"
    torch.save(build_model("tiny", seed=0).state_dict(), weights)
    out = tmp_path / "eval"
    args = ["eval-scene", str(scene), "--checkpoint", str(weights), "--preset", "tiny", "--out", str(out),
            "--tuples", "2", "--views", "2", "--seed", "3", "--bucket-scale", "0.1", "--cameras", "panorama,pinhole"]
    assert main(args) == 0
    res = json.loads((out / "metrics.json").read_text())
    assert sorted(res["per_tuple"]) == ["tuple_0000", "tuple_0001"]
    for key in ("RRA@30", "ATE", "Acc", "Comp"):
        assert np.isfinite(res["pooled"][key]), key
    records = [json.loads(line) for line in (out / "tuples.jsonl").read_text().splitlines()]
    assert {v["model"] for r in records for v in r["views"]} <= {"equirectangular", "pinhole", "opencv"}
    assert (out / "report.png").stat().st_size > 5000 and "| pooled |" in (out / "report.md").read_text()
    # the files are lenscope eval's: it computes the same pooled metrics from them
    assert main(["eval", str(out / "pred" / "poses.json"), str(out / "gt" / "poses.json"), "--seed", "3",
                 "--out", str(tmp_path / "again.json")]) == 0
    again = json.loads((tmp_path / "again.json").read_text())
    assert again["pooled"] == res["pooled"]
    # the same seed draws the same tuples
    assert main([*args[:7], str(tmp_path / "eval2"), *args[8:]]) == 0
    assert (tmp_path / "eval2" / "tuples.jsonl").read_text() == (out / "tuples.jsonl").read_text()
