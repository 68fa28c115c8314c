"""A first-generation scene end to end (`lenscope scene --generation 1`, test preset): the views'
plan, their exact ground truth, their Cycles renders, the contact sheet, resumability, `lenscope
verify` and the shard that carries them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lenscope import scene_folder as sf
from lenscope.atomic import sha256_file
from lenscope.camera_models import camera_from_dict
from lenscope.cli import main as cli_main
from lenscope.errors import UserError
from lenscope.generator.config import SceneConfig
from lenscope.generator.pipeline import STEPS, make_job, run_scene
from lenscope.generator.receipts import check_outputs, load_manifest
from lenscope.shards.exr import read_exr
from lenscope.shards.reader import ShardReader

SEED = 4
CONFIG = SceneConfig(rooms=(1, 1))


def job(out: Path):
    return make_job(SEED, density="sparse", preset="test", out=out, device="CPU", config=CONFIG, generation=1)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("gen1")
    j = job(out)
    return j, run_scene(j, show=False)


@pytest.mark.blender
@pytest.mark.cycles
def test_pack_layout_and_exact_ground_truth(built):
    j, results = built
    d = j.scene_dir
    assert [r.step for r in results] == list(STEPS) and all(r.status == "done" for r in results)
    doc = json.loads((d / "views.json").read_text())
    k = len(json.loads((d / "poses.json").read_text())["poses"])
    views = doc["views"]
    assert len(views) == 7 * k and doc["config"] == j.views.to_dict()
    outputs = load_manifest(d)["outputs"]
    covered = []
    for v in views:
        rel = sf.view_dir(v["pose"], v["name"])
        for f in ("rgb.exr", "albedo.exr", "depth.exr", "rays.exr", "mask.png", "normal.exr", "semantic.png",
                  "instance.png", "camera.json"):
            assert f"{rel}/{f}" in outputs, (rel, f)
        cam_doc = json.loads((d / rel / "camera.json").read_text())
        assert cam_doc == {"camera": v["camera"], "c2w": v["c2w"]}
        cam = camera_from_dict(cam_doc["camera"])
        rgb = read_exr(d / rel / "rgb.exr")
        depth = read_exr(d / rel / "depth.exr")["Z"]
        rays = read_exr(d / rel / "rays.exr")
        assert rgb["R"].shape == depth.shape == (cam.height, cam.width) and rgb["R"].dtype == np.float16
        assert read_exr(d / rel / "albedo.exr")["R"].shape == read_exr(d / rel / "normal.exr")["X"].shape == depth.shape
        grid, valid = cam.ray_grid()
        got = np.stack([rays["X"], rays["Y"], rays["Z"]], -1)
        np.testing.assert_allclose(got[valid], grid[valid], atol=1e-6)
        from PIL import Image

        mask = np.asarray(Image.open(d / rel / "mask.png")) > 127
        assert not mask[~valid].any() and np.all(depth[mask] > 0) and np.all(depth[~mask] == 0)
        covered.append(mask[valid].mean())
    assert np.mean(covered) > 0.6  # most view pixels see a solid surface (glass and open doors do not)
    assert (d / "contact.png").stat().st_size > 1000 and check_outputs(d) == []
    assert load_manifest(d)["generation"] == 1


@pytest.mark.blender
@pytest.mark.cycles
def test_second_run_redoes_nothing_and_a_lost_view_is_rendered_again(built):
    j, _ = built
    again = run_scene(j, show=False)
    assert all(r.status == "skipped" for r in again if r.step != "manifest")
    d = j.scene_dir
    views = json.loads((d / "views.json").read_text())["views"]
    lost = d / sf.view_dir(views[3]["pose"], views[3]["name"]) / "rgb.exr"
    before = sha256_file(lost)
    lost.unlink()
    res = {r.step: r for r in run_scene(j, show=False)}
    assert res["render"].status in ("partial", "done") and res["groundtruth"].status == "skipped"
    assert sha256_file(lost) == before  # Cycles with a fixed seed: the same bytes


@pytest.mark.blender
@pytest.mark.cycles
def test_verify_regenerates_the_pack_and_the_shard_carries_it(built, tmp_path):
    j, _ = built
    rc = cli_main(["verify", "--seed", str(SEED), "--out", str(j.out), "--workdir", str(tmp_path / "regen"),
                   "--quiet"])
    assert rc == 0
    regen = tmp_path / "regen" / "scenes" / str(SEED)
    for rel in ("views.json", "renders/0000/views/fisheye1/depth.exr", "renders/0000/views/pinhole0/rgb.exr"):
        assert sha256_file(regen / rel) == sha256_file(j.scene_dir / rel), rel
    with ShardReader(j.shard_path) as r:
        scene = r.scenes()[0]
        meta = r.metadata(scene)
        views = r.views(scene)
        assert meta["generation"] == 1 and len(views) == 7 * len(meta["poses"])
        cov = r.view_covisibility(scene)
        assert cov.shape == (len(views), len(views)) and np.allclose(np.diag(cov), 1.0)
        arr = r.read_views(scene, [0, len(views) - 1], ("rgb", "depth", "mask", "rays"))
        for a, v in zip(range(2), (views[0], views[-1])):
            src = j.scene_dir / sf.view_dir(v["pose"], v["name"])
            np.testing.assert_array_equal(arr["depth"][a], read_exr(src / "depth.exr")["Z"])


def test_generation_is_checked():
    with pytest.raises(UserError, match="generation: expected 1 or 2"):
        make_job(1, preset="test", generation=3)


@pytest.mark.blender
@pytest.mark.cycles
def test_every_output_is_a_name_of_the_scene_folder_layout(built):

    j, _ = built
    top = {sf.SPEC, sf.MESH, sf.OBJECTS, sf.BLEND, sf.PLAN, sf.PREVIEW, sf.CONTACT, sf.POSES, sf.VIEWS,
           sf.COVISIBILITY}
    views = json.loads((j.scene_dir / sf.VIEWS).read_text())["views"]
    k = len(json.loads((j.scene_dir / sf.POSES).read_text())["poses"])
    per = {sf.RGB, sf.ALBEDO, *sf.GROUND_TRUTH, *sf.LABELS}
    expected = top | {f"{sf.pose_dir(i)}/{n}" for i in range(k) for n in per}
    expected |= {f"{sf.view_dir(v['pose'], v['name'])}/{n}" for v in views for n in per | {sf.CAMERA}}
    assert set(load_manifest(j.scene_dir)["outputs"]) == expected


def test_a_pack_step_without_its_views_is_a_clear_error(tmp_path):
    j = job(tmp_path)
    run_scene(j, ["spec", "mesh", "poses"], show=False)
    with pytest.raises(UserError, match="views.json: missing"):
        run_scene(j, ["groundtruth"], show=False)
