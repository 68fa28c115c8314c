"""One tuple end to end on a real shard: contract, geometry, determinism, fallback."""

import math

import numpy as np
import pytest

from lenscope.camera_models.rotations import quaternion_to_matrix
from lenscope.shards.reader import ShardReader
from lenscope.train.engine import tuples as tp

from tuple_scenes import make_shard

CFG = tp.TupleConfig(long_side=112, check_long_side=96, check_level=0)


@pytest.fixture(scope="module")
def reader(tmp_path_factory):
    path = make_shard(tmp_path_factory.mktemp("tuples"), n_scenes=1, n_poses=6, width=256)
    return ShardReader(path)


@pytest.fixture(scope="module")
def sample(reader):
    scene = reader.scenes()[0]
    return tp.make_tuple(reader, scene, np.random.default_rng(4), CFG, K=4, bucket=(84, 112))


def test_contract_shapes_and_types(sample):
    views, rec = sample
    assert len(views) == 4 and rec["K"] == 4 and len(rec["views"]) == 4
    for v in views:
        assert v["img"].shape == (3, 84, 112) and v["img"].dtype == np.float32
        assert v["rays"].shape == (84, 112, 3) and v["depth"].shape == (84, 112)
        assert v["mask"].dtype == bool and v["weights"].shape == (84, 112)
        assert v["cam_R"].shape == (3, 3) and v["cam_quat"].shape == (4,) and v["cam_t"].shape == (3,)
        assert np.all(v["depth"][~v["mask"]] == 0) and np.all(v["depth"][v["mask"]] > 0)
        assert v["weights"].min() >= 0.05 and v["weights"].max() <= 20.0
        assert abs(v["weights"].mean() - 1.0) < 0.1
        norms = np.linalg.norm(v["rays"][v["mask"]], axis=-1)
        np.testing.assert_allclose(norms, 1.0, atol=1e-4)
        assert v["cam_quat"][0] >= 0
        np.testing.assert_allclose(quaternion_to_matrix(v["cam_quat"].astype(np.float64)), v["cam_R"], atol=1e-5)
        assert "model" in v["camera"]
    np.testing.assert_allclose(views[0]["cam_R"], np.eye(3), atol=1e-6)
    np.testing.assert_allclose(views[0]["cam_t"], 0.0, atol=1e-6)
    assert rec["mode"] in ("aimed", "native", "fallback")
    json_safe = __import__("json").dumps(rec)
    assert "covisibility" in json_safe


def test_scale_is_mean_distance_of_world_points(sample):
    views, rec = sample
    pts = []
    for v in views:
        m = v["mask"]
        pts.append((v["rays"][m] * v["depth"][m, None]) @ v["cam_R"].T.astype(np.float64) + v["cam_t"])
    np.testing.assert_allclose(rec["scale"], np.linalg.norm(np.concatenate(pts), axis=-1).mean(), rtol=1e-5)


def test_views_agree_on_the_3d_scene(reader):
    # points of view i, moved into view 0's frame, land on view 0's surface where view 0 sees them
    scene = reader.scenes()[0]
    views, rec = tp.make_tuple(reader, scene, np.random.default_rng(11), CFG, K=2, bucket=None)
    assert not rec["fallback"]
    from lenscope.camera_models import camera_from_dict

    cam0 = camera_from_dict(views[0]["camera"])
    v0, v1 = views
    m = v1["mask"]
    X = (v1["rays"][m] * v1["depth"][m, None]) @ v1["cam_R"].T.astype(np.float64) + v1["cam_t"]
    pix, ok = cam0.project(X)
    ok &= np.isfinite(pix).all(-1) & (np.abs(pix) < 1e6).all(-1)
    pix = np.where(ok[:, None], pix, 0.0)
    u, v = np.rint(pix[:, 0]).astype(int), np.rint(pix[:, 1]).astype(int)
    ok &= (u >= 0) & (u < cam0.width) & (v >= 0) & (v < cam0.height)
    u, v = u[ok], v[ok]
    seen = v0["mask"][v, u]
    d = np.linalg.norm(X[ok], axis=-1)[seen]
    d0 = v0["depth"][v, u][seen]
    assert seen.sum() > 50
    assert np.median(np.abs(d - d0) / d0) < 0.03


