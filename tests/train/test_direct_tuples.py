"""Direct (first-generation) views in the tuple engine: direct tuples, direct views mixed into
resampled tuples, their geometry against the panoramas, and what the sampling log says."""

import numpy as np
import pytest

from lenscope.camera_models import camera_from_dict
from lenscope.shards.reader import ShardReader
from lenscope.shards.writer import write_shard
from lenscope.train.engine import tuples as tp
from lenscope.train.engine.resample import prepare_panorama, resample

from synthetic_scenes import make_scene_dir

LONG = 56


def _pack_shard(tmp, n_poses: int) -> ShardReader:
    """A reader of one synthetic generation-1 scene (256x128 panoramas, direct views) of ``n_poses``."""
    d = make_scene_dir(tmp, "s0", width=256, height=128, n_poses=n_poses, views=True)
    write_shard([d], tmp / "s.tar")
    return ShardReader(tmp / "s.tar")


@pytest.fixture(scope="module")
def reader(tmp_path_factory):
    return _pack_shard(tmp_path_factory.mktemp("direct"), 4)


def _points(view):
    m = view["mask"]
    return (view["rays"][m] * view["depth"][m, None]) @ view["cam_R"].T.astype(np.float64) + view["cam_t"], m


def test_direct_tuples_serve_the_renders_unresampled(reader):
    scene = reader.scenes()[0]
    cfg = tp.TupleConfig(long_side=LONG, direct_tuples=1.0, direct_panoramas=0.0)
    meta = reader.views(scene)
    for seed in range(4):
        views, rec = tp.make_tuple(reader, scene, np.random.default_rng(seed), cfg, K=2, bucket=None)
        assert rec["mode"] == "direct" and not rec["fallback"]
        assert [v["source"] for v in rec["views"]] == ["direct", "direct"]
        names = [(m["pose"], m["name"]) for m in meta]
        for v, r, k in zip(views, rec["views"], rec["poses"]):
            j = names.index((k, r["view"]))
            cam = camera_from_dict(meta[j]["camera"])
            scale = min(1.0, LONG / max(cam.width, cam.height))
            assert v["depth"].shape == (round(cam.height * scale), round(cam.width * scale))
            # no resampling: at native size the depth is the render's, pixel for pixel, less the
            # pixels at silhouettes (the mixed-depth mask)
            if scale == 1.0:
                raw = reader.read_views(scene, [j], ("depth", "mask"))
                keep = raw["mask"][0] & ~tp.mixed_depth(raw["depth"][0], raw["mask"][0], *cfg.mixed_depth)
                np.testing.assert_array_equal(v["mask"], keep)
                np.testing.assert_array_equal(v["depth"], np.where(keep, raw["depth"][0], 0.0))
        # the walk is connected on the views' offline covisibility
        assert min(rec["covisibility"][0][1], rec["covisibility"][1][0]) >= cfg.fallback_tau


def test_direct_tuples_show_the_packs_panoramas_too(reader):
    scene = reader.scenes()[0]
    every = tp.TupleConfig(long_side=LONG, direct_tuples=1.0, direct_panoramas=1.0)
    views, rec = tp.make_tuple(reader, scene, np.random.default_rng(0), every, K=2, bucket=(28, 56))
    assert [v["source"] for v in rec["views"]] == ["panorama", "panorama"] and all(v["is_pano"] for v in views)
    some = tp.TupleConfig(long_side=LONG, direct_tuples=1.0)  # one render in eight, as in a pack
    sources = [v["source"] for s in range(16)
               for v in tp.make_tuple(reader, scene, np.random.default_rng(s), some, K=2, bucket=(42, 56))[1]["views"]]
    assert 0 < sources.count("panorama") < sources.count("direct")


def test_direct_views_agree_with_the_panorama_they_stand_beside(reader):
    # resampling the pose's panorama through a direct view's camera gives that view's geometry
    scene = reader.scenes()[0]
    meta = reader.views(scene)
    poses = reader.poses(scene)
    for j in range(len(meta)):
        v = meta[j]
        cam = camera_from_dict(v["camera"])
        arr = reader.read(scene, [v["pose"]], ("rgb", "depth", "mask"), level=0)
        pano = prepare_panorama(arr["rgb"][0], arr["depth"][0], arr["mask"][0])
        R = poses[v["pose"]][:3, :3].T @ np.asarray(v["c2w"])[:3, :3]
        out = resample(pano, cam, R, supersample=1, with_rays=True)
        direct = reader.read_views(scene, [j], ("depth", "mask"))
        both = out["mask"] & direct["mask"][0]
        assert both.mean() > 0.3
        rel = np.abs(out["depth"][both] - direct["depth"][0][both]) / direct["depth"][0][both]
        assert np.median(rel) < 0.01, (j, float(np.median(rel)))


