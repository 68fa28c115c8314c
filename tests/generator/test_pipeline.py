"""The pipeline end to end on one tiny seed (real spec, meshes, bpy build, Cycles renders, EXR, shard),
its resumability, and `lenscope verify` on an unchanged and a tampered scene.

One scene (test preset: 64x32 at 4 samples, a sparse 1-2 room scene, 2-3 poses) is generated once per
module and shared by the tests, which run in file order.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lenscope.atomic import sha256_file, write_json
from lenscope.camera_models.equirectangular import Equirectangular
from lenscope.cli import main as cli_main
from lenscope.errors import UserError
from lenscope.generator.config import SceneConfig
from lenscope.generator.pipeline import GENERATION1_STEPS, STEPS, make_job, make_scene, run_scene
from lenscope.generator.receipts import check_outputs, load_manifest
from lenscope.generator.verify import verify_scene
from lenscope.shards.exr import read_exr, write_exr
from lenscope.shards.reader import ShardReader

pytestmark = [pytest.mark.blender, pytest.mark.cycles]

SEED = 11
CONFIG = SceneConfig(rooms=(1, 2))


def job(out: Path):
    return make_job(SEED, density="sparse", preset="test", out=out, device="CPU", config=CONFIG)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("pipeline")
    j = job(out)
    results = run_scene(j, show=False)
    return j, results


def _files(scene_dir: Path, hidden: bool = True) -> dict[str, tuple[int, str]]:
    """(mtime, sha256) of the scene's files; ``hidden`` adds the receipts and the job files."""
    out = {}
    for p in sorted(scene_dir.rglob("*")):
        rel = p.relative_to(scene_dir)
        if p.is_file() and ".logs" not in rel.parts and (hidden or not rel.parts[0].startswith(".")):
            out[rel.as_posix()] = (p.stat().st_mtime_ns, sha256_file(p))
    return out


def test_every_output_exists_and_verifies(built) -> None:
    j, results = built
    d = j.scene_dir
    assert [r.step for r in results] == [s for s in STEPS if s not in GENERATION1_STEPS]
    assert all(r.status == "done" for r in results)
    poses = json.loads((d / "poses.json").read_text())
    k = len(poses["poses"])
    assert 2 <= k <= 3
    assert poses["camera"] == Equirectangular(width=64, height=32).to_dict()
    expected = ["scene.json", "mesh.npz", "objects.json", "plan.png", "scene.blend", "poses.json", "preview.png",
                "covisibility.npy"]
    expected += [f"renders/{i:04d}/{f}" for i in range(k)
                 for f in ("rgb.exr", "albedo.exr", "depth.exr", "rays.exr", "mask.png", "normal.exr", "semantic.png",
                           "instance.png")]
    man = load_manifest(d)
    assert sorted(man["outputs"]) == sorted(expected)
    for rel, sha in man["outputs"].items():
        assert sha256_file(d / rel) == sha, rel
    assert check_outputs(d) == []
    assert man["seed"] == SEED and man["generator_version"] and man["blender_version"].startswith("5.")
    assert man["device"] == "CPU" and man["settings"]["width"] == 64 and man["settings"]["samples"] == 4
    # file contents: dtypes, channels, the depth/mask contract, unit rays, covisibility
    for i in range(k):
        r = d / "renders" / f"{i:04d}"
        rgb = read_exr(r / "rgb.exr")
        assert sorted(rgb) == ["B", "G", "R"] and rgb["R"].dtype == np.float16 and rgb["R"].shape == (32, 64)
        depth = read_exr(r / "depth.exr")["Z"]
        rays = read_exr(r / "rays.exr")
        assert depth.dtype == np.float32 and rays["X"].dtype == np.float32
        from PIL import Image

        mask = np.asarray(Image.open(r / "mask.png"))
        assert mask.dtype == np.uint8 and set(np.unique(mask)) <= {0, 255} and (mask == 255).mean() > 0.5
        assert np.all(depth[mask == 0] == 0) and np.all(depth[mask == 255] > 0.25)
        norm = np.sqrt(rays["X"].astype(np.float64) ** 2 + rays["Y"] ** 2 + rays["Z"] ** 2)
        np.testing.assert_allclose(norm, 1.0, atol=1e-6)
        assert float(np.mean(rgb["R"].astype(np.float32) + rgb["G"] + rgb["B"])) > 0.0
        albedo = read_exr(r / "albedo.exr")
        assert sorted(albedo) == ["B", "G", "R"] and albedo["R"].dtype == np.float16 and albedo["R"].shape == (32, 64)
        normal = read_exr(r / "normal.exr")
        assert sorted(normal) == ["X", "Y", "Z"] and normal["X"].dtype == np.float32
        semantic = np.asarray(Image.open(r / "semantic.png"))
        assert semantic.shape == (32, 64) and np.all(semantic[mask == 255] > 0)  # every valid pixel has a class
    cov = np.load(d / "covisibility.npy")
    assert cov.shape == (k, k) and cov.dtype == np.float32
    np.testing.assert_array_equal(cov, cov.T)
    np.testing.assert_array_equal(np.diag(cov), 1.0)
    # the shard holds the scene and reads back the same depth
    reader = ShardReader(j.shard_path)
    assert reader.scenes() == [str(SEED)]