def test_same_rng_same_tuple(reader, sample):
    views, rec = tp.make_tuple(reader, reader.scenes()[0], np.random.default_rng(4), CFG, K=4, bucket=(84, 112))
    assert rec == sample[1]
    for a, b in zip(views, sample[0]):
        np.testing.assert_array_equal(a["img"], b["img"])
        np.testing.assert_array_equal(a["depth"], b["depth"])


def test_fallback_gives_unaugmented_panoramas(reader):
    cfg = tp.TupleConfig(long_side=112, check_long_side=96, check_level=0, edge=1.01)  # never connected
    views, rec = tp.make_tuple(reader, reader.scenes()[0], np.random.default_rng(0), cfg, K=3, bucket=(56, 112))
    assert rec["fallback"] and rec["mode"] == "fallback" and rec["attempts"] == 2
    for v, vr in zip(views, rec["views"]):
        assert v["is_pano"] and v["aspect"] == pytest.approx(math.log(2.0))
        assert vr["model"] == "equirectangular" and v["camera"]["model"] == "equirectangular"
    assert len(set(rec["poses"])) == 3


def test_many_tuples_modes_and_models(reader):
    scene = reader.scenes()[0]
    modes, models = set(), set()
    for s in range(8):
        views, rec = tp.make_tuple(reader, scene, np.random.default_rng(100 + s), CFG, K=2, bucket=(56, 56))
        modes.add(rec["mode"])
        models.update(v["model"] for v in rec["views"])
        for v, vr in zip(views, rec["views"]):
            assert v["is_pano"] == (vr["model"] == "equirectangular")
            if not v["is_pano"]:
                assert v["aspect"] == pytest.approx(math.log(vr["width"] / vr["height"]))
    assert len(models) >= 3 and modes & {"aimed", "native"}


def test_azimuth_span_and_weights():
    from lenscope.camera_models import Equirectangular, Pinhole

    r, v = Equirectangular(width=64, height=32).ray_grid()
    assert tp.azimuth_span_deg(r, v) > 350
    r, v = Pinhole.from_fov(90.0, 64, 48).ray_grid()
    assert 60 < tp.azimuth_span_deg(r, v) < 90
    w = tp.solid_angle_weights(r, v)
    # a pinhole's solid angle per pixel is proportional to cos^3 of the off-axis angle
    ratio = (w / r[..., 2] ** 3)[5:-5, 5:-5]
    assert ratio.std() / ratio.mean() < 0.01


def test_bad_arguments(reader):
    with pytest.raises(ValueError, match="K"):
        tp.make_tuple(reader, reader.scenes()[0], np.random.default_rng(0), CFG, K=9)
    with pytest.raises(ValueError, match="bucket"):
        tp.make_tuple(reader, reader.scenes()[0], np.random.default_rng(0), CFG, K=2, bucket=(50, 50))


