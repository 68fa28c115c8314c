"""Codecs, low-resolution reductions and tar headers of the shard format."""

from __future__ import annotations

import io
import tarfile

import numpy as np
import pytest
from PIL import Image

from lenscope.shards import format as fmt


def test_mask_png_is_a_standard_png_and_round_trips() -> None:
    rng = np.random.default_rng(0)
    mask = rng.random((37, 53)) > 0.4  # odd width: the last byte of a row is partly padding
    data = fmt.encode_mask_png(mask)
    np.testing.assert_array_equal(fmt.decode_mask_png(data), mask)
    with Image.open(io.BytesIO(data)) as im:  # an independent decoder reads the same mask
        assert im.mode == "1"
        np.testing.assert_array_equal(np.asarray(im), mask)
    assert data == fmt.encode_mask_png(mask)


def test_depth_reduction_never_blends_across_edges() -> None:
    depth = np.zeros((8, 8), np.float32)
    depth[:, :3] = 1.0
    depth[:, 3:] = 5.0
    mask = np.ones((8, 8), bool)
    mask[4:, 4:] = False
    d, m = fmt.reduce_depth_mask(np.where(mask, depth, 0), mask, 4)
    # every reduced depth is one of the children's depths (min over valid children), never a mean
    assert set(np.unique(d[m]).tolist()) <= {1.0, 5.0}
    assert d[0, 0] == 1.0 and d[0, 1] == 5.0
    assert m.tolist() == [[True, True], [True, False]] and d[1, 1] == 0.0


def test_rgb_reduction_is_the_area_mean() -> None:
    rng = np.random.default_rng(1)
    rgb = rng.random((16, 32, 3)).astype(np.float16)
    low = fmt.reduce_rgb(rgb, 8)
    assert low.shape == (2, 4, 3)
    np.testing.assert_allclose(low[1, 2], rgb[8:16, 16:24].astype(np.float64).mean(axis=(0, 1)), rtol=1e-6)


def test_member_round_trip_checks_shape_and_dtype() -> None:
    rng = np.random.default_rng(2)
    for kind, value in [("rgb", rng.random((8, 16, 3)).astype(np.float16)),
                        ("depth", rng.random((8, 16)).astype(np.float32)),
                        ("mask", rng.random((8, 16)) > 0.5), ("covisibility", np.eye(3, dtype=np.float32))]:
        enc = fmt.encode_member(kind, value)
        entry = {"codec": enc.codec, "shape": enc.shape, "dtype": enc.dtype, **enc.extra}
        np.testing.assert_array_equal(fmt.decode_member(entry, enc.data), value)
        wrong = dict(entry, shape=[1] + entry["shape"])
        try:
            fmt.decode_member(wrong, enc.data)
            raise AssertionError("a shape mismatch must be refused")
        except ValueError as exc:
            assert "index says" in str(exc)


def test_tar_header_is_deterministic_and_standard() -> None:
    h = fmt.tar_header("scene.0001.rgb.exr", 1234)
    assert h == fmt.tar_header("scene.0001.rgb.exr", 1234) and len(h) == 512
    info = tarfile.TarInfo.frombuf(h, "utf-8", "strict")
    assert (info.name, info.size, info.mtime, info.uid, info.gid) == ("scene.0001.rgb.exr", 1234, 0, 0, 0)
    assert fmt.parse_header(h) == ("scene.0001.rgb.exr", 1234)
    assert fmt.parse_header(b"\0" * 512) is None


def test_index_digest_detects_edits() -> None:
    raw = fmt.encode_index({"format": fmt.FORMAT, "version": fmt.VERSION, "scenes": ["a"], "members": []})
    import json

    index = json.loads(raw)
    assert fmt.check_index(index, "x") is index
    index["scenes"] = ["b"]
    try:
        fmt.check_index(index, "x.tar")
        raise AssertionError("an edited index must be refused")
    except Exception as exc:  # noqa: BLE001
        assert "x.tar" in str(exc) and "__index__" in str(exc)


def test_u16_png_round_trip_and_read_by_pil():
    labels = np.random.default_rng(3).integers(0, 65536, (9, 17)).astype(np.uint16)
    data = fmt.encode_u16_png(labels)
    assert np.array_equal(fmt.decode_u16_png(data), labels)
    assert np.array_equal(np.array(Image.open(io.BytesIO(data))), labels)
    with pytest.raises(ValueError, match="uint16"):
        fmt.encode_u16_png(labels.astype(np.int32))
    with pytest.raises(ValueError, match="16-bit"):
        fmt.decode_u16_png(fmt.encode_mask_png(labels > 100))