def test_mixed_tuples_log_which_views_are_direct(reader):
    scene = reader.scenes()[0]
    cfg = tp.TupleConfig(long_side=LONG, direct_views=0.5, check_level=0)
    sources = []
    for seed in range(12):
        views, rec = tp.make_tuple(reader, scene, np.random.default_rng(seed), cfg, K=2, bucket=(42, 56))
        sources += [v["source"] for v in rec["views"]]
        for v, r in zip(views, rec["views"]):
            assert v["img"].shape == (3, 42, 56)
            assert (r["view"] is not None) == (r["source"] == "direct")
    assert "direct" in sources and "resampled" in sources


def test_views_of_a_direct_tuple_agree_on_the_3d_scene(reader):
    scene = reader.scenes()[0]
    cfg = tp.TupleConfig(long_side=LONG, direct_tuples=1.0, direct_panoramas=0.5)
    views, rec = tp.make_tuple(reader, scene, np.random.default_rng(2), cfg, K=2, bucket=None)
    cam0 = camera_from_dict(views[0]["camera"])
    X, _ = _points(views[1])
    pix, ok = cam0.project(X)
    pix = np.where(ok[:, None], pix, 0.0)
    u, v = np.rint(pix[:, 0]).astype(int), np.rint(pix[:, 1]).astype(int)
    ok &= (u >= 0) & (u < cam0.width) & (v >= 0) & (v < cam0.height)
    seen = views[0]["mask"][v[ok], u[ok]]
    d = np.linalg.norm(X[ok], axis=-1)[seen]
    d0 = views[0]["depth"][v[ok], u[ok]][seen]
    assert seen.sum() > 20
    assert np.median(np.abs(d - d0) / d0) < 0.03


def test_without_direct_views_the_stream_is_unchanged(reader, tmp_path):
    # a scene without views: direct_tuples falls back to Algorithm 1, and probabilities of 0 draw nothing
    d = make_scene_dir(tmp_path, "plain", width=128, height=64, n_poses=3)
    write_shard([d], tmp_path / "p.tar")
    with ShardReader(tmp_path / "p.tar") as r:
        scene = r.scenes()[0]
        assert r.views(scene) == []
        _, rec = tp.make_tuple(r, scene, np.random.default_rng(0), tp.TupleConfig(long_side=LONG, direct_tuples=1.0),
                               K=2, bucket=(42, 56))
        assert rec["mode"] != "direct" and all(v["source"] != "direct" for v in rec["views"])
    scene = reader.scenes()[0]
    a = tp.make_tuple(reader, scene, np.random.default_rng(5), tp.TupleConfig(long_side=LONG), K=2, bucket=(42, 56))[1]
    b = tp.make_tuple(reader, scene, np.random.default_rng(5), tp.TupleConfig(long_side=LONG, direct_views=0.0,
                                                                                direct_tuples=0.0), K=2, bucket=(42, 56))[1]
    assert a == b


@pytest.fixture(scope="module")
def pack_reader(tmp_path_factory):
    return _pack_shard(tmp_path_factory.mktemp("packs"), 6)


def _family_shares(reader, cfg, n):
    scene = reader.scenes()[0]
    counts = {"pinhole": 0, "fisheye": 0, "panorama": 0}
    for s in range(n):
        rec = tp.make_tuple(reader, scene, np.random.default_rng(s), cfg, K=2 + s % 3, bucket=None)[1]
        assert rec["mode"] == "direct"
        for v in rec["views"]:
            counts["panorama" if v["source"] == "panorama" else ("pinhole" if v["model"] == "pinhole" else "fisheye")] += 1
    total = sum(counts.values())
    return {k: c / total for k, c in counts.items()}


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_direct_walks_serve_the_packs_mix_of_cameras(pack_reader):
    # fisheyes see more of a room, so a plain walk on the covisibility picks them more often than
    # the pack renders them; the balanced walk serves each kind at the pack's share
    kinds = [v["kind"] for v in pack_reader.views(pack_reader.scenes()[0])]
    p = 0.125
    target = {"pinhole": (1 - p) * kinds.count("pinhole") / len(kinds),
              "fisheye": (1 - p) * kinds.count("fisheye") / len(kinds), "panorama": p}
    shares = _family_shares(pack_reader, tp.TupleConfig(long_side=56, direct_tuples=1.0, direct_panoramas=p), 1000)
    for kind in target:
        assert abs(shares[kind] - target[kind]) < 0.05, (kind, shares, target)
    # a configured mix
    cfg = tp.TupleConfig(long_side=56, direct_tuples=1.0, direct_panoramas=0.0, direct_mix={"pinhole": 1, "fisheye": 1})
    shares = _family_shares(pack_reader, cfg, 300)
    assert abs(shares["fisheye"] - 0.5) < 0.05 and shares["panorama"] == 0.0
    with pytest.raises(ValueError, match="direct_mix"):
        tp.TupleConfig(direct_mix={"pinhole": -1})