def test_preview_cli(reader, tmp_path, capsys):
    from lenscope.cli import main

    png = tmp_path / "preview.png"
    assert main(["preview", reader.url, "--png", str(png),
                 "--tuples", "1", "--k", "2", "--long-side", "64"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "1 tuples of 2 views" in capsys.readouterr().out
    assert main(["preview", str(reader.url), "--png", str(png), "--k", "9"]) == 2


def test_panorama_cache_is_byte_bounded(reader):
    scene = reader.scenes()[0]
    one = tp.PanoramaCache(1 << 30).get(reader, scene, [0], 0, rgb=True)[0]
    per = one.rgb.nbytes + one.depth.nbytes
    cache = tp.PanoramaCache(int(2.5 * per))
    a = cache.get(reader, scene, [0, 1], 0, rgb=True)
    assert cache.size == 2 * per
    again = cache.get(reader, scene, [0], 0, rgb=True)[0]
    assert again is a[0]  # a hit returns the cached panorama
    cache.get(reader, scene, [2], 0, rgb=True)  # evicts the least recently used (pose 1)
    assert cache.size <= cache.capacity
    assert cache.get(reader, scene, [0], 0, rgb=True)[0] is a[0]
    assert cache.get(reader, scene, [1], 0, rgb=True)[0] is not a[1]
    np.testing.assert_array_equal(one.rgb, a[0].rgb)


def test_views_are_never_finer_than_their_source(reader):
    """The source-resolution floor: a 256 px panorama has 0.71 px/deg; 112 px views asking for more
    are made at a lower resolution (then resized into the bucket), and the log says so."""
    from lenscope.camera_models import camera_from_dict
    from lenscope.camera_models.manifold import angular_resolution

    scene = reader.scenes()[0]
    floor = reader.metadata(scene)["width"] / 360.0
    lowered = 0
    for s in range(6):
        views, rec = tp.make_tuple(reader, scene, np.random.default_rng(200 + s), CFG, K=2, bucket=(56, 56))
        for v, vr in zip(views, rec["views"]):
            if rec["fallback"] or vr["model"] == "equirectangular":
                continue
            assert angular_resolution(camera_from_dict(v["camera"])) <= floor * (1 + 1e-9)
            if vr["resolution_floor"] is not None:
                lowered += 1
                assert max(vr["width"], vr["height"]) < CFG.long_side
                assert vr["resolution_floor"]["px_per_deg"] > floor
    assert lowered > 0
    off = tp.TupleConfig(**{**CFG.__dict__, "resolution_floor": False})
    _, rec = tp.make_tuple(reader, scene, np.random.default_rng(200), off, K=2, bucket=(56, 56))
    assert all(v["resolution_floor"] is None for v in rec["views"])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_mixed_depth_marks_both_sides_of_a_silhouette_only(dtype):
    h, w = 12, 16
    yy, xx = np.mgrid[0:h, 0:w]
    depth = (2.0 + 0.01 * xx + 0.005 * yy).astype(dtype)  # a gently slanted wall: never mixed
    depth[:, 9:] = 5.0  # a silhouette between columns 8 and 9
    mask = np.ones((h, w), bool)
    mask[0, 0] = False  # an invalid neighbour (glass) is left out of the comparison
    depth[0, 0] = 0.0
    mixed = tp.mixed_depth(depth, mask, 0.02, 0.02)
    assert mixed[:, 8].all() and mixed[:, 9].all()
    assert not mixed[:, :8].any() and not mixed[:, 10:].any()
    assert not tp.mixed_depth(depth, mask, 10.0, 0.0).any()
    with pytest.raises(ValueError, match="depth and mask"):
        tp.mixed_depth(depth, mask[:, :3], 0.02, 0.02)


def test_the_mixed_depth_mask_leaves_the_draws_alone(reader):
    from dataclasses import replace

    scene = reader.scenes()[0]
    on = tp.make_tuple(reader, scene, np.random.default_rng(7), CFG, K=3, bucket=(84, 112))
    off = tp.make_tuple(reader, scene, np.random.default_rng(7), replace(CFG, mixed_depth=None), K=3, bucket=(84, 112))
    assert on[1]["poses"] == off[1]["poses"]
    masked = 0
    for a, b in zip(on[0], off[0]):
        np.testing.assert_array_equal(a["img"], b["img"])  # the optics see the same mask
        assert not (a["mask"] & ~b["mask"]).any()  # the mask only removes pixels
        np.testing.assert_array_equal(a["depth"][a["mask"]], b["depth"][a["mask"]])
        masked += int(b["mask"].sum() - a["mask"].sum())
    assert masked > 0  # the furnished room has silhouettes
