"""Format version 4: the per-pixel labels (normal, semantic, instance, albedo) and objects.json in shards,
written from real scene folders (the synthetic fixtures, labelled here with the ground-truth step's own
functions), read back exactly, reduced by nearest sampling, verified, inspected; version-3 shards read."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from old_shards import rewrite_as_version

from lenscope import scene_folder as sf
from lenscope.atomic import write_bytes, write_json
from lenscope.camera_models import camera_from_dict
from lenscope.cli import main
from lenscope.errors import UserError
from lenscope.shards import format as fmt
from lenscope.shards.exr import read_exr, write_exr
from lenscope.shards.inspect import inspect_shard, summary
from lenscope.shards.reader import ShardReader
from lenscope.shards.verify import verify_shard
from lenscope.shards.writer import write_shard

from synthetic_scenes import make_scene_dir

SCENE = "scene-l"
N_POSES = 2
#: the synthetic furniture boxes (synthetic_scenes.rooms_mesh, in mesh order): class id, class, category
FURNITURE = [(7, "table", "table"), (3, "cabinet", "wardrobe"), (5, "chair", "stool"), (15, "shelves", "shelf")]
ALL = ("normal", "semantic", "instance", "albedo")


# --------------------------------------------------------------------------------- the label files
def _face_labels(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-face class and instance ids of a synthetic rooms mesh: its boxes are 12 triangles each, in the
    order floor, ceiling, walls..., four furniture boxes, the window pane (synthetic_scenes.rooms_mesh)."""
    part = np.arange(len(faces)) // 12
    n = int(part.max()) + 1
    part_class = np.full(n, 1, np.uint16)  # walls
    part_class[[0, 1, n - 1]] = (2, 22, 9)  # floor, ceiling, window
    part_instance = np.zeros(n, np.uint16)
    for k, (cls, _, _) in enumerate(FURNITURE):
        part_class[n - 5 + k], part_instance[n - 5 + k] = cls, k + 1
    return part_class[part], part_instance[part]


def _objects(vertices: np.ndarray, faces: np.ndarray, face_instance: np.ndarray) -> dict:
    objects = []
    for k, (cls, name, category) in enumerate(FURNITURE):
        v = vertices[faces[face_instance == k + 1].reshape(-1)]
        objects.append({"id": k + 1, "object": k, "class": cls, "class_name": name, "category": category,
                        "asset": None, "bbox_min": v.min(0).tolist(), "bbox_max": v.max(0).tolist()})
    return {"format": "lenscope-objects/1", "objects": objects}


def add_labels(scene_dir: Path) -> Path:
    """Write the label files of the contract into a scene folder where they are absent, with the ground
    truth step's own functions (``cast_camera``, ``labels_from_hits``, ``write_labels``,
    ``write_exr``): every panorama pose's and direct view's normal.exr, semantic.png, instance.png and
    albedo.exr (the hit face's class colour, half), and objects.json."""
    from lenscope.generator.groundtruth import RayCaster, cast_camera, labels_from_hits, write_labels

    with np.load(scene_dir / sf.MESH) as z:
        mesh = SimpleNamespace(vertices=z["vertices"], faces=z["faces"], face_solid=z["face_solid"])
    face_semantic, face_instance = _face_labels(mesh.faces)
    caster = RayCaster(mesh)
    class_colour = (0.15 + 0.7 * ((np.arange(64)[:, None] * [0.618, 0.414, 0.732]) % 1.0)).astype(np.float16)
    renders = [(sf.pose_dir(p["index"]), camera_from_dict(json.loads((scene_dir / sf.POSES).read_text())["camera"]),
                p["c2w"]) for p in json.loads((scene_dir / sf.POSES).read_text())["poses"]]
    if (scene_dir / sf.VIEWS).exists():
        renders += [(sf.view_dir(v["pose"], v["name"]), camera_from_dict(v["camera"]), v["c2w"])
                    for v in json.loads((scene_dir / sf.VIEWS).read_text())["views"]]
    for rel, camera, c2w in renders:
        d = scene_dir / rel
        if all((d / f).exists() for f in (sf.NORMAL, sf.SEMANTIC, sf.INSTANCE, sf.ALBEDO)):
            continue
        _, dirs, tri, _ = cast_camera(mesh, np.asarray(c2w), camera, caster=caster)
        valid = camera.ray_grid()[1].reshape(-1)
        tri = np.where(valid, tri, -1)  # no labels outside a fisheye's image circle
        normal, semantic, instance = labels_from_hits(caster, face_semantic, face_instance,
                                                      (camera.height, camera.width), dirs, tri)
        albedo = np.where((tri >= 0)[:, None], class_colour[semantic.reshape(-1)], 0).reshape(*semantic.shape, 3)
        write_labels(d, normal, semantic, instance)
        write_exr(d / sf.ALBEDO, {c: albedo[..., i].astype(np.float16) for i, c in enumerate("RGB")})
    if not (scene_dir / sf.OBJECTS).exists():
        write_json(scene_dir / sf.OBJECTS, _objects(mesh.vertices, mesh.faces, face_instance))
    return scene_dir


