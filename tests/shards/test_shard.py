"""Writing and reading shards: standard tools, webdataset, byte-range reads, fsspec, determinism."""

from __future__ import annotations

import json
import shutil
import subprocess
import tarfile

import fsspec
import numpy as np
import pytest
import webdataset as wds

from lenscope.errors import UserError
from lenscope.shards import format as fmt
from lenscope.shards.exr import read_exr
from lenscope.shards.reader import ShardReader
from lenscope.shards.writer import write_shard


def _src(scene_dir, pose: int):
    r = scene_dir / "renders" / f"{pose:04d}"
    rgb = read_exr(r / "rgb.exr")
    rays = read_exr(r / "rays.exr")
    from PIL import Image

    with Image.open(r / "mask.png") as im:
        mask = np.asarray(im) > 127
    return (np.stack([rgb[c] for c in "RGB"], -1).astype(np.float32), read_exr(r / "depth.exr")["Z"], mask,
            np.stack([rays[c] for c in "XYZ"], -1))


def test_tar_tf_lists_the_members(shard_path) -> None:
    names = subprocess.run(["tar", "tf", str(shard_path)], capture_output=True, text=True, check=True).stdout.split()
    index = json.loads((shard_path.parent / (shard_path.name + ".index.json")).read_text())
    assert names == [e["name"] for e in index["members"]] + [fmt.INDEX_MEMBER]
    assert "scene-a.meta.json" in names and "scene-b.0003.rgb.exr" in names and "scene-b.0003.l2.mask.png" in names
    assert not any(n.endswith("rays.exr") for n in names)  # analytic rays are not stored
    with tarfile.open(shard_path) as tf:
        for ti in tf.getmembers():
            assert (ti.mtime, ti.uid, ti.gid, ti.uname) == (0, 0, 0, "")


def test_webdataset_iterates_scene_by_scene(shard_path) -> None:
    samples = list(wds.WebDataset(str(shard_path), shardshuffle=False))
    assert [s["__key__"] for s in samples] == ["scene-a", "scene-b"]
    b = samples[1]
    assert json.loads(b["meta.json"])["scene"] == "scene-b"
    assert {"covisibility.npy", "0000.rgb.exr", "0003.depth.exr", "0002.l1.mask.png"} <= set(b)
    cov = fmt.decode_npy(b["covisibility.npy"])
    assert cov.shape == (4, 4)


def test_read_returns_the_source_renders(shard_path, scene_root) -> None:
    r = ShardReader(shard_path)
    assert r.scenes() == ["scene-a", "scene-b"]
    out = r.read("scene-b", [3, 1], ("rgb", "depth", "mask", "rays"))
    assert out["rgb"].shape == (2, 32, 64, 3) and out["rgb"].dtype == np.float32
    assert out["depth"].dtype == np.float32 and out["mask"].dtype == bool and out["rays"].dtype == np.float32
    for j, p in enumerate([3, 1]):
        rgb, depth, mask, rays = _src(scene_root / "scene-b", p)
        np.testing.assert_array_equal(out["rgb"][j], rgb)
        np.testing.assert_array_equal(out["depth"][j], depth)
        np.testing.assert_array_equal(out["mask"][j], mask)
        np.testing.assert_allclose(out["rays"][j], rays, atol=1e-6)  # analytic model == stored rays
    meta = r.metadata("scene-b")
    assert meta["seed"] == 2 and meta["rays"]["analytic"] and meta["provenance"][0]["licence"] == "CC0-1.0"
    poses = json.loads((scene_root / "scene-b" / "poses.json").read_text())
    assert r.camera("scene-b") == poses["camera"]
    np.testing.assert_allclose(r.poses("scene-b"), [p["c2w"] for p in poses["poses"]])
    cov = r.covisibility("scene-b")
    np.testing.assert_array_equal(cov, np.load(scene_root / "scene-b" / "covisibility.npy"))
    assert r.floorplan("scene-b").shape[1:] == (2, 2)


