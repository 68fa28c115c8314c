"""Damaged shards: every read is verified, errors name the shard and the member, skip drops a scene."""

from __future__ import annotations

import io
import json
import logging
import os
import tarfile

import numpy as np
import pytest

from lenscope.errors import IntegrityError
from lenscope.shards import format as fmt
from lenscope.shards.reader import ShardReader, SkippedScene


def _entry(path, name: str) -> dict:
    index = json.loads(open(str(path) + fmt.SIDECAR_SUFFIX).read())
    return next(e for e in index["members"] if e["name"] == name)


def _flip(path, offset: int) -> None:
    with open(path, "r+b") as f:
        f.seek(offset)
        b = f.read(1)
        f.seek(offset)
        f.write(bytes([b[0] ^ 0x40]))


def test_flipped_byte_names_shard_and_member(shard_copy) -> None:
    e = _entry(shard_copy, "scene-b.0001.depth.exr")
    _flip(shard_copy, e["offset"] + e["length"] // 2)
    r = ShardReader(shard_copy)
    ok = r.read("scene-b", [0, 2], ("depth",))  # other members are unaffected
    assert ok["depth"].shape == (2, 32, 64)
    with pytest.raises(IntegrityError) as err:
        r.read("scene-b", [0, 1], ("rgb", "depth"))
    assert str(shard_copy) in str(err.value) and "scene-b.0001.depth.exr" in str(err.value)
    assert "xxh3_128" in str(err.value)


def test_skip_policy_drops_the_scene_with_a_warning(shard_copy, caplog) -> None:
    e = _entry(shard_copy, "scene-a.0002.rgb.exr")
    _flip(shard_copy, e["offset"] + 10)
    r = ShardReader(shard_copy, on_corrupt="skip")
    assert r.scenes() == ["scene-a", "scene-b"]  # small members of both scenes verify
    with caplog.at_level(logging.WARNING, logger="lenscope.shards.reader"):
        with pytest.raises(SkippedScene, match="scene-a.0002.rgb.exr"):
            r.read("scene-a", [2], ("rgb",))
    assert any("skipping scene scene-a" in m for m in caplog.messages)
    assert r.scenes() == ["scene-b"]
    with pytest.raises(SkippedScene):
        r.read("scene-a", [0], ("rgb",))  # a skipped scene returns nothing, even its good members
    assert r.read("scene-b", [1], ("rgb",))["rgb"].shape == (1, 32, 64, 3)


def test_corrupt_metadata_is_skipped_up_front(shard_copy, caplog) -> None:
    e = _entry(shard_copy, "scene-b.meta.json")
    _flip(shard_copy, e["offset"] + 5)
    with caplog.at_level(logging.WARNING):
        assert ShardReader(shard_copy, on_corrupt="skip").scenes() == ["scene-a"]
    with pytest.raises(IntegrityError, match="scene-b.meta.json"):
        ShardReader(shard_copy).metadata("scene-b")


@pytest.mark.parametrize("sidecar", [True, False])
def test_truncated_shard(shard_copy, sidecar) -> None:
    if not sidecar:
        os.unlink(str(shard_copy) + fmt.SIDECAR_SUFFIX)
    e = _entry(shard_copy, "scene-b.0002.rgb.exr") if sidecar else None
    size = shard_copy.stat().st_size
    cut = e["offset"] + 100 if sidecar else size - 3000
    with open(shard_copy, "r+b") as f:
        f.truncate(cut)
    with pytest.raises(IntegrityError) as err:
        ShardReader(shard_copy)
    assert str(shard_copy) in str(err.value)
    if sidecar:
        assert "scene-b.0002.rgb.exr" in str(err.value) and "truncated" in str(err.value)
        r = ShardReader(shard_copy, on_corrupt="skip")  # scene-a lies wholly before the cut
        assert r.scenes() == ["scene-a"]
        assert r.read("scene-a", [0])["rgb"].shape == (1, 32, 64, 3)
    else:
        assert fmt.INDEX_MEMBER in str(err.value)


def test_missing_member(shard_copy, tmp_path) -> None:
    # rebuild the tar without one member (as a careless re-pack would), keeping the old index
    gone = "scene-a.0001.mask.png"
    out = io.BytesIO()
    with tarfile.open(shard_copy) as src, tarfile.open(fileobj=out, mode="w", format=tarfile.USTAR_FORMAT) as dst:
        for ti in src.getmembers():
            if ti.name != gone:
                dst.addfile(ti, src.extractfile(ti))
    data = out.getvalue()
    # zero blocks after the end of the archive are legal; keep the file at least as long as before
    shard_copy.write_bytes(data + b"\0" * max(0, shard_copy.stat().st_size - len(data)))
    os.unlink(str(shard_copy) + fmt.SIDECAR_SUFFIX)
    r = ShardReader(shard_copy, on_corrupt="raise")
    with pytest.raises(IntegrityError) as err:
        r.read("scene-a", [1], ("mask",))
    assert gone in str(err.value) and "missing" in str(err.value) and str(shard_copy) in str(err.value)


def test_unknown_version(shard_copy) -> None:
    index = json.loads(open(str(shard_copy) + fmt.SIDECAR_SUFFIX).read())
    index["version"] = fmt.VERSION + 1
    del index[fmt.INDEX_CHECKSUM]
    with open(str(shard_copy) + fmt.SIDECAR_SUFFIX, "wb") as f:
        f.write(fmt.encode_index(index))
    with pytest.raises(IntegrityError) as err:
        ShardReader(shard_copy)
    assert "version" in str(err.value) and fmt.INDEX_MEMBER in str(err.value) and str(shard_copy) in str(err.value)


def test_stale_sidecar_is_refused(shard_copy, scene_root) -> None:
    index = json.loads(open(str(shard_copy) + fmt.SIDECAR_SUFFIX).read())
    index["scenes"] = index["scenes"][::-1]
    del index[fmt.INDEX_CHECKSUM]
    with open(str(shard_copy) + fmt.SIDECAR_SUFFIX, "wb") as f:
        f.write(fmt.encode_index(index))
    with pytest.raises(IntegrityError, match="differs from the sidecar"):
        ShardReader(shard_copy)


def test_no_corrupt_array_is_ever_returned(shard_copy, shard_path) -> None:
    """Flip one byte in each of many members: every read either raises or returns the true arrays."""
    good = ShardReader(shard_path)
    index = json.loads(open(str(shard_copy) + fmt.SIDECAR_SUFFIX).read())
    rng = np.random.default_rng(0)
    pristine = shard_copy.read_bytes()
    picks = [e for e in index["members"] if e["kind"] in ("rgb", "depth", "mask") and e["scene"] == "scene-a"]
    for e in [picks[i] for i in rng.choice(len(picks), 8, replace=False)]:
        shard_copy.write_bytes(pristine)
        _flip(shard_copy, e["offset"] + int(rng.integers(0, e["length"])))
        r = ShardReader(shard_copy)
        with pytest.raises(IntegrityError, match=e["name"].replace(".", r"\.")):
            r.read("scene-a", [e["pose"]], (e["kind"],), level=e["level"])
        other = (e["pose"] + 1) % 3
        got = r.read("scene-a", [other], (e["kind"],), level=e["level"])
        np.testing.assert_array_equal(got[e["kind"]], good.read("scene-a", [other], (e["kind"],), level=e["level"])[e["kind"]])
