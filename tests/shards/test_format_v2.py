"""Format version 2: xxh3_128 member checksums, refusal of version 1, and the writer's copy path."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import xxhash

from lenscope.errors import IntegrityError, UserError
from lenscope.shards import format as fmt
from lenscope.shards.exr import read_exr, write_exr
from lenscope.shards.reader import ShardReader
from lenscope.shards.writer import write_shard

from synthetic_scenes import make_scene_dir

WIDTH, HEIGHT = 64, 32


@pytest.fixture(scope="module")
def zstd_and_zip(tmp_path_factory):
    """The same synthetic scene (same seed, same arrays) with zstd and with zip source EXRs."""
    root = tmp_path_factory.mktemp("v2")
    zs = make_scene_dir(root / "zstd", "scene-v", width=WIDTH, height=HEIGHT, n_poses=2, seed=5, exr_compression="zstd")
    zp = make_scene_dir(root / "zip", "scene-v", width=WIDTH, height=HEIGHT, n_poses=2, seed=5, exr_compression="zip")
    return zs, zp


def test_every_member_carries_its_xxh3_128(shard_path) -> None:
    index = json.loads(open(str(shard_path) + fmt.SIDECAR_SUFFIX).read())
    assert index["version"] == fmt.VERSION == 4 and fmt.INDEX_CHECKSUM in index
    data = shard_path.read_bytes()
    for e in index["members"]:
        assert "sha256" not in e
        assert e["xxh3_128"] == xxhash.xxh3_128(data[e["offset"]:e["offset"] + e["length"]]).hexdigest()


def test_version_1_is_refused_with_a_clear_error(shard_copy) -> None:
    index = json.loads(open(str(shard_copy) + fmt.SIDECAR_SUFFIX).read())
    index["version"] = 1
    del index[fmt.INDEX_CHECKSUM]
    with open(str(shard_copy) + fmt.SIDECAR_SUFFIX, "wb") as f:
        f.write(fmt.encode_index(index))
    with pytest.raises(IntegrityError) as err:
        ShardReader(shard_copy)
    msg = str(err.value)
    assert str(shard_copy) in msg and fmt.INDEX_MEMBER in msg and "version 1" in msg and "lenscope shard write" in msg


def test_conforming_sources_are_copied_as_they_are(zstd_and_zip, tmp_path) -> None:
    zs, zp = zstd_and_zip
    a = write_shard([zs], tmp_path / "zstd.tar")
    b = write_shard([zp], tmp_path / "zip.tar")
    assert (a.copied, a.encoded) == (4, 0)  # rgb + depth of 2 poses; rays are analytic
    assert (b.copied, b.encoded) == (0, 4)
    # the copy path stores the same bytes the re-encode path produces (same arrays, same encoder)
    assert (tmp_path / "zstd.tar").read_bytes() == (tmp_path / "zip.tar").read_bytes()
    r = ShardReader(tmp_path / "zstd.tar")
    for kind in ("rgb", "depth"):
        e = r._entry("scene-v", kind, 1, 0)
        assert bytes(r.fetch_bytes([e])[0]) == (zs / "renders" / "0001" / f"{kind}.exr").read_bytes()
    depth = read_exr(zs / "renders" / "0001" / "depth.exr")["Z"]
    np.testing.assert_array_equal(r.read("scene-v", [1], ("depth",))["depth"][0], depth)


def test_nonconforming_sources_are_reencoded(zstd_and_zip, tmp_path) -> None:
    zs, _ = zstd_and_zip
    d = shutil.copytree(zs, tmp_path / "scene-v")
    src = d / "renders" / "0000" / "rgb.exr"
    rgb = read_exr(src)
    # zstd, but float32 channels: converted to half and re-encoded, never copied
    write_exr(src, {c: rgb[c].astype(np.float32) for c in "RGB"}, "zstd")
    # right dtype and codec, but an extra channel: re-encoded without it
    dep = d / "renders" / "0001" / "depth.exr"
    write_exr(dep, {"Z": read_exr(dep)["Z"], "A": np.ones((HEIGHT, WIDTH), np.float32)}, "zstd")
    info = write_shard([d], tmp_path / "x.tar")
    assert (info.copied, info.encoded) == (2, 2)
    ref = ShardReader(write_shard([zs], tmp_path / "ref.tar").path)
    got = ShardReader(info.path)
    for kind, pose in (("rgb", 0), ("depth", 1)):
        entry = got._entry("scene-v", kind, pose, 0)
        assert entry["compression"] == "zstd" and entry["channels"] == list(fmt.EXR_CHANNELS[kind])
        np.testing.assert_array_equal(got.read("scene-v", [pose], (kind,))[kind], ref.read("scene-v", [pose], (kind,))[kind])
    assert (tmp_path / "x.tar").read_bytes() == (tmp_path / "ref.tar").read_bytes()


def test_a_source_with_the_wrong_shape_is_refused(zstd_and_zip, tmp_path) -> None:
    zs, _ = zstd_and_zip
    d = shutil.copytree(zs, tmp_path / "scene-v")
    write_exr(d / "renders" / "0001" / "depth.exr", {"Z": np.ones((HEIGHT // 2, WIDTH), np.float32)}, "zstd")
    with pytest.raises(UserError, match="0001/depth.exr"):
        write_shard([d], tmp_path / "out" / "x.tar")
    assert not (tmp_path / "out").exists() or list((tmp_path / "out").iterdir()) == []


def test_mmap_reader_checks_in_place(shard_path, shard_copy) -> None:
    ref = ShardReader(shard_path).read("scene-b", [0, 3], ("rgb", "depth", "mask"), level=0)
    with ShardReader(shard_path, mmap=True) as r:
        got = r.read("scene-b", [0, 3], ("rgb", "depth", "mask"), level=0)
        for k in ref:
            np.testing.assert_array_equal(got[k], ref[k])
    e = next(e for e in json.loads(open(str(shard_copy) + fmt.SIDECAR_SUFFIX).read())["members"]
             if e["name"] == "scene-a.0001.depth.exr")
    with open(shard_copy, "r+b") as f:
        f.seek(e["offset"] + 7)
        b = f.read(1)
        f.seek(e["offset"] + 7)
        f.write(bytes([b[0] ^ 1]))
    with pytest.raises(IntegrityError, match=r"scene-a\.0001\.depth\.exr.*xxh3_128"):
        ShardReader(shard_copy, mmap=True).read("scene-a", [1], ("depth",))
    with pytest.raises(ValueError, match="mmap"):
        ShardReader("memory://lenscope-test/none.tar", mmap=True)


def test_write_exr_defaults_to_the_shard_codec(tmp_path) -> None:
    """Renders written with the default compression are the ones the shard writer can copy."""
    from lenscope.shards.exr import decode_exr

    write_exr(tmp_path / "d.exr", {"Z": np.ones((8, 16), np.float32)})
    assert decode_exr(tmp_path / "d.exr")[1].compression == fmt.EXR_COMPRESSION["depth"]
    assert set(fmt.EXR_COMPRESSION.values()) == {decode_exr(tmp_path / "d.exr")[1].compression}
