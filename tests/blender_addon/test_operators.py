"""The add-on's operators, run headless in one bpy session (conftest.addon_run), checked on their outputs."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from lenscope.shards import ShardReader
from lenscope.shards.exr import read_exr

pytestmark = [pytest.mark.blender, pytest.mark.cycles]

CV_TO_BLENDER = np.diag([1.0, -1.0, -1.0, 1.0])
OPERATORS = ["generate", "look_through", "place_poses", "render_poses", "reroll", "write_shard"]


def poses_of(run) -> np.ndarray:
    record = json.loads((run.scene_dir / "poses.json").read_text())
    return np.array([p["c2w"] for p in record["poses"]], dtype=np.float64)


def test_register_unregister_twice(addon_run):
    cycles = addon_run.report["cycles"]
    assert len(cycles) == 2
    for cycle in cycles:
        reg, unreg = cycle["registered"], cycle["unregistered"]
        assert all(reg["classes"].values()), reg["classes"]
        assert not any(unreg["classes"].values()), unreg["classes"]
        assert reg["scene_prop"] and not unreg["scene_prop"]
        assert set(OPERATORS) <= set(reg["ops"])
    final = addon_run.report["after_unregister"]
    assert not any(final["classes"].values()) and not final["scene_prop"]


def test_defaults_and_errors_are_reported(addon_run):
    r = addon_run.report
    assert r["defaults"] == {"seed": 0, "density": "dense", "rooms": 0, "preset": "preview"}
    expected = {"place_before_generate": "scene folder", "render_before_generate": "scene folder",
                "look_without_pose": "select a pose marker", "bad_texture_library": "texture library",
                "render_other_preset": "press Generate scene again",
                "shard_before_render": "press Render poses first",
                "shard_other_rooms": "press Generate scene again"}
    for name, words in expected.items():
        res = r["errors"][name]
        assert res["result"] == ["CANCELLED"], (name, res)
        assert words in res["error"], (name, res)
        assert len(res["error"].strip().splitlines()) == 1, res["error"]


def test_textures_setting_changes_the_scene(addon_run):
    t = addon_run.report["textures"]
    assert t["default"] is True
    on, off = t["on"], t["off"]
    assert on["probability"] > 0 and on["texture_root"].endswith("textures") and on["textured"] > 0
    assert off["finishes"] > 0  # the procedural finishes need no library: they stay
    assert {k: off[k] for k in ("probability", "texture_root", "textured")} == \
        {"probability": 0.0, "texture_root": None, "textured": 0}


def test_reroll_is_deterministic(addon_run):
    start, first, second = addon_run.report["reroll"]
    assert start == addon_run.seed
    assert first == int(np.random.SeedSequence(addon_run.seed).generate_state(1)[0] % 2**31)
    assert second == int(np.random.SeedSequence(first).generate_state(1)[0] % 2**31)
    assert len({start, first, second}) == 3 and all(0 <= s < 2**31 for s in (first, second))


def test_generate_appends_the_scene(addon_run):
    r = addon_run.report
    assert r["generate"]["result"] == ["FINISHED"]
    assert r["scene_dir"] == str(addon_run.scene_dir)
    assert r["kept_objects"] == r["before_objects"]  # the user's own objects stay
    assert r["children"] == ["architecture", "furniture", "lights"]
    assert r["world"] == "LenscopeWorld"
    # every mesh object of mesh.npz, with the vertices its faces use
    with np.load(addon_run.scene_dir / "mesh.npz") as z:
        faces, table = z["faces"], json.loads(str(np.asarray(z["objects"]).ravel()[0]))
    expected = {row["name"]: len(np.unique(faces[row["face_start"]:row["face_start"] + row["face_count"]]))
                for row in table if row["face_count"] > 0}
    meshes = {name: v for name, (kind, v, _) in r["current"].items() if kind == "MESH"}
    assert meshes == expected
    spec = json.loads((addon_run.scene_dir / "scene.json").read_text())
    lights = [name for name, (kind, _, _) in r["current"].items() if kind == "LIGHT"]
    assert len(lights) >= len(spec["lights"]) >= 1


def test_generate_again_replaces_the_collection(addon_run):
    r = addon_run.report
    assert r["generate_again"]["result"] == ["FINISHED"]
    assert r["current_again"] == r["current"]
    assert r["counts_second"] == r["counts_first"]  # nothing left behind, nothing duplicated
    assert not [n for n in r["current_again"] if "." in n]


def test_place_poses_one_empty_per_pose(addon_run):
    r = addon_run.report
    c2w = poses_of(addon_run)
    assert r["place"]["result"] == ["FINISHED"]
    assert r["pose_collections"] == ["Lenscope Poses"]  # a rerun replaced it
    empties = r["empties"]
    assert [e["pose"] for e in empties] == list(range(len(c2w))) and len(c2w) >= 2
    for e, m in zip(empties, c2w):
        assert e["type"] == "EMPTY" and e["display"] == "ARROWS"
        np.testing.assert_allclose(np.array(e["matrix"]), m @ CV_TO_BLENDER, atol=1e-5)


def test_look_through_sets_an_equirectangular_camera(addon_run):
    r = addon_run.report
    assert r["look"]["result"] == ["FINISHED"]
    cam = r["camera"]
    assert (cam["type"], cam["panorama"], cam["engine"]) == ("PANO", "EQUIRECTANGULAR", "CYCLES")
    c2w = poses_of(addon_run)[cam["pose"]]
    m = np.array(cam["matrix"])
    np.testing.assert_allclose(m, c2w @ CV_TO_BLENDER, atol=1e-5)
    np.testing.assert_allclose(-m[:3, 2], c2w[:3, 2], atol=1e-5)  # Blender looks along -Z = OpenCV +z


def test_cancel_stops_the_child_and_its_group(addon_run):
    c = addon_run.report["cancel"]
    assert c["cancelled"] and c["rc"] != 0 and not c["group_alive"]


def test_render_poses_writes_every_pose(addon_run):
    r = addon_run.report
    assert r["render"]["result"] == ["FINISHED"]
    assert r["render_progress"] == 1.0
    assert r["progress_monotone"] and r["progress_trace"][-1] == 1.0
    assert any(0.0 < f < 1.0 for f in r["progress_trace"])  # parsed from the child's bars on the way
    for k in range(len(poses_of(addon_run))):
        d = addon_run.scene_dir / "renders" / f"{k:04d}"
        rgb = read_exr(d / "rgb.exr")
        assert sorted(rgb) == ["B", "G", "R"] and rgb["R"].shape == (32, 64)
        img = np.stack([rgb[c] for c in "RGB"], -1).astype(np.float32)
        assert np.isfinite(img).all() and img.max() > 0
        depth = read_exr(d / "depth.exr")["Z"]
        assert depth.shape == (32, 64) and depth.max() > 0
        assert (d / "rays.exr").is_file() and (d / "mask.png").is_file()
    assert (addon_run.scene_dir / "preview.png").is_file()
    # a second render through invoke (headless: synchronous) finds every pose done and rewrites nothing
    assert r["render_invoke"]["result"] == ["FINISHED"] and r["render_invoke_rewrote"] == []


def test_manifest_has_every_required_key(addon_run):
    manifest = json.loads((addon_run.scene_dir / "manifest.json").read_text())
    for key in ("generator_version", "blender_version", "device", "seed", "settings", "outputs"):
        assert key in manifest, key
    assert manifest["seed"] == addon_run.seed and manifest["density"] == "sparse" and manifest["preset"] == "test"
    assert manifest["settings"]["width"] == 64 and manifest["settings"]["samples"] == 4
    assert manifest["scene_config"]["rooms"] == [1, 1]
    assert manifest["blender_version"].startswith(("4.", "5.")) and manifest["device"]
    files = sorted(p.relative_to(addon_run.scene_dir).as_posix() for p in addon_run.scene_dir.rglob("*")
                   if p.is_file() and p.name != "manifest.json"
                   and not any(part.startswith(".") for part in p.relative_to(addon_run.scene_dir).parts))
    assert sorted(manifest["outputs"]) == files
    for rel in ("scene.json", "mesh.npz", "scene.blend", "poses.json", "covisibility.npy", "preview.png",
                "renders/0000/rgb.exr", "renders/0000/depth.exr"):
        assert rel in manifest["outputs"], rel
    for rel, sha in manifest["outputs"].items():
        assert hashlib.sha256((addon_run.scene_dir / rel).read_bytes()).hexdigest() == sha, rel


def test_write_shard_opens_with_the_reader(addon_run):
    r = addon_run.report
    assert r["write_shard"]["result"] == ["FINISHED"]
    shard = addon_run.out / "shards" / f"scene-{addon_run.seed}.tar"
    assert r["shard_path"] == str(shard) and shard.is_file()
    c2w = poses_of(addon_run)
    k = len(c2w)
    assert r["shard"]["scenes"] == [str(addon_run.seed)] and r["shard"]["covisibility_shape"] == [k, k]
    np.testing.assert_allclose(np.array(r["shard"]["poses"]), c2w, atol=1e-6)
    assert r["shard"]["shapes"]["rgb"] == [1, 32, 64, 3] and r["shard"]["rgb_mean"] > 0
    with ShardReader(shard) as reader:  # and in this process too
        np.testing.assert_array_equal(reader.covisibility(str(addon_run.seed)),
                                      np.load(addon_run.scene_dir / "covisibility.npy"))


def test_overlay_segments_follow_the_covisibility(addon_run):
    r = addon_run.report
    cov = np.load(addon_run.scene_dir / "covisibility.npy")
    pairs = [(k, l) for k in range(len(cov)) for l in range(k + 1, len(cov)) if cov[k, l] >= 0.40]
    segments = r["overlay_segments"]
    assert len(segments) == len(pairs)
    pos = np.array(r["pose_positions"])
    for (k, l), (p, q, width) in zip(pairs, segments):
        np.testing.assert_allclose(p, pos[k])
        np.testing.assert_allclose(q, pos[l])
        assert width == pytest.approx(1.0 + 5.0 * (float(cov[k, l]) - 0.40) / 0.60)
        assert 1.0 <= width <= 6.0
    np.testing.assert_allclose(pos, poses_of(addon_run)[:, :3, 3], atol=1e-5)