def _files(d: Path) -> dict[str, np.ndarray]:
    """A render folder's label files as the reader returns them (float32 normal and albedo)."""
    n, a = read_exr(d / sf.NORMAL), read_exr(d / sf.ALBEDO)
    return {"normal": np.stack([n[c] for c in "XYZ"], -1), "semantic": fmt.decode_u16_png((d / sf.SEMANTIC).read_bytes()),
            "instance": fmt.decode_u16_png((d / sf.INSTANCE).read_bytes()),
            "albedo": np.stack([a[c] for c in "RGB"], -1).astype(np.float32)}


@pytest.fixture(scope="module")
def labelled(tmp_path_factory) -> tuple[Path, Path]:
    """A generation-1 scene folder (panoramas and direct views) with every label, and its shard."""
    root = tmp_path_factory.mktemp("labelled")
    d = add_labels(make_scene_dir(root, SCENE, width=64, height=32, n_poses=N_POSES, seed=11, views=True,
                                  exr_compression="zstd"))
    return d, write_shard([d], root / "l.tar").path


def _fresh(src: Path, tmp_path: Path) -> Path:
    d = tmp_path / SCENE
    if d.exists():
        shutil.rmtree(d)
    return shutil.copytree(src, d)


# ------------------------------------------------------------------------------------------- tests
def test_labels_round_trip_exactly(labelled) -> None:
    d, shard = labelled
    r = ShardReader(shard)
    assert r.index["version"] == fmt.VERSION == 4
    assert r.label_modalities(SCENE) == ALL
    assert r.objects(SCENE) == json.loads((d / sf.OBJECTS).read_text())["objects"]
    assert r.metadata(SCENE)["objects"]["format"] == "lenscope-objects/1"
    got = r.read(SCENE, [1, 0], ALL)
    assert got["normal"].dtype == np.float32 and got["semantic"].dtype == np.uint16 and got["albedo"].shape == (2, 32, 64, 3)
    for j, p in enumerate([1, 0]):
        want = _files(d / sf.pose_dir(p))
        for k in ALL:
            np.testing.assert_array_equal(got[k][j], want[k])
    # the labels are not trivial: furniture instances, several classes, misses are 0 nowhere in a closed room
    assert set(np.unique(got["instance"]).tolist()) >= {0, 1, 2} and len(np.unique(got["semantic"])) >= 4
    views = r.views(SCENE)
    vs = r.read_views(SCENE, list(range(len(views))), ALL)
    for j, v in enumerate(views):
        want = _files(d / sf.view_dir(v["pose"], v["name"]))
        for k in ALL:
            assert vs[k][j].shape[:2] == (v["height"], v["width"])
            np.testing.assert_array_equal(vs[k][j], want[k])
    # conforming sources are the members' bytes (label PNGs and EXRs alike)
    for kind, name in (("normal", sf.NORMAL), ("semantic", sf.SEMANTIC), ("albedo", sf.ALBEDO)):
        e = r._entry(SCENE, kind, 1, 0)
        assert bytes(r.fetch_bytes([e])[0]) == (d / sf.pose_dir(1) / name).read_bytes()
    assert verify_shard(shard) == []


