"""Shards over HTTP: a real local server with byte-range requests, read through fsspec's https
path (aiohttp), verified per member like a local file; a byte flipped on the server is caught."""

from __future__ import annotations

import numpy as np
import pytest

from lenscope.errors import IntegrityError
from lenscope.shards.reader import ShardReader

from http_range import serve


@pytest.fixture()
def http_root(shard_path, tmp_path):
    """(base URL, handler class) of a server over a folder holding the shard (no sidecar)."""
    root = tmp_path / "www"
    root.mkdir()
    (root / "ab.tar").write_bytes(shard_path.read_bytes())
    with serve(root) as (base, handler):
        yield base, handler


def test_http_shard_reads_like_the_local_file(shard_path, http_root) -> None:
    base, handler = http_root
    ref = ShardReader(shard_path)
    r = ShardReader(f"{base}/ab.tar")
    assert r.index_source == "member"  # the server has no sidecar: the tail index is read
    assert r.scenes() == ref.scenes()
    for level in (0, 1):
        want = ref.read("scene-b", [0, 2], ("rgb", "depth", "mask"), level=level)
        got = r.read("scene-b", [0, 2], ("rgb", "depth", "mask"), level=level)
        for k in want:
            np.testing.assert_array_equal(got[k], want[k])
    np.testing.assert_array_equal(r.covisibility("scene-a"), ref.covisibility("scene-a"))
    assert handler.ranges, "fsspec fetched whole files, not byte ranges"


def test_http_corrupt_member_is_caught(shard_path, http_root) -> None:
    base, handler = http_root
    entry = next(e for e in ShardReader(shard_path).index["members"] if e["name"] == "scene-b.0002.depth.exr")
    handler.flip["ab.tar"] = entry["offset"] + entry["length"] // 2
    r = ShardReader(f"{base}/ab.tar")
    r.read("scene-b", [0], ("depth",))  # an untouched member still reads
    with pytest.raises(IntegrityError, match=r"scene-b\.0002\.depth\.exr"):
        r.read("scene-b", [2], ("depth",))


def test_http_missing_shard_names_the_url(http_root) -> None:
    base, _ = http_root
    with pytest.raises(IntegrityError, match="nothere.tar"):
        ShardReader(f"{base}/nothere.tar")
