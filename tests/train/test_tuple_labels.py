"""Labels through the tuple engine: nearest ids and normals, albedo at the pixel centres, the Batch's fields.

The ground truth is analytic: box rooms with boxes (train/box_rooms.py) give the exact class,
instance and face normal of any ray, so each resampled view is checked against the exact labels of
its own rays, away from label edges (where the nearest panorama pixel may hold the other surface).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch
from camera_draws import MODELS, manifold_cameras

from lenscope.camera_models.rotations import axis_angle
from lenscope.errors import UserError
from lenscope.train.batch import Batch
from lenscope.train.box_rooms import BoxRoomReader, box_room_batch, box_room_labels
from lenscope.train.engine.pack_sources import resample_from_view
from lenscope.train.engine.resample import prepare_panorama, resample
from lenscope.train.engine.resample.labels import LABELS, check_labels, normals_to_camera
from lenscope.train.engine.tuples import LabelsMissing, TupleConfig, make_tuple, require_labels

ALL = ("normal", "semantic", "instance", "albedo")


@functools.lru_cache(maxsize=None)
def _reader(width: int = 1024) -> BoxRoomReader:
    return BoxRoomReader(seed=3, n_poses=4, width=width, objects=2)


def _pano(reader: BoxRoomReader, pose: int = 0, albedo_is_rgb: bool = False):
    arr = reader.read("boxroom", [pose], ("rgb", "depth", "mask", *ALL), level=0)
    lab = {n: arr[n][0] for n in ALL}
    if albedo_is_rgb:
        lab["albedo"] = arr["rgb"][0]
    return prepare_panorama(arr["rgb"][0], arr["depth"][0], arr["mask"][0], lab)


def _interior(ids: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Valid pixels whose 8 neighbours are valid and carry the same exact label (away from edges)."""
    p = np.pad(ids, 1, mode="edge")
    v = np.pad(valid, 1, constant_values=False)
    ok = valid.copy()
    h, w = ids.shape
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            ok &= (p[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] == ids) & v[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
    return ok


def _check_against_exact(room, c2w_view: np.ndarray, rays: np.ndarray, valid: np.ndarray, out: dict,
                         normal_frame: str) -> None:
    """Semantic and instance equal the exact labels of the view's rays on >= 99.5 % of the interior
    pixels, normals within 1 degree there (``normal_frame``: "world" or "camera")."""
    exact = box_room_labels(room, c2w_view, np.where(valid[..., None], rays, [0.0, 0.0, 1.0]))
    face = exact["semantic"].astype(np.int64) * 1000 + exact["instance"] * 10 \
        + np.argmax(np.abs(exact["normal"]), -1) * 2 + (exact["normal"].sum(-1) > 0)
    inner = _interior(face, valid)
    assert inner.mean() > 0.5 * valid.mean()  # the test sees most of the view
    for name in ("semantic", "instance"):
        agree = (out[name] == exact[name])[inner].mean()
        assert agree >= 0.995, f"{name}: {agree:.4f} of the interior pixels agree"
    n_exact = exact["normal"] if normal_frame == "world" else exact["normal"] @ c2w_view[:3, :3]
    cos = np.clip((out["normal"].astype(np.float64) * n_exact).sum(-1), -1, 1)
    within = (np.degrees(np.arccos(cos)) < 1.0)[inner].mean()
    assert within >= 0.995, f"normals: {within:.4f} within 1 degree"
    assert np.all(out["semantic"][~valid] == 0) and np.all(out["normal"][~valid] == 0)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    axis = rng.normal(size=3)
    return axis_angle(axis / np.linalg.norm(axis), rng.uniform(-np.pi, np.pi))


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("exact", [False, True])
def test_nearest_labels_match_the_exact_labels_of_every_camera_model(model, exact):
    reader = _reader()
    pano = _pano(reader)
    c2w = np.asarray(reader.metadata("boxroom")["poses"][0]["c2w"])
    rng = np.random.default_rng(11)
    for cam in manifold_cameras(2, 0, 128)[model]:
        R = _rotation(rng)
        out = resample(pano, cam, R, supersample=2, with_rays=True, exact=exact)
        view = np.eye(4)
        view[:3, :3], view[:3, 3] = c2w[:3, :3] @ R, c2w[:3, 3]
        assert out["semantic"].dtype == np.uint16 and out["normal"].dtype == np.float32
        _check_against_exact(reader.room, view, out["rays"], out["valid"], out, "world")
        cam_n = normals_to_camera(out["normal"], view[:3, :3])
        _check_against_exact(reader.room, view, out["rays"], out["valid"], {**out, "normal": cam_n}, "camera")
        # the normals face the camera: n . r < 0 in the camera frame
        facing = (cam_n * out["rays"]).sum(-1)[out["valid"]]
        assert (facing < 0).mean() > 0.99


@pytest.mark.parametrize("model", MODELS)
def test_albedo_is_one_bilinear_lookup_at_the_pixel_centres(model):
    """With the RGB array as albedo: the exact path's albedo is the exact 1x RGB resampling bit for
    bit; the fused pass's and the numpy path's come from centre maps within the lattice's tolerance."""
    pano = _pano(_reader(), albedo_is_rgb=True)
    rng = np.random.default_rng(5)
    for cam in manifold_cameras(2, 0, 128)[model]:
        R = _rotation(rng)
        exact = resample(pano, cam, R, supersample=2, exact=True)
        rgb1 = resample(pano, cam, R, supersample=1, exact=True)
        np.testing.assert_array_equal(exact["albedo"], rgb1["rgb"], err_msg=model)
        fused = resample(pano, cam, R, supersample=2)  # the fused pass
        numpy_path = resample(pano, cam, R, supersample=2, depth_mode="supersample")  # labels: not fused
        np.testing.assert_array_equal(fused["valid"], numpy_path["valid"])
        # the fused pass is exact in the cells it refines, where the numpy path interpolates
        diff = np.abs(fused["albedo"] - numpy_path["albedo"]).max(-1)
        assert (diff < 1e-4).mean() > 0.9, model
        for approx in (fused, numpy_path):  # centres within the lattice's 0.25 px of the exact ones
            assert np.abs(approx["albedo"] - exact["albedo"]).mean() < 1e-3, model


def test_labels_leave_rgb_depth_and_rays_unchanged():
    reader = _reader()
    arr = reader.read("boxroom", [1], ("rgb", "depth", "mask", *ALL))
    plain = prepare_panorama(arr["rgb"][0], arr["depth"][0], arr["mask"][0])
    full = prepare_panorama(arr["rgb"][0], arr["depth"][0], arr["mask"][0], {n: arr[n][0] for n in ALL})
    for cams in manifold_cameras(2, 0, 128).values():
        a = resample(plain, cams[0], np.eye(3), supersample=2, with_rays=True)
        b = resample(full, cams[0], np.eye(3), supersample=2, with_rays=True)
        for k in ("rgb", "depth", "mask", "valid", "rays"):
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_pack_source_labels_are_nearest_and_albedo_at_the_centres():
    from lenscope.camera_models import Pinhole, camera_from_dict

    reader = _reader(256)
    v = reader.views("boxroom")[0]
    assert v["kind"] == "pinhole"
    arr = reader.read_views("boxroom", [0], ("rgb", "depth", "mask", *ALL))
    src = camera_from_dict(v["camera"])
    R_s = np.asarray(v["c2w"])[:3, :3]
    target = Pinhole.from_fov(50.0, 160, 120)
    R_ts = axis_angle(np.array([0.0, 1.0, 0.0]), 0.05)
    labels = {n: arr[n][0] for n in ALL}
    labels["albedo"] = arr["rgb"][0]
    out = resample_from_view(arr["rgb"][0], arr["depth"][0], arr["mask"][0], src, target, R_ts, labels=labels)
    one = resample_from_view(arr["rgb"][0], arr["depth"][0], arr["mask"][0], src, target, R_ts, supersample=1)
    np.testing.assert_array_equal(out["albedo"], np.where(out["valid"][..., None], one["rgb"], 0.0))
    view = np.eye(4)
    view[:3, :3], view[:3, 3] = R_s @ R_ts, np.asarray(v["c2w"])[:3, 3]
    _check_against_exact(reader.room, view, out["rays"], out["valid"] & out["mask"], out, "world")


def _tuples(config: TupleConfig, n: int, bucket=None, seed: int = 0):
    reader = _reader(512)
    return [make_tuple(reader, "boxroom", np.random.default_rng([seed, i]), config, K=3, bucket=bucket)
            for i in range(n)]


def test_tuples_carry_exact_labels_in_each_views_camera_frame():
    """Resampled, direct, pack-sourced and fallback views alike (native size: no bucket resize)."""
    reader = _reader(512)
    seen = set()
    for cfg in (TupleConfig(long_side=112, labels=ALL, direct_views=0.4),
                TupleConfig(long_side=112, labels=ALL, direct_tuples=1.0, direct_panoramas=0.3),
                TupleConfig(long_side=112, labels=ALL, redraws=-1),  # no attempt: the fallback panoramas
                TupleConfig(long_side=112, labels=ALL, p_aimed=0.0)):  # native walks: pack sources
        for views, rec in _tuples(cfg, 6):
            for v, vr in zip(views, rec["views"]):
                seen.add(vr["source"])
                valid = np.any(v["rays"] != 0, -1)
                _check_against_exact(reader.room, v["world_c2w"], v["rays"], valid, v, "camera")
                assert v["albedo"].shape == (3, *v["depth"].shape) and v["albedo"].dtype == np.float32
    assert {"resampled", "direct", "pack", "fallback"} <= seen


def test_labels_in_buckets_are_nearest_and_deterministic():
    cfg = TupleConfig(long_side=112, labels=ALL)
    a = _tuples(cfg, 2, bucket=(42, 56), seed=4)
    b = _tuples(cfg, 2, bucket=(42, 56), seed=4)
    plain = _tuples(TupleConfig(long_side=112), 2, bucket=(42, 56), seed=4)
    for (va, _), (vb, _), (vp, rp) in zip(a, b, plain):
        for x, y, p in zip(va, vb, vp):
            assert x["normal"].shape == (42, 56, 3) and x["semantic"].shape == (42, 56)
            assert x["albedo"].shape == (3, 42, 56)
            for n in ALL:
                np.testing.assert_array_equal(x[n], y[n], err_msg=n)
            # nearest: every id and normal in the bucket is one of the native view's
            assert set(np.unique(x["semantic"])) <= {0, 1, 2, 22, 29}
            norms = np.linalg.norm(x["normal"], axis=-1)
            assert np.all((np.abs(norms - 1) < 1e-5) | (norms == 0))
            for k in ("img", "rays", "depth", "mask", "weights"):  # labels take no draws
                np.testing.assert_array_equal(x[k], p[k], err_msg=k)


def test_batch_label_fields_and_unchanged_digest():
    cfg = TupleConfig(long_side=112, labels=ALL)
    tuples = _tuples(cfg, 2, bucket=(42, 56), seed=7)
    metas = [{"scene": "boxroom", "poses": r["poses"], "mode": r["mode"], "index": [0, 0, j]}
             for j, (_, r) in enumerate(tuples)]
    scales = [r["scale"] for _, r in tuples]
    batch = Batch.from_views([v for v, _ in tuples], metas, scales)
    assert batch.normal.shape == (2, 3, 42, 56, 3) and batch.normal.dtype == torch.float32
    assert batch.semantic.shape == (2, 3, 42, 56) and batch.semantic.dtype == torch.int64
    assert batch.instance.dtype == torch.int64 and batch.albedo.shape == (2, 3, 3, 42, 56)
    np.testing.assert_array_equal(batch.semantic[1, 2].numpy(), tuples[1][0][2]["semantic"])
    bare = [[{k: x for k, x in v.items() if k not in LABELS} for v in views] for views, _ in tuples]
    plain = Batch.from_views(bare, metas, scales)
    assert plain.normal is None and plain.semantic is None and plain.albedo is None
    d = plain.digest()
    assert batch.digest() != d
    for n in LABELS:
        batch[n] = None
    assert batch.digest() == d


def test_per_view_buckets_give_per_view_label_lists():
    cfg = TupleConfig(long_side=112, labels=("semantic", "albedo"))
    buckets = [(42, 56), (56, 42), (28, 56)]
    tuples = _tuples(cfg, 2, bucket=buckets, seed=2)
    batch = Batch.from_views([v for v, _ in tuples], [{"index": j} for j in range(2)], [1.0, 1.0])
    assert isinstance(batch.semantic, list) and [tuple(t.shape) for t in batch.semantic] == \
        [(2, 42, 56), (2, 56, 42), (2, 28, 56)]
    assert tuple(batch.albedo[1].shape) == (2, 3, 56, 42) and batch.normal is None


def test_unknown_or_missing_labels_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown label 'depthx'"):
        TupleConfig(labels=("depthx",))
    assert check_labels(["albedo", "normal"]) == ("normal", "albedo")
    reader = BoxRoomReader(seed=1, width=128, labels=("semantic",))
    with pytest.raises(LabelsMissing, match="no normal labels"):
        require_labels(reader, "boxroom", ("normal", "semantic"))
    with pytest.raises(LabelsMissing, match="no normal"):
        make_tuple(reader, "boxroom", np.random.default_rng(0), TupleConfig(labels=("normal",)), K=2)


def test_data_labels_config_and_a_shard_without_labels(tmp_path):
    from lenscope.train.config import TrainConfig
    from lenscope.train.engine.stream import TupleStream, stream_config

    from tuple_scenes import make_shard

    shard = make_shard(tmp_path, n_scenes=1, n_poses=3, width=64)
    base = {"data": {"source": "shards", "shards": [str(shard)], "image_budget": 8}}
    with pytest.raises(UserError, match=r"data.labels = \['colour'\]: unknown label 'colour'"):
        TrainConfig.from_dict({"data": {**base["data"], "labels": ["colour"]}}, "t.toml")
    from lenscope.train.trainer import build_stream

    synthetic = TrainConfig.from_dict({"data": {"labels": ["normal", "instance"], "image_budget": 8}}, "t.toml")
    batch = next(iter(build_stream(synthetic, 0, 1)))
    assert batch.normal is not None and batch.instance is not None and batch.semantic is None
    assert int(batch.instance.max()) >= 1  # the synthetic rooms' labelled boxes
    cfg = TrainConfig.from_dict({"data": {**base["data"], "labels": ["semantic", "normal"]}}, "t.toml")
    sc = stream_config(cfg)
    assert sc.tuple.labels == ("normal", "semantic")
    with pytest.raises(UserError, match=r"data.labels = \['normal', 'semantic'\]: scene .* has no normal, semantic"):
        TupleStream(str(shard), sc)
    with pytest.raises(UserError, match="set data.labels instead"):
        TrainConfig.from_dict({"data": {**base["data"], "options": {"tuple": {"labels": ["normal"]}}}}, "t.toml")


def test_box_room_batches_carry_exact_labels():
    rng = np.random.default_rng(0)
    batch = box_room_batch(rng, 2, 3, (28, 56), labels=("normal", "semantic", "instance"), objects=2)
    assert batch.semantic.dtype == torch.int64 and batch.albedo is None
    mask = batch.mask.numpy()
    n = batch.normal.numpy()
    facing = (n * batch.rays.numpy()).sum(-1)[mask]
    assert np.all(facing < 0)  # camera frame, facing the camera
    assert set(np.unique(batch.semantic.numpy()[mask])) <= {1, 2, 22, 29}
    plain = box_room_batch(np.random.default_rng(0), 2, 3, (28, 56))
    assert plain.normal is None


def test_preview_draws_a_row_per_label(tmp_path):
    import struct

    import matplotlib

    matplotlib.use("Agg")
    from lenscope.atomic import write_figure
    from lenscope.train.cli_preview import contact_sheet, palette

    heights = {}
    for name, labels in (("plain", ()), ("labels", ALL)):
        rows = _tuples(TupleConfig(long_side=56, labels=labels), 1, seed=9)
        png = write_figure(contact_sheet(rows, 3), tmp_path / f"{name}.png", dpi=40)
        heights[name] = struct.unpack(">I", png.read_bytes()[20:24])[0]
    assert heights["labels"] > 1.9 * heights["plain"]  # 3 rows + 4 label rows against 3
    ids = np.array([[0, 1, 2], [22, 29, 1]])
    col = palette(ids)
    assert np.all(col[0, 0] == 0) and np.array_equal(col[0, 1], col[1, 2]) and not np.array_equal(col[0, 1], col[0, 2])


def test_synthetic_stream_with_labels_is_deterministic_and_leaves_the_plain_stream_alone():
    from lenscope.train.box_rooms import SyntheticStream

    a = SyntheticStream(seed=3, labels=("semantic", "normal"), objects=2)
    b = SyntheticStream(seed=3, labels=("semantic", "normal"), objects=2)
    assert a.batch(1).digest() == b.batch(1).digest() and a.batch(1).semantic is not None
    plain = SyntheticStream(seed=3)
    assert plain.fingerprint != a.fingerprint and plain.batch(1).semantic is None
    assert plain.fingerprint == SyntheticStream(seed=3, labels=()).fingerprint


@pytest.mark.parametrize("model", ["pinhole", pytest.param("fisheye624", marks=pytest.mark.slow), "equirectangular"])
def test_the_torch_path_resamples_labels_like_the_cpu_path(model):
    from lenscope.train.engine.resample import labels_to_torch, panorama_to_torch, resample_torch

    pano = _pano(_reader(), albedo_is_rgb=True)
    pt, lt = panorama_to_torch(pano), labels_to_torch(pano)
    rng = np.random.default_rng(8)
    for cam in manifold_cameras(2, 0, 128)[model]:
        R = _rotation(rng)
        a = resample(pano, cam, R, supersample=2, exact=True)
        b = resample_torch(pt, cam, R, supersample=2, labels_t=lt)
        b1 = resample_torch(pt, cam, R, supersample=1)
        both = a["valid"] & b["valid"].numpy()
        for name in ("semantic", "instance"):
            assert (b[name].numpy() == a[name])[both].mean() > 0.995, name
        cos = (b["normal"].numpy() * a["normal"]).sum(-1)[both & (a["semantic"] > 0)]
        assert (cos > np.cos(np.radians(1.0))).mean() > 0.995
        np.testing.assert_allclose(b["albedo"].numpy(), b1["rgb"].numpy())  # albedo = rgb at 1x: the same lookup


def test_packed_nearest_labels_round_trip_and_rotate_like_the_numpy_path():
    from lenscope.train.engine.resample import labels as L

    rng = np.random.default_rng(4)
    n = rng.normal(size=(7, 9, 3)).astype(np.float32)
    sem = rng.integers(0, 65535, (7, 9)).astype(np.uint16)
    inst = rng.integers(0, 65535, (7, 9)).astype(np.uint16)
    packed = L.pack_nearest({"normal": n, "semantic": sem, "instance": inst})
    R = _rotation(rng)
    out = L.unpack_nearest(packed, ("normal", "semantic", "instance"), R)
    np.testing.assert_array_equal(out["semantic"], sem)
    np.testing.assert_array_equal(out["instance"], inst)
    np.testing.assert_allclose(out["normal"], L.normals_to_camera(n, R), rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(L.unpack_nearest(packed, ("normal",))["normal"], n)
    idx = np.array([[0, 5, -1], [62, 3, 10]])
    got = L.take_packed(packed, idx)
    np.testing.assert_array_equal(got[0, 1], packed.reshape(-1, 4)[5])
    assert np.all(got[0, 2] == 0) and got.shape == (2, 3, 4)


def test_box_room_classes_are_the_scene_classes():
    from lenscope.generator.semantics import semantic_id
    from lenscope.train import box_rooms

    assert (box_rooms.WALL, box_rooms.FLOOR, box_rooms.CEILING, box_rooms.BOX_CLASS) == \
        tuple(semantic_id(n) for n in ("wall", "floor", "ceiling", "box"))
