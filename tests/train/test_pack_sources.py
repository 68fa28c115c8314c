"""First-generation sources: manifold views resampled from the sharpest covering pinhole render."""

import numpy as np
import pytest

from lenscope.camera_models import Fisheye624, Pinhole
from lenscope.camera_models.manifold import angular_resolution
from lenscope.camera_models.rotations import axis_angle
from lenscope.shards.reader import ShardReader
from lenscope.shards.writer import write_shard
from lenscope.train.engine import pack_sources as ps
from lenscope.train.engine import tuples as tp
from lenscope.train.engine.resample import prepare_panorama, resample

from synthetic_scenes import make_scene_dir

SOURCE = Pinhole.from_fov(90.0, 160, 120)


@pytest.mark.parametrize("supersample", [1, 2])
def test_covers_agrees_with_every_ray(supersample):
    rng = np.random.default_rng(0)
    for fov in (40.0, 60.0, 85.0, 120.0):
        target = Pinhole.from_fov(fov, 24, 18)
        for _ in range(10):
            R = axis_angle(rng.normal(size=3), float(rng.uniform(0, 0.6)))
            pix, ok = ps._source_pixels(target, R, SOURCE, supersample)
            every = bool(ok.all() and ps._inside(pix, SOURCE))
            assert ps.covers(target, R, SOURCE, supersample) == every
    assert ps.covers(Pinhole.from_fov(40.0, 24, 18), np.eye(3), SOURCE)
    assert not ps.covers(Pinhole.from_fov(120.0, 24, 18), np.eye(3), SOURCE)
    # a target with rays outside its image circle is tested ray by ray
    assert not ps.covers(Fisheye624.from_fov(180.0, 16, 16), np.eye(3), SOURCE)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_a_view_resampled_from_its_own_source_is_the_source(dtype):
    rng = np.random.default_rng(1)
    h, w = SOURCE.height, SOURCE.width
    rgb = rng.uniform(0, 1, (h, w, 3)).astype(dtype)
    depth = rng.uniform(1, 3, (h, w)).astype(dtype)
    mask = rng.uniform(size=(h, w)) > 0.1
    out = ps.resample_from_view(rgb, depth, mask, SOURCE, SOURCE, np.eye(3), supersample=1)
    np.testing.assert_array_equal(out["mask"], mask)
    np.testing.assert_array_equal(out["depth"], np.where(mask, depth, 0).astype(np.float32))
    np.testing.assert_allclose(out["rgb"], rgb, atol=1e-5)
    np.testing.assert_allclose(out["rays"], np.asarray(SOURCE.ray_grid()[0]), atol=1e-6)
    assert ps.resample_from_view(rgb, depth, mask, SOURCE, SOURCE, np.eye(3))["rgb"].shape == (h, w, 3)


@pytest.fixture(scope="module")
def pack_reader(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sharp")
    cams = [("pinhole0", "pinhole", Pinhole.from_fov(150.0, 320, 240)), ("pinhole1", "pinhole", SOURCE),
            ("fisheye0", "fisheye", Fisheye624.from_fov(180.0, 32, 32))]
    d = make_scene_dir(tmp, "s0", width=256, height=128, n_poses=4, views=True, cameras=cams)
    write_shard([d], tmp / "s.tar")
    return ShardReader(tmp / "s.tar")


def test_a_pack_view_sees_what_the_panorama_sees(pack_reader):
    from lenscope.camera_models.manifold import sample_camera

    scene = pack_reader.scenes()[0]
    meta = pack_reader.views(scene)
    poses = pack_reader.poses(scene)
    pano_ppd = pack_reader.metadata(scene)["width"] / 360.0
    cfg = tp.TupleConfig(long_side=112)
    rng = np.random.default_rng(5)
    checked = 0
    for j, m in enumerate(meta):
        if m["kind"] != "pinhole":
            continue
        k = m["pose"]
        R_view = np.asarray(m["c2w"])[:3, :3] @ axis_angle(rng.normal(size=3), 0.05)
        draw = sample_camera(rng, long_side=112)
        while draw.record["model"] not in ("pinhole", "opencv") or draw.record["fov_deg"] > 60:
            draw = sample_camera(rng, long_side=112)
        out = tp.pack_source(meta, k, draw, R_view, pano_ppd)
        assert out.record["source"] == "pack"
        src = meta[out.record["view_index"]]
        assert src["pose"] == k and src["kind"] == "pinhole"
        # the sharpest covering render: the 320 px one wherever it covers the view
        big = [i for i, v in enumerate(meta) if v["pose"] == k and v["name"] == "pinhole0"][0]
        if ps.covers(out.camera, np.asarray(meta[big]["c2w"])[:3, :3].T @ R_view,
                     Pinhole.from_fov(150.0, 320, 240)):
            assert out.record["view_index"] == big
        assert angular_resolution(out.camera) <= ps.pack_px_per_deg(src) * (1 + 1e-6)
        view = tp.pack_view(pack_reader, scene, out, R_view, cfg)
        arr = pack_reader.read(scene, [k], ("rgb", "depth", "mask"), level=0)
        pano = prepare_panorama(arr["rgb"][0], arr["depth"][0], arr["mask"][0])
        ref = resample(pano, out.camera, poses[k][:3, :3].T @ R_view, supersample=1, with_rays=True)
        both = ref["mask"] & view["mask"]
        assert both.mean() > 0.3
        assert np.median(np.abs(ref["depth"][both] - view["depth"][both]) / view["depth"][both]) < 0.02
        np.testing.assert_allclose(view["rays"], np.asarray(out.camera.ray_grid()[0]), atol=1e-6)  # its own rays
        checked += 1
    assert checked >= 4


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_first_generation_tuples_name_their_pack_sources(pack_reader):
    scene = pack_reader.scenes()[0]
    on = tp.TupleConfig(long_side=112, check_long_side=96, check_level=0)
    off = tp.TupleConfig(long_side=112, check_long_side=96, check_level=0, pack_sources=False)
    sources, floored = [], {"on": 0, "off": 0}
    for s in range(40):
        for name, cfg in (("on", on), ("off", off)):
            rec = tp.make_tuple(pack_reader, scene, np.random.default_rng(s), cfg, K=2, bucket=(42, 56))[1]
            floored[name] += sum(r["resolution_floor"] is not None for r in rec["views"])
            if name == "on":
                sources += [(r["source"], r["view"], r["model"]) for r in rec["views"]]
    packed = [x for x in sources if x[0] == "pack"]
    assert packed and all(view is not None and model in ("pinhole", "opencv") for _, view, model in packed)
    assert all(src != "pack" for src, _, _ in sources if src == "fallback")
    assert floored["on"] < floored["off"]  # pinholes sharper than the panorama keep more views' resolution