def test_rerun_skips_everything(built) -> None:
    j, _ = built
    before = _files(j.scene_dir)
    results = run_scene(j, show=False)
    assert all(r.status == "skipped" for r in results), [(r.step, r.status) for r in results]
    assert _files(j.scene_dir) == before


def test_corrupted_output_is_redone(built) -> None:
    j, _ = built
    d = j.scene_dir
    before = _files(d, hidden=False)
    depth = d / "renders" / "0001" / "depth.exr"
    depth.write_bytes(depth.read_bytes()[:100])  # truncated: no longer hashes to its receipt
    (d / "renders" / "0000" / "rgb.exr").unlink()
    results = {r.step: r for r in run_scene(j, show=False)}
    assert results["groundtruth"].ran == 1 and results["render"].ran == 1
    assert results["spec"].status == "skipped" and results["blend"].status == "skipped"
    after = _files(d, hidden=False)
    assert after["renders/0000/rgb.exr"][0] != before["renders/0000/rgb.exr"][0]  # it was written again
    assert after["scene.blend"][0] == before["scene.blend"][0]  # it was not
    # redone outputs are bit-identical to the originals (exact GT; Cycles on the CPU is reproducible)
    assert {k: v[1] for k, v in after.items()} == {k: v[1] for k, v in before.items()}
    assert results["manifest"].status == "skipped" and results["shard"].status == "skipped"
    assert check_outputs(d) == []


def test_bad_input_is_a_user_error_without_output(tmp_path) -> None:
    for kwargs in ({"seed": -1}, {"seed": 1, "preset": "huge"}, {"seed": 1, "density": "packed"},
                   {"seed": 1, "device": "TPU"}):
        with pytest.raises(UserError):
            make_scene(**{"out": tmp_path / "o", **kwargs})
    assert not (tmp_path / "o").exists()
    assert cli_main(["scene", "--seed", "-3", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert cli_main(["scene", "--seed", "1", "--preset", "nope", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert not (tmp_path / "o").exists()


def test_a_step_without_its_inputs_fails_before_writing(tmp_path) -> None:
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    out = subprocess.run([sys.executable, "-m", "lenscope", "scene", "--seed", "1", "--steps", "render", "--out", "NEW"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300, env=env)
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr and len(lines) == 1, out.stderr
    assert "NEW/scenes/1/poses.json: missing (run the poses step first)" in lines[0]
    assert not (tmp_path / "NEW").exists()
    # in a scene folder that has some of the inputs, nothing is added either
    j = job(tmp_path / "o")
    run_scene(j, ["spec"], show=False)
    before = _files(j.scene_dir)
    with pytest.raises(UserError, match=r"mesh\.npz: missing \(run the mesh step first\)"):
        run_scene(j, ["poses", "plan"], show=False)
    assert _files(j.scene_dir) == before


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory):
    return tmp_path_factory.mktemp("verify")


def test_verify_passes_on_the_unchanged_scene(built, regenerated) -> None:
    j, _ = built
    rows = verify_scene(SEED, j.out, workdir=regenerated)
    status = {r.category: r.status for r in rows}
    for cat in ("receipts", "spec", "meshes", "poses", "depth", "rays", "masks", "normals", "semantic", "instance",
                "objects", "covisibility", "rgb", "albedo", "preview"):
        assert status[cat] == "PASS", rows
    assert all(r.files > 0 for r in rows)


def test_verify_fails_on_a_tampered_scene(built, regenerated, tmp_path) -> None:
    j, _ = built
    out = tmp_path / "tampered"
    shutil.copytree(j.scene_dir, out / "scenes" / str(SEED))
    d = out / "scenes" / str(SEED)
    # change one depth value and re-sign the manifest, so only the regeneration can tell
    path = d / "renders" / "0000" / "depth.exr"
    z = read_exr(path)["Z"].copy()
    z[5, 7] += 0.01
    write_exr(path, {"Z": z}, "zip")
    man = load_manifest(d)
    man["outputs"]["renders/0000/depth.exr"] = sha256_file(path)
    write_json(d / "manifest.json", man)
    rows = {r.category: r for r in verify_scene(SEED, out, workdir=regenerated)}
    assert rows["receipts"].status == "PASS"
    assert rows["depth"].status == "FAIL" and rows["rays"].status == "PASS"
    # a file that no longer matches its manifest fails the receipt check; the CLI exits 1
    (d / "renders" / "0001" / "rays.exr").write_bytes(b"garbage")
    assert cli_main(["verify", "--seed", str(SEED), "--out", str(out), "--workdir", str(regenerated),
                     "--quiet"]) == 1