def test_levels_are_nearest_samples(labelled) -> None:
    d, shard = labelled
    r = ShardReader(shard)
    full = r.read(SCENE, [0, 1], ALL, level=0)
    for level, f in ((1, 4), (2, 8)):
        got = r.read(SCENE, [0, 1], ALL, level=level)
        assert got["semantic"].shape == (2, 32 // f, 64 // f)
        for k in ("normal", "semantic", "instance"):
            # the level pixel (i, j) is the level-0 pixel (f i + f / 2, f j + f / 2)
            np.testing.assert_array_equal(got[k], full[k][:, f // 2::f, f // 2::f])
        assert got["semantic"][1, 1, 2] == full["semantic"][1, f + f // 2, 2 * f + f // 2]
        area = full["albedo"].reshape(2, 32 // f, f, 64 // f, f, 3).mean(axis=(2, 4))
        np.testing.assert_allclose(got["albedo"], area, atol=2e-3)  # an area mean, stored as half
        assert got["albedo"].dtype == np.float32
    meta = r.metadata(SCENE)
    assert {k: meta["reductions"][k] for k in ALL} == {"normal": "nearest", "semantic": "nearest",
                                                       "instance": "nearest", "albedo": "area-mean"}


def test_members_come_after_the_other_members(labelled) -> None:
    _, shard = labelled
    kinds = [e["kind"] for e in ShardReader(shard).members(SCENE)]
    first = min(kinds.index(k) for k in ALL)
    assert all(k in ALL for k in kinds[first:]) and not any(k in ALL for k in kinds[:first])
    names = [e["name"] for e in ShardReader(shard).members(SCENE)]
    assert f"{SCENE}.0001.l2.semantic.png" in names and f"{SCENE}.0000.fisheye0.instance.png" in names


def test_the_writer_is_byte_deterministic(labelled, tmp_path) -> None:
    d, shard = labelled
    again = write_shard([d], tmp_path / "again.tar")
    assert again.path.read_bytes() == shard.read_bytes()
    # a label PNG with other bytes (Pillow, its own filters) and the same values: re-encoded, same arrays
    from PIL import Image

    e = _fresh(d, tmp_path)
    sem = fmt.decode_u16_png((e / sf.pose_dir(0) / sf.SEMANTIC).read_bytes())
    Image.fromarray(sem.astype(np.uint16)).save(e / sf.pose_dir(0) / sf.SEMANTIC, optimize=True)
    assert (e / sf.pose_dir(0) / sf.SEMANTIC).read_bytes() != (d / sf.pose_dir(0) / sf.SEMANTIC).read_bytes()
    a = write_shard([e], tmp_path / "a.tar")
    b = write_shard([e], tmp_path / "b.tar")
    assert a.path.read_bytes() == b.path.read_bytes()
    np.testing.assert_array_equal(ShardReader(a.path).read(SCENE, [0], ("semantic",))["semantic"][0], sem)


def test_partial_labels_are_one_clear_error(labelled, tmp_path) -> None:
    src = labelled[0]

    def fails(edit, match: str) -> None:
        d = _fresh(src, tmp_path)
        edit(d)
        with pytest.raises(UserError, match=match):
            write_shard([d], tmp_path / "out" / "x.tar")
        assert not (tmp_path / "out").exists() or list((tmp_path / "out").iterdir()) == []

    fails(lambda d: (d / sf.pose_dir(1) / sf.INSTANCE).unlink(), r"renders/0001/instance\.png: missing \(other renders")
    fails(lambda d: (d / sf.view_dir(0, "fisheye0") / sf.ALBEDO).unlink(), r"0000/views/fisheye0/albedo\.exr: missing")
    fails(lambda d: (d / sf.OBJECTS).unlink(), r"objects\.json: missing")
    fails(lambda d: write_json(d / sf.OBJECTS, {"format": "lenscope-objects/1", "objects": [{"id": 0, "class": 1}]}),
          r"objects\.json: objects\[0\]\.id")
    fails(lambda d: write_bytes(d / sf.pose_dir(0) / sf.SEMANTIC, fmt.encode_u16_png(np.zeros((16, 64), np.uint16))),
          r"0000/semantic\.png: shape \(16, 64\)")

    def only_first_pose_labelled(d: Path) -> None:
        for f in (sf.NORMAL, sf.SEMANTIC, sf.INSTANCE, sf.ALBEDO):
            (d / sf.pose_dir(1) / f).unlink()
    fails(only_first_pose_labelled, r"renders/0001/normal\.exr: missing")
    # albedo is a group of its own: exact labels without albedo (everywhere) are a complete set
    d = _fresh(src, tmp_path)
    for p in d.rglob(sf.ALBEDO):
        p.unlink()
    r = ShardReader(write_shard([d], tmp_path / "no-albedo.tar").path)
    assert r.label_modalities(SCENE) == ("normal", "semantic", "instance")
    with pytest.raises(ValueError, match=f"scene '{SCENE}' has no 'albedo' labels"):
        r.read(SCENE, [0], ("rgb", "albedo"))


def _as_version_3(src: Path, dst: Path, monkeypatch) -> None:
    """Rewrite a shard without labels as version 3 wrote it: no ``labels`` or ``objects`` in the metadata."""
    def _member(e: dict) -> None:
        assert e["kind"] not in ALL

    def _meta(m: dict) -> dict:
        assert m.pop("labels") == [] and m.pop("objects") is None
        return m

    rewrite_as_version(src, dst, 3, monkeypatch, member=_member, meta=_meta)


def test_version_3_shards_are_still_read(shard_path, tmp_path, monkeypatch) -> None:
    old = tmp_path / "v3.tar"
    _as_version_3(shard_path, old, monkeypatch)
    ref, r = ShardReader(shard_path), ShardReader(old)
    assert r.index["version"] == 3 and ref.index["version"] == 4 and r.scenes() == ref.scenes()
    for scene in r.scenes():
        assert r.label_modalities(scene) == ref.label_modalities(scene) == () and r.objects(scene) == []
        got, want = r.read(scene, [0, 2], ("rgb", "depth", "mask"), level=1), ref.read(scene, [0, 2], level=1)
        for k in want:
            np.testing.assert_array_equal(got[k], want[k])
        for modality in ALL:
            with pytest.raises(ValueError, match=f"{old}: scene '{scene}' has no '{modality}' labels "
                                                 r"\(shard format version 3; its labels: none\)"):
                r.read(scene, [0], ("depth", modality))
    assert verify_shard(old) == []
    Path(str(old) + fmt.SIDECAR_SUFFIX).unlink()
    assert ShardReader(old).index["version"] == 3


def _flip(path: Path, at: int) -> None:
    with open(path, "r+b") as f:
        f.seek(at)
        b = f.read(1)
        f.seek(at)
        f.write(bytes([b[0] ^ 0x10]))


def test_verify_finds_a_corrupt_label_member(labelled, tmp_path) -> None:
    _, shard = labelled
    bad = tmp_path / "bad.tar"
    shutil.copyfile(shard, bad)
    shutil.copyfile(str(shard) + fmt.SIDECAR_SUFFIX, str(bad) + fmt.SIDECAR_SUFFIX)
    e = next(e for e in ShardReader(bad).members(SCENE) if e["name"] == f"{SCENE}.0001.l1.instance.png")
    _flip(bad, e["offset"] + e["length"] // 2)
    text = "\n".join(str(p) for p in verify_shard(bad))
    assert f"{SCENE}.0001.l1.instance.png: xxh3_128 checksum mismatch" in text
    assert main(["shard", "verify", str(bad)]) == 1


def test_verify_checks_the_label_contract(labelled, tmp_path) -> None:
    d = _fresh(labelled[0], tmp_path)
    pose = d / sf.pose_dir(1)
    sem = fmt.decode_u16_png((pose / sf.SEMANTIC).read_bytes())
    sem[3, 5] = 99
    write_bytes(pose / sf.SEMANTIC, fmt.encode_u16_png(sem))
    inst = fmt.decode_u16_png((pose / sf.INSTANCE).read_bytes())
    inst[4, 40] = 9
    write_bytes(pose / sf.INSTANCE, fmt.encode_u16_png(inst))
    view = d / sf.view_dir(0, "pinhole1")
    n = read_exr(view / sf.NORMAL)
    write_exr(view / sf.NORMAL, {"X": n["X"] * 1.01, "Y": n["Y"] * 1.01, "Z": n["Z"] * 1.01})
    fish = d / sf.view_dir(1, "fisheye0")
    write_bytes(fish / sf.SEMANTIC, fmt.encode_u16_png(np.full((32, 32), 2, np.uint16)))
    # albedo is a render pass: Cycles leaves a colour outside a fisheye's image circle, which is fine
    write_exr(fish / sf.ALBEDO, {c: np.full((32, 32), 0.4, np.float16) for c in "RGB"})
    write_shard([d], tmp_path / "x.tar")
    text = "\n".join(str(p) for p in verify_shard(tmp_path / "x.tar"))
    assert f"{SCENE}.0001.semantic.png: class id 99 outside [0, 47]" in text
    assert f"{SCENE}.0001.instance.png: instance ids [9] not in objects.json" in text
    assert f"{SCENE}.0000.pinhole1.normal.exr: normals not unit length where non-zero" in text
    assert f"{SCENE}.0001.fisheye0.semantic.png: semantic not 0 where the camera has no ray" in text
    assert f"{SCENE}.0000.semantic.png" not in text  # the good pose passes
    assert "fisheye0.albedo.exr" not in text
    assert main(["shard", "verify", str(labelled[1])]) == 0


def test_ls_shows_the_labels(labelled, shard_path, capsys) -> None:
    assert main(["shard", "ls", str(labelled[1]), str(shard_path)]) == 0
    text = capsys.readouterr().out
    assert f"{SCENE}  {N_POSES} poses  {3 * N_POSES} views  generation 1" in text
    assert "labels normal,semantic,instance,albedo" in text and "labels none" in text


def test_semantic_ids_follow_the_generator_classes() -> None:
    from lenscope.generator.semantics import CLASSES

    assert fmt.SEMANTIC_MAX == len(CLASSES) - 1


def test_inspect_shows_the_labels(labelled, shard_path, tmp_path) -> None:
    from PIL import Image

    rows = inspect_shard(labelled[1], tmp_path / "with.png")
    assert rows[0]["labels"] == list(ALL) and rows[0]["bytes"]["semantic"] > 0
    assert summary(ShardReader(shard_path))[0]["labels"] == []
    write_shard([shutil.copytree(labelled[0], tmp_path / "plain" / SCENE, ignore=shutil.ignore_patterns(
        sf.NORMAL, sf.SEMANTIC, sf.INSTANCE, sf.ALBEDO, sf.OBJECTS))], tmp_path / "plain.tar")
    inspect_shard(tmp_path / "plain.tar", tmp_path / "without.png")
    with Image.open(tmp_path / "with.png") as a, Image.open(tmp_path / "without.png") as b:
        assert a.height > b.height  # two more rows: semantic and instance
