"""The paper's reproducibility check at a CPU-sized preset (`make pipeline-check`, part of `make test`).

One seed goes through the whole engine with real parts: the generator builds the scene, Blender
and Cycles render it, the exact ground truth and the offline covisibility are computed, the shard is
written; then `lenscope verify` regenerates the scene and finds it bit-identical, one
covisibility-checked tuple is drawn from the shard, and ten optimiser steps of the tiny model run on
batches streamed from it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from lenscope.generator.pipeline import make_job, run_scene
from lenscope.generator.poses import PoseConfig
from lenscope.generator.presets import RenderSettings

pytestmark = [pytest.mark.blender, pytest.mark.cycles, pytest.mark.slow]

SEED = 11
#: CPU-sized: 256x128 panoramas at 8 samples, denoised, 4 poses
SETTINGS = RenderSettings(width=256, height=128, samples=8, denoise=True, device="CPU")
POSES = PoseConfig(min_count=4, max_count=4)


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    out = tmp_path_factory.mktemp("pipeline")
    job = make_job(SEED, density="sparse", preset="test", out=out, settings=SETTINGS, poses=POSES)
    results = run_scene(job, show=False)
    assert [r.status for r in results].count("failed") == 0
    return out, job.shard_path


def test_scene_is_complete_and_reproducible(scene: tuple[Path, Path]) -> None:
    from lenscope.generator.verify import verify_scene

    out, shard = scene
    scene_dir = out / "scenes" / str(SEED)
    for name in ("scene.json", "mesh.npz", "scene.blend", "plan.png", "preview.png", "poses.json",
                 "covisibility.npy", "manifest.json"):
        assert (scene_dir / name).is_file(), name
    assert shard.is_file()
    rows = verify_scene(SEED, out)
    assert not [r for r in rows if r.status == "FAIL"], rows
    passed = {r.category for r in rows if r.status == "PASS"}
    assert {"spec", "meshes", "poses", "depth", "rays", "masks", "covisibility", "rgb"} <= passed, rows


def test_tuple_and_ten_training_steps(scene: tuple[Path, Path], tmp_path: Path) -> None:
    from lenscope.shards.reader import ShardReader
    from lenscope.train.config import TrainConfig
    from lenscope.train.engine.tuples import TupleConfig, make_tuple
    from lenscope.train.trainer import Trainer

    _, shard = scene
    reader = ShardReader(shard)
    (key,) = reader.scenes()
    cov = reader.covisibility(key)
    assert cov.shape == (4, 4) and np.allclose(cov, cov.T) and np.all((cov >= 0) & (cov <= 1))

    config = TupleConfig(long_side=112, check_long_side=96)
    views, record = make_tuple(reader, key, np.random.default_rng(SEED), config, K=2, bucket=(56, 112))
    assert len(views) == 2 and record["K"] == 2
    c = np.asarray(record["covisibility"])
    if not record["fallback"]:  # a kept augmented tuple passed the online check at 0.25
        assert c[0, 1] > config.edge
    for v in views:
        assert v["mask"].any()
        assert np.isfinite(v["depth"][v["mask"]]).all() and (v["depth"][v["mask"]] > 0).all()
        assert np.allclose(np.linalg.norm(v["rays"], axis=-1), 1.0, atol=1e-4)

    torch.set_num_threads(1)
    cfg = TrainConfig.from_dict({
        "model": {"preset": "tiny"},
        "data": {"source": "shards", "shards": [str(shard)],
                 "image_budget": 4, "k_max": 4, "bucket_long_side": 112,
                 "options": {"tuple": {"long_side": 112}}},
        "optim": {"lr": 1e-3, "encoder_lr": 1e-4, "epochs": 1, "steps_per_epoch": 10},
        "run": {"out_dir": str(tmp_path / "run"), "seed": 0, "checkpoint_every": 10, "log_every": 1},
    })
    trainer = Trainer(cfg, progress=False)
    before = [p.detach().clone() for p in trainer.model.parameters()]
    losses = [row["loss"] for row in trainer.fit(10)]
    assert trainer.step == 10
    assert len(losses) == 10 and all(np.isfinite(losses))
    changed = sum(not torch.equal(a, b) for a, b in zip(before, trainer.model.parameters()))
    assert changed > 0


def test_detector_on_views_of_the_projects_own_renders(scene: tuple[Path, Path]) -> None:
    """Appendix C's detector on 240 views resampled from the rendered panoramas of the scene above.

    Panoramas are upright as at inference (random yaw, tilt and roll up to 3 degrees) and get a
    random aspect squeeze (2:1, 1:1, 16:9, 3:1); pinhole and circular fisheye views get random FoVs
    and orientations. The thresholds are the paper's; the counts are reported (docs/training.md)
    and bounded here.
    """
    import cv2

    from lenscope.camera_models import Equirectangular, Fisheye624, Pinhole
    from lenscope.camera_models.rotations import axis_angle, random_rotation
    from lenscope.colour import to_display_srgb
    from lenscope.shards.reader import ShardReader
    from lenscope.train.detector import detect_panorama
    from lenscope.train.engine.optics import auto_exposure_ev
    from lenscope.train.engine.resample import prepare_panorama, resample

    _, shard = scene
    reader = ShardReader(shard)
    (key,) = reader.scenes()
    data = reader.read(key, list(range(4)), modalities=("rgb",), level=0)
    rng = np.random.default_rng(2024)
    misses = false_alarms = n_pano = n_other = seam_fails = 0
    for k in range(4):
        pano = prepare_panorama(rgb=data["rgb"][k])
        for i in range(60):
            kind = ("equirect", "pinhole", "fisheye")[i % 3]
            R = random_rotation(rng)
            if kind == "equirect":
                tilt = axis_angle(rng.normal(size=3), np.radians(float(rng.uniform(0, 3))))
                R = axis_angle(np.array([0.0, 1.0, 0.0]), float(rng.uniform(-np.pi, np.pi))) @ tilt
                cam = Equirectangular(256, 128)
            elif kind == "pinhole":
                cam = Pinhole.from_fov(float(rng.uniform(50, 100)), 160, 120)
            else:
                cam = Fisheye624.from_fov(float(rng.uniform(120, 200)), 128, 128)
            view = resample(pano, cam, R)
            rgb = np.where(view["valid"][..., None], view["rgb"], 0.0).astype(np.float32)
            img = to_display_srgb(rgb, auto_exposure_ev(rgb, view["valid"]))
            if kind == "equirect":
                w = int(128 * (2.0, 1.0, 16 / 9, 3.0)[int(rng.integers(4))])
                det = detect_panorama(cv2.resize(img, (w, 128), interpolation=cv2.INTER_AREA))
                n_pano += 1
                misses += not det.is_pano
                seam_fails += det.rho_seam >= 3.0 or det.eta < 0.5
            else:
                n_other += 1
                false_alarms += detect_panorama(img).is_pano
    print(f"detector on own renders: {misses}/{n_pano} panoramas missed ({seam_fails} by the seam cue or "
          f"the guard), {false_alarms}/{n_other} pinhole/fisheye views flagged")
    assert n_pano == 80 and n_other == 160
    assert seam_fails <= 4, f"{seam_fails} panoramas failed the seam cue or the guard"
    assert false_alarms <= 3, f"{false_alarms} of {n_other} pinhole/fisheye views flagged"
    # The pole cue misses panoramas whose nadir sees a high-contrast floor (marble veins)
    # under plain walls, as two of this scene's four poses do (docs/training.md, Detector).
    assert misses <= 48, f"{misses} of {n_pano} panoramas missed"