def test_low_resolution_levels(shard_path, scene_root) -> None:
    r = ShardReader(shard_path)
    rgb, depth, mask, _ = _src(scene_root / "scene-a", 2)
    for level, f in ((1, 4), (2, 8)):
        out = r.read("scene-a", [2], ("rgb", "depth", "mask", "rays"), level=level)
        assert out["rgb"].shape == (1, 32 // f, 64 // f, 3) and out["rays"].shape == (1, 32 // f, 64 // f, 3)
        np.testing.assert_allclose(out["rgb"][0], fmt.reduce_rgb(rgb, f), rtol=2e-3, atol=1e-4)  # stored as half
        d, m = fmt.reduce_depth_mask(depth, mask, f)
        np.testing.assert_array_equal(out["depth"][0], d)
        np.testing.assert_array_equal(out["mask"][0], m)
        np.testing.assert_allclose(np.linalg.norm(out["rays"][0], axis=-1), 1.0, atol=1e-6)


def test_stored_rays_when_not_analytic(scene_root, tmp_path) -> None:
    path = tmp_path / "c.tar"
    write_shard([scene_root / "scene-c"], path)
    r = ShardReader(path)
    assert not r.metadata("scene-c")["rays"]["analytic"]
    out = r.read("scene-c", [1], ("rays",))
    np.testing.assert_array_equal(out["rays"][0], _src(scene_root / "scene-c", 1)[3])
    assert r.read("scene-c", [0], ("rays",), level=2)["rays"].shape == (1, 4, 8, 3)


def test_fsspec_urls_and_index_without_sidecar(shard_path, tmp_path) -> None:
    ref = ShardReader(shard_path).read("scene-b", [0, 2], ("rgb", "depth", "mask"), level=1)
    mem = fsspec.filesystem("memory")
    mem.pipe("/lenscope-test/ab.tar", shard_path.read_bytes())  # no sidecar: the tail index is used
    try:
        for url in (f"file://{shard_path}", "memory://lenscope-test/ab.tar"):
            r = ShardReader(url)
            assert r.index_source == ("sidecar" if url.startswith("file") else "member")
            got = r.read("scene-b", [0, 2], ("rgb", "depth", "mask"), level=1)
            for k in ref:
                np.testing.assert_array_equal(got[k], ref[k])
    finally:
        mem.rm("/lenscope-test", recursive=True)


def test_same_inputs_same_bytes(scene_root, shard_path, tmp_path) -> None:
    again = tmp_path / "again.tar"
    info = write_shard([scene_root / "scene-a", scene_root / "scene-b"], again)
    assert again.read_bytes() == shard_path.read_bytes()
    import hashlib

    assert info.sha256 == hashlib.sha256(again.read_bytes()).hexdigest() and info.bytes == again.stat().st_size
    assert (tmp_path / "again.tar.index.json").read_bytes() == (shard_path.parent / "ab.tar.index.json").read_bytes()


def test_writer_is_atomic_on_failure(scene_root, tmp_path) -> None:
    bad = tmp_path / "bad-scene"
    shutil.copytree(scene_root / "scene-a", bad)
    (bad / "renders" / "0002" / "depth.exr").unlink()
    out = tmp_path / "out" / "x.tar"
    with pytest.raises(UserError, match="depth.exr"):
        write_shard([scene_root / "scene-b", bad], out)
    assert list((tmp_path / "out").iterdir()) == []  # no partial shard, no temporary left


def test_cache_is_byte_bounded_and_serves_hits(shard_path) -> None:
    one_depth = 64 * 32 * 4
    r = ShardReader(shard_path, cache_bytes=2 * one_depth)
    first = r.read("scene-a", [0], ("depth",))
    reads = r.range_reads
    again = r.read("scene-a", [0], ("depth",))
    assert r.range_reads == reads  # served from the cache
    np.testing.assert_array_equal(again["depth"], first["depth"])
    again["depth"][:] = -1.0  # the caller owns its arrays: the cached copy is unaffected
    np.testing.assert_array_equal(r.read("scene-a", [0], ("depth",))["depth"], first["depth"])
    r.read("scene-a", [1, 2], ("depth",))  # two more depths: the first one is evicted
    assert r.cache.size <= r.cache.capacity and len(r.cache) == 2
    reads = r.range_reads
    r.read("scene-a", [0], ("depth",))
    assert r.range_reads == reads + 1


def test_bad_arguments(shard_path) -> None:
    r = ShardReader(shard_path)
    with pytest.raises(ValueError, match="level"):
        r.read("scene-a", [0], level=3)
    with pytest.raises(ValueError, match="modalities"):
        r.read("scene-a", [0], ("normals",))
    with pytest.raises(ValueError, match="poses"):
        r.read("scene-a", [3])
    with pytest.raises(KeyError):
        r.metadata("scene-z")
    with pytest.raises(ValueError, match="on_corrupt"):
        ShardReader(shard_path, on_corrupt="ignore")


def test_reader_pickles_for_worker_processes(shard_path) -> None:
    import pickle

    import lenscope.shards as shards

    r = shards.ShardReader(shard_path)
    ref = r.read("scene-a", [1], ("depth", "mask"))
    clone = pickle.loads(pickle.dumps(r))
    got = clone.read("scene-a", [1], ("depth", "mask"))
    np.testing.assert_array_equal(got["depth"], ref["depth"])
    assert clone.scenes() == r.scenes() and len(clone.cache) == 2


def test_a_nan_ray_is_never_called_analytic(tmp_path):
    from lenscope.shards.exr import read_exr, write_exr
    from lenscope.shards.reader import ShardReader
    from lenscope.shards.writer import write_shard

    from synthetic_scenes import make_scene_dir

    d = make_scene_dir(tmp_path, "nan", width=64, height=32, n_poses=2)
    path = d / "renders" / "0001" / "rays.exr"
    ch = read_exr(path)
    ch["Y"][5, 7] = float("nan")
    write_exr(path, ch)
    write_shard([d], tmp_path / "nan.tar")
    with ShardReader(tmp_path / "nan.tar") as r:
        assert r.metadata("nan")["rays"]["analytic"] is False
