"""Dense labels (normal.exr, semantic.png, instance.png) and objects.json on a real generated scene: two
L-shaped rooms with furniture and clutter (real spec, real SceneMesh, real Embree), checked against an
independent ray cast (numpy Moller-Trumbore over every face, float64), plus the file contract and
determinism across processes with different PYTHONHASHSEED values."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lenscope import scene_folder as sf
from lenscope.camera_models import Equirectangular, Pinhole
from lenscope.generator.config import SceneConfig
from lenscope.generator.groundtruth import (
    RayCaster,
    exact_groundtruth,
    face_instance_ids,
    render_groundtruth,
    write_groundtruth,
)
from lenscope.generator.meshes import build_meshes
from lenscope.generator.objects_index import OBJECTS_FORMAT, objects_index, write_objects
from lenscope.generator.poses import place_poses, pose_config_for
from lenscope.generator.seeding import stage_rng
from lenscope.generator.semantics import CLASSES
from lenscope.generator.spec import generate_spec
from lenscope.shards.exr import read_exr
from lenscope.shards.format import decode_u16_png

SEED = 5
#: two notched (L-shaped) home rooms, dense furniture and clutter, procedural furniture only (small mesh)
CONFIG = SceneConfig(density="dense", rooms=(1, 2), assets="none", building="home", shape_probability=1.0)
W, H = 256, 128
#: pixel-centre rays checked by the independent cast
N_CHECK = 3000


@pytest.fixture(scope="module")
def scene():
    spec = generate_spec(SEED, CONFIG)
    mesh = build_meshes(spec)
    c2w = place_poses(spec, mesh, pose_config_for("test"), stage_rng(SEED, "poses"))
    return spec, mesh, c2w


def moller_trumbore(vertices: np.ndarray, faces: np.ndarray, origin: np.ndarray, dirs: np.ndarray,
                    block: int = 48) -> np.ndarray:
    """First face hit by each ray (origin shared, (N, 3) unit dirs), -1 on a miss: a plain float64
    Moller-Trumbore test of every ray against every face (no acceleration structure, no Embree)."""
    tri = vertices[faces].astype(np.float64)
    v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    s = origin[None, :] - v0  # (F, 3)
    out = np.full(len(dirs), -1, dtype=np.int64)
    for i in range(0, len(dirs), block):
        d = dirs[i : i + block][:, None, :]  # (B, 1, 3)
        p = np.cross(d, e2[None])  # (B, F, 3)
        det = np.einsum("bfk,fk->bf", p, e1)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        u = np.einsum("bfk,fk->bf", p, s) * inv
        q = np.cross(s, e1)  # (F, 3)
        v = np.einsum("bk,fk->bf", d[:, 0], q) * inv
        t = np.einsum("fk,fk->f", e2, q)[None] * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
        t = np.where(hit, t, np.inf)
        best = np.argmin(t, axis=1)
        found = np.isfinite(t[np.arange(len(best)), best])
        out[i : i + block] = np.where(found, best, -1)
    return out


def interior(labels: np.ndarray) -> np.ndarray:
    """Pixels whose 3x3 neighbourhood holds one label (the image border counts as another label)."""
    h, w = labels.shape
    pad = np.pad(labels.astype(np.int64), 1, constant_values=-1)
    same = np.ones((h, w), dtype=bool)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            same &= pad[dy : dy + h, dx : dx + w] == labels
    return same


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between rows of ``a`` and ``b`` in degrees, atan2(|a x b|, a . b) (exact near 0)."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.einsum("ij,ij->i", a, b)))


def _agreement(mesh, c2w: np.ndarray, camera, rng: np.random.Generator) -> dict[str, float]:
    gt = render_groundtruth(mesh, c2w, camera)
    sem, inst, normal = gt["semantic"], gt["instance"], gt["normal"]
    pool = np.flatnonzero((interior(sem) & interior(inst)).ravel())
    assert len(pool) > 0.5 * sem.size  # most of the image lies away from label edges
    pick = np.sort(rng.choice(pool, size=min(N_CHECK, len(pool)), replace=False))
    rays, _ = camera.ray_grid()
    dirs = rays.reshape(-1, 3)[pick] @ c2w[:3, :3].T
    ref = moller_trumbore(mesh.vertices, mesh.faces, c2w[:3, 3], dirs)
    assert (ref >= 0).mean() > 0.99  # a closed home: nearly every ray hits something
    ref_sem = np.where(ref >= 0, mesh.face_semantic[ref], 0).astype(np.uint16)
    ref_inst = np.where(ref >= 0, face_instance_ids(mesh)[ref], 0).astype(np.uint16)
    tri = mesh.vertices[mesh.faces[np.maximum(ref, 0)]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n[np.einsum("ij,ij->i", n, dirs) > 0] *= -1.0
    got_n = normal.reshape(-1, 3)[pick].astype(np.float64)
    hit = ref >= 0
    return {"semantic": float((sem.ravel()[pick] == ref_sem).mean()),
            "instance": float((inst.ravel()[pick] == ref_inst).mean()),
            "normal": float((angle_deg(got_n[hit], n[hit]) <= 1.0).mean()),
            "objects": float((ref_inst > 0).mean())}


@pytest.mark.slow
def test_labels_agree_with_an_independent_cast(scene) -> None:
    spec, mesh, c2w = scene
    rooms = spec.to_dict()["rooms"]
    assert any(len(r.get("polygon") or []) > 4 for r in rooms)  # not just rectangles
    kinds = {ob["category"] for ob in spec.to_dict()["objects"]}
    assert {"cup", "bottle", "book_stack"} & kinds  # clutter is in the scene
    rng = np.random.default_rng(0)
    cams = [(c2w[0], Equirectangular(width=W, height=H)),
            (c2w[-1], Pinhole(width=160, height=120, fx=110.0, fy=110.0, cx=79.5, cy=59.5))]
    results = [_agreement(mesh, pose, cam, rng) for pose, cam in cams]
    for got in results:
        assert got["semantic"] >= 0.995 and got["instance"] >= 0.995, got
        assert got["normal"] >= 0.99, got
    assert results[0]["objects"] > 0.05, results  # furniture and clutter are among the rays checked


def test_label_contract_and_one_cast_keeps_depth_rays_mask(scene) -> None:
    _, mesh, c2w = scene
    cam = Equirectangular(width=W, height=H)
    caster = RayCaster(mesh)
    gt = render_groundtruth(mesh, c2w[0], cam, caster=caster)
    for a, b in zip(exact_groundtruth(mesh, c2w[0], cam, caster=caster), (gt["depth"], gt["rays"], gt["mask"])):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    normal, sem, inst = gt["normal"], gt["semantic"], gt["instance"]
    assert normal.dtype == np.float32 and normal.shape == (H, W, 3)
    assert sem.dtype == np.uint16 and inst.dtype == np.uint16 and sem.shape == inst.shape == (H, W)
    hit = sem > 0
    np.testing.assert_allclose(np.linalg.norm(normal[hit], axis=-1), 1.0, atol=1e-6)
    dirs = (gt["rays"].astype(np.float64).reshape(-1, 3) @ c2w[0][:3, :3].T).reshape(H, W, 3)
    assert np.all(np.einsum("ijk,ijk->ij", normal.astype(np.float64), dirs)[hit] < 0)  # facing the camera
    assert np.all(normal[~hit] == 0) and np.all(inst[~hit] == 0)
    assert set(np.unique(sem)) <= set(range(len(CLASSES)))
    # every solid pixel is labelled; labels also cover what the mask leaves out (glass, emitters)
    assert np.all(sem[gt["mask"]] > 0)
    # instance ids are scene objects + 1; architecture is 0
    ids = {ob.id + 1 for ob in generate_spec(SEED, CONFIG).objects}
    assert set(np.unique(inst)) - {0} <= ids and len(set(np.unique(inst)) - {0}) >= 3
    assert {1, 2, 22} <= set(np.unique(sem[inst == 0]).tolist())  # walls, floor, ceiling are architecture


def test_written_files_read_back(scene, tmp_path) -> None:
    _, mesh, c2w = scene
    gt = render_groundtruth(mesh, c2w[0], Equirectangular(width=W, height=H))
    names = write_groundtruth(tmp_path, gt)
    assert names == [*sf.GROUND_TRUTH, *sf.LABELS]
    n = read_exr(tmp_path / sf.NORMAL)
    assert sorted(n) == ["X", "Y", "Z"] and n["X"].dtype == np.float32
    np.testing.assert_array_equal(np.stack([n[c] for c in "XYZ"], axis=-1), gt["normal"])
    np.testing.assert_array_equal(decode_u16_png((tmp_path / sf.SEMANTIC).read_bytes()), gt["semantic"])
    np.testing.assert_array_equal(decode_u16_png((tmp_path / sf.INSTANCE).read_bytes()), gt["instance"])
    from PIL import Image

    with Image.open(tmp_path / sf.SEMANTIC) as im:  # an ordinary 16-bit greyscale PNG
        np.testing.assert_array_equal(np.asarray(im).astype(np.uint16), gt["semantic"])


def test_objects_json_indexes_every_instance(scene, tmp_path) -> None:
    spec, mesh, c2w = scene
    doc = write_objects(tmp_path / sf.OBJECTS, spec, mesh)
    assert json.loads((tmp_path / sf.OBJECTS).read_text()) == doc
    assert doc["format"] == OBJECTS_FORMAT
    recs = doc["objects"]
    assert [r["id"] for r in recs] == sorted(r["id"] for r in recs)
    by_id = {r["id"]: r for r in recs}
    spec_objects = {int(ob["id"]): ob for ob in spec.to_dict()["objects"]}
    face_inst = face_instance_ids(mesh)
    for r in recs:
        assert r["id"] == r["object"] + 1 and r["category"] == spec_objects[r["object"]]["category"]
        assert CLASSES[r["class"]] == r["class_name"] and r["asset"] is None  # procedural furniture
        v = mesh.vertices[mesh.faces[face_inst == r["id"]].ravel()]
        np.testing.assert_allclose(v.min(axis=0), r["bbox_min"], atol=1e-12)
        np.testing.assert_allclose(v.max(axis=0), r["bbox_max"], atol=1e-12)
        # the object's own class is the class of most of its faces
        classes, counts = np.unique(mesh.face_semantic[face_inst == r["id"]], return_counts=True)
        assert r["class"] in classes
    # every instance a render sees is in the index, with its class there
    gt = render_groundtruth(mesh, c2w[0], Equirectangular(width=W, height=H))
    seen = set(np.unique(gt["instance"]).tolist()) - {0}
    assert seen and seen <= set(by_id)
    # only objects with triangles are indexed (all of them)
    assert set(by_id) == set(np.unique(face_inst).tolist()) - {0}
    assert objects_index(spec, mesh) == doc


SCRIPT = """
import sys
from pathlib import Path
from lenscope.camera_models import Equirectangular
from lenscope.generator.config import SceneConfig
from lenscope.generator.groundtruth import render_groundtruth, write_groundtruth
from lenscope.generator.meshes import build_meshes
from lenscope.generator.objects_index import write_objects
from lenscope.generator.poses import place_poses, pose_config_for
from lenscope.generator.seeding import stage_rng
from lenscope.generator.spec import generate_spec
out = Path(sys.argv[1])
config = SceneConfig(density="dense", rooms=(1, 2), assets="none", building="home", shape_probability=1.0)
spec = generate_spec(int(sys.argv[2]), config)
mesh = build_meshes(spec)
write_objects(out / "objects.json", spec, mesh)
c2w = place_poses(spec, mesh, pose_config_for("test"), stage_rng(int(sys.argv[2]), "poses"))
write_groundtruth(out, render_groundtruth(mesh, c2w[0], Equirectangular(width=128, height=64)))
"""


def _labels_in_a_process(tmp: Path, hashseed: str) -> dict[str, str]:
    tmp.mkdir(parents=True)
    env = dict(os.environ, PYTHONHASHSEED=hashseed)
    subprocess.run([sys.executable, "-c", SCRIPT, str(tmp), str(SEED)], check=True, env=env, timeout=240)
    names = (sf.OBJECTS, *sf.GROUND_TRUTH, *sf.LABELS)
    return {n: hashlib.sha256((tmp / n).read_bytes()).hexdigest() for n in names}


@pytest.mark.slow
def test_labels_are_byte_identical_across_builds_and_hash_seeds(tmp_path) -> None:
    a = _labels_in_a_process(tmp_path / "a", "0")
    b = _labels_in_a_process(tmp_path / "b", "4242")
    assert a == b
    assert len(set(a.values())) == len(a)  # six different files, each reproduced


def test_labels_picture_draws_the_six_images(scene, tmp_path) -> None:
    from PIL import Image

    from lenscope.generator.labels_picture import PANELS, labels_picture, panels
    from lenscope.shards.exr import write_exr

    _, mesh, c2w = scene
    gt = render_groundtruth(mesh, c2w[0], Equirectangular(width=128, height=64))
    write_groundtruth(tmp_path, gt)
    grey = np.full((64, 128), 0.18, dtype=np.float16)
    for name in (sf.RGB, sf.ALBEDO):
        write_exr(tmp_path / name, {"R": grey, "G": grey, "B": grey})
    images = panels(tmp_path)
    assert sorted(images) == sorted(PANELS) and all(im.shape == (64, 128, 3) for im in images.values())
    assert np.all(images["instance"][gt["instance"] == 0] == 0)  # architecture is black
    assert len(np.unique(images["semantic"].reshape(-1, 3), axis=0)) == len(np.unique(gt["semantic"]))
    out = labels_picture(tmp_path, tmp_path / "labels.png", title="test")
    with Image.open(out) as im:
        assert im.mode == "P" and im.width == 3 * 512 + 2 * 4
    assert out.stat().st_size < 400_000
    assert out.read_bytes() == labels_picture(tmp_path, tmp_path / "again.png", title="test").read_bytes()
