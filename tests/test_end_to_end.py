"""From `lenscope farm` to metrics, as a user runs it on a CPU: farm three one-room test-preset scenes, read
their labels through two DataLoader workers, train four steps on the farm's train split with two DataLoader workers, crash and resume, infer on the
renders of the held-out test scene, evaluate."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.slow, pytest.mark.blender, pytest.mark.cycles, pytest.mark.timeout(900)]

SEEDS = "0-2"


def lenscope(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-m", "lenscope", *args], cwd=cwd, capture_output=True, text=True,
                         env=env, timeout=600)
    assert out.returncode == 0, f"lenscope {' '.join(args)} failed:\n{out.stdout[-2000:]}\n{out.stderr[-4000:]}"
    return out


def config(tmp: Path, out_dir: str) -> Path:
    """configs/cpu_shards.toml as shipped, with only the run folder and the step count changed."""
    text = (Path(__file__).parents[1] / "configs" / "cpu_shards.toml").read_text()
    text = text.replace('out_dir = "runs/cpu_shards"', f'out_dir = "{out_dir}"')
    text = text.replace("steps_per_epoch = 20", "steps_per_epoch = 4").replace("checkpoint_every = 10",
                                                                               "checkpoint_every = 2")
    assert f'out_dir = "{out_dir}"' in text and "steps_per_epoch = 4" in text
    path = tmp / f"{out_dir.replace('/', '_')}.toml"
    path.write_text(text)
    return path


def check_labels(shards: Path, tmp_path: Path) -> None:
    """The farm's shards carry every label; two DataLoader workers resample them into the batch, and
    they agree with each other: a labelled surface wherever the depth is valid, each instance's class
    (objects.json) where it is seen, unit normals facing the camera."""
    import torch

    from lenscope.train.config import TrainConfig
    from lenscope.train.trainer import build_stream

    scenes = {json.loads((tmp_path / "out" / "scenes" / s / "objects.json").read_text())["format"]
              for s in os.listdir(tmp_path / "out" / "scenes")}
    assert scenes == {"lenscope-objects/1"}
    cfg = TrainConfig.from_dict({"data": {"source": "shards", "shards": [str(shards)], "split": "train",
                                          "image_budget": 8, "num_workers": 2,
                                          "labels": ["normal", "semantic", "instance", "albedo"]}}, "labels.toml")
    batch = next(iter(build_stream(cfg, 0, 1)))
    views = lambda x: x if isinstance(x, list) else [x[:, i] for i in range(x.shape[1])]  # noqa: E731
    for b, meta in enumerate(batch.meta):
        objects = json.loads((tmp_path / "out" / "scenes" / meta["scene"] / "objects.json").read_text())["objects"]
        cls = torch.zeros(max([o["id"] for o in objects], default=0) + 1, dtype=torch.int64)
        for o in objects:
            cls[o["id"]] = o["class"]
        for mask, sem, ins, nrm, rays, alb in zip(*(views(getattr(batch, k)) for k in
                                                   ("mask", "semantic", "instance", "normal", "rays", "albedo"))):
            m = mask[b]
            assert (sem[b][m] > 0).float().mean() > 0.999
            seen = ins[b] > 0
            if seen.any():
                assert (cls[ins[b][seen]] == sem[b][seen]).float().mean() > 0.995
            n = nrm[b][m]
            assert torch.allclose(n.norm(dim=-1), torch.ones(len(n)), atol=1e-3)
            assert ((n * rays[b][m]).sum(-1) < 0).float().mean() > 0.99
            assert torch.isfinite(alb[b]).all() and float(alb[b].min()) >= 0.0


def test_farm_train_resume_infer_eval(tmp_path: Path) -> None:
    from lenscope.colour import to_display_srgb8
    from lenscope.shards.exr import read_exr
    from lenscope.train.engine.sampling_log import read_log

    scene_cfg = Path(__file__).parents[1] / "configs" / "scene_one_room.toml"
    farm = lenscope("farm", "--seeds", SEEDS, "--preset", "test", "--density", "sparse", "--out", "out",
                    "--config", str(scene_cfg), "--workers", "2", "--quiet", cwd=tmp_path)
    assert "dataset:" in farm.stdout
    shards = tmp_path / "out" / "shards"
    splits = json.loads((shards / "splits.json").read_text())["splits"]
    assert {k: len(v) for k, v in splits.items()} == {"train": 1, "val": 1, "test": 1}
    assert len(json.loads((shards / "manifest.json").read_text())["shards"]) == 3

    check_labels(shards, tmp_path)

    # four steps with two workers, interrupted after step 3 (its checkpoint lost), then resumed
    cfg = config(tmp_path, "runs/a")
    lenscope("train", str(cfg), "--max-steps", "3", "--no-progress", cwd=tmp_path)
    run = tmp_path / "runs" / "a"
    (run / "checkpoints" / "step_000000003.pt").unlink()  # a crash after step 3 logged its tuples
    (run / "checkpoints" / "step_000000003.pt.sha256").unlink(missing_ok=True)
    assert max(r["step"] for r in read_log(run / "sampling.jsonl")) == 3
    resumed = lenscope("train", str(cfg), "--no-progress", cwd=tmp_path)
    assert "resumed from" in resumed.stderr and "at step 2" in resumed.stderr
    ref_cfg = config(tmp_path, "runs/ref")
    lenscope("train", str(ref_cfg), "--no-progress", cwd=tmp_path)

    rows = [line.split(",") for line in (run / "log.csv").read_text().splitlines()]
    assert [int(r[0]) for r in rows[1:]] == [1, 2, 3, 4]
    assert all(math.isfinite(float(r[1])) for r in rows[1:])
    ckpt = run / "checkpoints" / "step_000000004.pt"
    assert ckpt.is_file()
    log = read_log(run / "sampling.jsonl")
    assert log == read_log(tmp_path / "runs" / "ref" / "sampling.jsonl")  # every tuple once, as uninterrupted
    assert {r["scene"] for r in log} == set(splits["train"])
    assert any(not r["fallback"] for r in log)  # one-room scenes give covisible tuples
    assert (run / "sampling.png").is_file() and (run / "loss.png").is_file()
    lenscope("stats", str(run / "sampling.jsonl"), "--png", "stats.png", cwd=tmp_path)

    # inference on the renders of the held-out scene, then the metrics
    (test_scene,) = splits["test"]
    scene = tmp_path / "out" / "scenes" / test_scene
    poses = json.loads((scene / "poses.json").read_text())["poses"]
    images = []
    for p in poses:
        rgb = read_exr(scene / "renders" / f"{p['index']:04d}" / "rgb.exr")
        img = to_display_srgb8(np.stack([rgb[c] for c in "RGB"], axis=-1))
        path = tmp_path / f"view{p['index']}.png"
        from PIL import Image

        Image.fromarray(img).save(path)
        images.append(str(path))
    lenscope("infer", *images, "--checkpoint", str(ckpt), "--out", "pred", "--bucket-scale", "0.25",
             "--id", f"scene_{test_scene}", cwd=tmp_path)
    ref = np.linalg.inv(np.array(poses[0]["c2w"]))
    gt = {"format": "lenscope-poses/1", "tuples": [{"id": f"scene_{test_scene}", "views": [
        {"image": Path(i).name, "c2w": (ref @ np.array(p["c2w"])).tolist()} for i, p in zip(images, poses)]}]}
    (tmp_path / "gt.json").write_text(json.dumps(gt))
    lenscope("eval", "pred/poses.json", "gt.json", "--out", "metrics.json", cwd=tmp_path)
    metrics = json.loads((tmp_path / "metrics.json").read_text())["pooled"]
    for key in ("RRA@30", "RTA@30", "mAA@30", "AUC@30"):
        assert 0.0 <= metrics[key] <= 1.0, key
    assert math.isfinite(metrics["ATE"])
