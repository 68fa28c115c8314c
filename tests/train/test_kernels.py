"""The fused numba kernels against the numpy reference they replace."""

import numpy as np
import pytest
from camera_draws import MODELS, manifold_cameras

from lenscope.camera_models import compiled
from lenscope.camera_models.manifold import sample_camera
from lenscope.camera_models.rotations import random_rotation
from lenscope.train.engine import _kernels, ca_kernels, optics_kernels, weights_kernels
from lenscope.train.engine import optics as op
from lenscope.train.engine.resample import exact_map, lattice

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="numba is not installed")


@pytest.mark.parametrize("model", MODELS)
def test_fused_exact_map_equals_the_numpy_chain(model):
    rng = np.random.default_rng(1)
    for cam in manifold_cameras()[model]:
        R = random_rotation(rng)
        pix = rng.uniform(-1.5, 1.0, (4000, 2)) * [cam.width, cam.height] + [cam.width * 0.25, cam.height * 0.25]
        pix = np.concatenate([pix, cam.pixel_grid().reshape(-1, 2)])
        ue, ve, va, ra = exact_map.exact_map(cam, R, pix, 3072, 1536)
        nu, nv, nva, nra = lattice._exact_map_numpy(cam, R, pix, 3072, 1536)
        # validity equal except at the valid area's rim (Newton residuals at the tolerance)
        assert (va != nva).mean() < 1e-3, model
        both = va & nva
        du = np.abs(np.mod(ue - nu + 1536, 3072) - 1536)[both]
        assert du.max() < 1e-6 and np.abs(ve - nv)[both].max() < 1e-6, model
        assert np.abs(ra - nra)[both].max() < 1e-9, model
        np.testing.assert_array_equal(ra[~va], np.broadcast_to([0.0, 0.0, 1.0], ra[~va].shape))


def _bits(*arrays) -> bytes:
    return b"".join(np.ascontiguousarray(a).tobytes() for a in arrays)


def _eval(spec, R, pix, stop):
    """The kernels' exact map of the points ``pix`` (N, 2) with a given Newton stop, as one batch."""
    model, p, tab, r_tab = spec
    n = len(pix)
    out = (np.empty(n), np.empty(n), np.empty(n, dtype=np.bool_), np.empty((n, 3)))
    exact_map.eval_batch(model, p, tab, r_tab, R, 3072.0, 1536.0, np.ascontiguousarray(pix[:, 0]),
                         np.ascontiguousarray(pix[:, 1]), n, stop, *out)
    return out


@pytest.mark.parametrize("model", MODELS)
def test_fused_exact_map_blocks_equal_each_point_alone(model):
    """The exact map steps its points in blocks side by side (each point's Newton solve stopping on
    its own test): every point's bits are those of the point evaluated alone, wherever it sits."""
    from lenscope.camera_models import Fisheye624

    rng = np.random.default_rng(5)
    cams = list(manifold_cameras()[model])
    if model == "fisheye624":  # the solve's short cuts: no tangential / thin-prism terms, no radial ones
        cams += [Fisheye624.from_fov(150.0, 96, 96, k0=0.02, k1=-0.003), Fisheye624.from_fov(150.0, 96, 96)]
    for cam in cams:
        spec = exact_map.camera_params(cam)
        R = random_rotation(rng)
        # 37 points (two whole blocks and a part one), inside, on the rim and outside the valid area
        pix = rng.uniform(-0.6, 1.6, (37, 2)) * [cam.width, cam.height]
        stop = compiled.newton_stop(spec[0], spec[1], pix[:, 0].min(), pix[:, 0].max(), pix[:, 1].min(),
                                    pix[:, 1].max())
        whole = _eval(spec, R, pix, stop)
        for i in range(len(pix)):
            assert _bits(*(a[i] for a in whole)) == _bits(*_eval(spec, R, pix[i:i + 1], stop)), (model, i)
        order = rng.permutation(len(pix))
        assert _bits(*(a[order] for a in whole)) == _bits(*_eval(spec, R, pix[order], stop)), model


@pytest.mark.parametrize("model", [pytest.param("spherical_crop", marks=pytest.mark.slow), "equirectangular"])
def test_fused_spherical_tables_change_no_bit(model):
    """The spherical models' sines and cosines come from per-camera tables at quarter pixels (every
    lattice node, check, 1x centre and 2x sample): the same bits as libm's at those positions."""
    rng = np.random.default_rng(6)
    for cam in manifold_cameras()[model]:
        spec = exact_map.camera_params(cam)
        bare = (spec[0], spec[1], np.zeros(0), np.zeros(0))  # no table: libm everywhere
        R = random_rotation(rng)
        q = rng.integers(-4 * 12, 4 * (max(cam.width, cam.height) + 12), (500, 2)) / 4.0  # quarter px, past the edges
        pix = np.concatenate([q, rng.uniform(-3.0, cam.width + 3.0, (50, 2))])  # and others (no entry)
        assert _bits(*_eval(spec, R, pix, 0.0)) == _bits(*_eval(bare, R, pix, 0.0)), model


def _optics_tail_pair(shape, scale, gains, seed):
    """The fused optics tail and the step-by-step float32 numpy chain on one random image."""
    rng = np.random.default_rng(seed)
    x = (rng.random(shape) ** 2 * scale).astype(np.float32)
    gains = np.array(gains, np.float32)
    draws = op.noise_draws(np.random.default_rng(seed + 1), x.size)
    ref = op.srgb_encode(op.add_noise(x * gains, 1e-3, 1e-5, draws))
    got = optics_kernels.optics_tail(x.copy(), gains, 1e-3, 1e-5, draws, op.NORMAL_LUT, op._LINEAR_LIMIT, op._FIX_AT_ONE)
    return got, ref


def test_fused_optics_tail_equals_the_numpy_steps():
    got, ref = _optics_tail_pair((37, 29, 3), 2.0, [1.2, 0.9, 1.4], 3)
    np.testing.assert_allclose(got, ref, atol=2e-7, rtol=0)


def test_fused_row_and_image_normalisation_are_bit_identical():
    rng = np.random.default_rng(7)
    r = rng.normal(size=(50, 40, 3)).astype(np.float32)
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    ref = r * (np.float32(1.0) / np.maximum(np.sqrt(x * x + y * y + z * z), np.float32(1e-12)))[..., None]
    np.testing.assert_array_equal(weights_kernels.normalise_rows(r.copy()), ref)
    from lenscope.train.engine.tuples import IMAGENET_MEAN, IMAGENET_STD
    img = rng.random((30, 20, 3), dtype=np.float32)
    ref = np.ascontiguousarray(((img - IMAGENET_MEAN) / IMAGENET_STD).transpose(2, 0, 1))
    np.testing.assert_array_equal(weights_kernels.normalise_chw(img, IMAGENET_MEAN, IMAGENET_STD), ref)


def test_tuples_with_and_without_the_kernels_have_the_same_geometry(tmp_path, monkeypatch):
    """Same seeds with the fused kernels and with the numpy reference: same plan, cameras and poses,
    rays within the lattice's ray tolerance, depth and masks equal up to 0.1 % of the pixels, the same optics parameters
    (the metered exposure within 1e-3 EV)."""
    from lenscope.shards.reader import ShardReader
    from lenscope.train.engine.tuples import TupleConfig, make_tuple

    from tuple_scenes import make_shard

    reader = ShardReader(make_shard(tmp_path, n_scenes=1, n_poses=4, width=256))
    scene = reader.scenes()[0]
    cfg = TupleConfig(long_side=112, check_long_side=48)
    runs = []
    for fused in (True, False):
        monkeypatch.setattr(_kernels, "AVAILABLE", fused)
        runs.append([make_tuple(reader, scene, np.random.default_rng(s), cfg, K=3, bucket=(84, 112)) for s in range(3)])
    for (va, ra), (vb, rb) in zip(*runs):
        assert ra["poses"] == rb["poses"] and ra["mode"] == rb["mode"]
        for a, b, xa, xb in zip(va, vb, ra["views"], rb["views"]):
            assert xa["model"] == xb["model"] and xa["fov_deg"] == xb["fov_deg"]
            # the exposure is metered on RGB whose lookups differ by the maps' rounding (float64 in the kernel)
            assert {k: v for k, v in xa["optics"].items() if k not in ("wb_gains", "ev")} == \
                   {k: v for k, v in xb["optics"].items() if k not in ("wb_gains", "ev")}
            assert abs(xa["optics"]["ev"] - xb["optics"]["ev"]) < 1e-3
            np.testing.assert_array_equal(a["cam_R"], b["cam_R"])
            np.testing.assert_array_equal(a["cam_t"], b["cam_t"])
            # rays: the same where both interpolate; the view kernel is exact in every cell it
            # refines, where the reference interpolates within its ray tolerance (0.05 px of angle)
            dr = np.abs(a["rays"] - b["rays"]).max(-1)
            assert np.mean(dr < 1e-5) > 0.9 and dr.max() < 1e-3
            assert (a["mask"] != b["mask"]).mean() <= 1e-3
            both = a["mask"] & b["mask"]
            assert (a["depth"][both] != b["depth"][both]).mean() <= 1e-3
            assert np.abs(a["img"] - b["img"]).mean() < 1e-3


@pytest.mark.slow
def test_srgb_pow_is_correctly_rounded_on_every_float32_of_the_power_branch():
    """Exhaustive: every float32 in (0.0031308, 1] (70M values); libm's powf misses on some."""
    lo = int(np.array([0.0031308], np.float32).view(np.uint32)[0])
    hi = int(np.array([1.0], np.float32).view(np.uint32)[0])
    ok = optics_kernels
    mine, libm = ok._pow_reference_mismatches(lo, hi, ok.SRGB_EXPO, ok.POW_INV, ok.POW_C, ok.POW_E2, ok.POW_SERIES)
    assert mine == 0
    assert libm < 1e-3 * (hi - lo + 1)  # the previous kernel's powf: 1 ulp off on ~0.065 %


def test_fused_optics_tail_within_one_ulp_of_the_float32_chain():
    got, ref = _optics_tail_pair((300, 200, 3), 1.3, [1.1, 1.0, 0.8], 5)
    # the power is correctly rounded here, numpy's / libm's float32 power within 1 ulp of it: the
    # sRGB values differ by at most 2 ulps (1.055 p - 0.055), on a small share of the values
    assert np.abs(got - ref).max() <= 2 * np.spacing(np.float32(1.0))
    assert (got != ref).mean() < 2e-3


def test_fused_optics_tail_blocks_equal_each_value_alone():
    """The tail's blocks of 24 values give every value the same bits wherever it sits: the whole
    image at once (whole blocks and a padded last one) against each pixel alone (a padded block)."""
    rng = np.random.default_rng(8)
    x = (rng.random((9, 13, 3)) ** 2 * 1.6).astype(np.float32)  # 351 values: 14 blocks and 15 left
    x[0, :4] = [[0.0, 1.0, 2.0], [0.003, 0.0031308, 0.0032], [1e-30, 0.5, 0.999], [3.0, -0.1, 0.25]]
    gains = np.array([1.3, 0.95, 1.1], np.float32)
    draws = op.noise_draws(np.random.default_rng(9), x.size)
    args = (gains, 2e-3, 1e-5)
    whole = optics_kernels.optics_tail(x.copy(), *args, draws, op.NORMAL_LUT, op._LINEAR_LIMIT, op._FIX_AT_ONE)
    flat_x, flat_d = x.reshape(-1, 3), draws.reshape(-1, 3)
    each = np.stack([optics_kernels.optics_tail(flat_x[i:i + 1].copy(), *args, np.ascontiguousarray(flat_d[i]),
                                                op.NORMAL_LUT, op._LINEAR_LIMIT, op._FIX_AT_ONE)[0]
                     for i in range(flat_x.shape[0])]).reshape(x.shape)
    np.testing.assert_array_equal(whole, each)
    assert whole.min() >= 0.0 and whole.max() <= 1.0 and (whole == 1.0).any() and (whole == 0.0).any()


def _ray_grids(n=24, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        d = sample_camera(rng, long_side=int(rng.integers(40, 160)))
        _, valid, rays = lattice.view_maps(d.camera, np.eye(3), 2, 1, step=8, want_rays=True, want_maps=False)
        out.append((rays, valid))
    r = rng.normal(size=(40, 50, 3)).astype(np.float32)
    out += [(r, rng.random((40, 50)) > 0.3), (r, np.zeros((40, 50), bool)), (r, np.ones((40, 50), bool))]
    return out


def test_fused_solid_angle_weights_are_bit_identical(monkeypatch):
    from lenscope.train.engine import tuples as T
    for r, v in _ray_grids():
        a = T.solid_angle_weights(r, v)
        monkeypatch.setattr(_kernels, "AVAILABLE", False)
        b = T.solid_angle_weights(r, v)
        monkeypatch.setattr(_kernels, "AVAILABLE", True)
        assert a.dtype == b.dtype == np.float32
        np.testing.assert_array_equal(a, b)


def test_fused_bucket_rays_and_masking_are_bit_identical(monkeypatch):
    from lenscope.train.engine import buckets as bk
    for r, v in _ray_grids(12, seed=3):
        for hw in ((28, 42), (2 * r.shape[0], r.shape[1] + 14)):
            a = bk.resize_rays(r, *hw)
            monkeypatch.setattr(_kernels, "AVAILABLE", False)
            b = bk.resize_rays(r, *hw)
            monkeypatch.setattr(_kernels, "AVAILABLE", True)
            np.testing.assert_array_equal(a, b)
        # the whole bucket resize (rays, nearest depth / mask / validity) in one pass
        rng = np.random.default_rng(r.shape[0])
        view = {"rgb": rng.random(r.shape, dtype=np.float32), "rays": np.where(v[..., None], r, 0).astype(np.float32),
                "depth": rng.uniform(0.5, 9, v.shape).astype(np.float32), "mask": v & (rng.random(v.shape) < 0.9),
                "valid": v}
        for hw in ((28, 42), (2 * r.shape[0], r.shape[1] + 14), r.shape[:2]):
            a = bk.resize_view(view, *hw)
            monkeypatch.setattr(_kernels, "AVAILABLE", False)
            b = bk.resize_view(view, *hw)
            monkeypatch.setattr(_kernels, "AVAILABLE", True)
            for k in ("rgb", "rays", "depth", "mask", "valid"):
                assert a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes(), (k, hw)
        x = r.copy()
        x[~v] = 0.0
        np.testing.assert_array_equal(weights_kernels.zero_outside(r.copy(), v), x)
        d = r[..., 0].copy()
        d[~v] = 0.0
        np.testing.assert_array_equal(weights_kernels.zero_outside(r[..., 0].copy(), v), d)


def _check_views(n=6, seed=0):
    """Check views (96 px, 2x supersampled depth) of manifold cameras from two poses of a box room."""
    from lenscope.train.engine.covis_online import CheckView
    from lenscope.train.engine.resample import prepare_panorama, resample

    from tuple_scenes import render_panorama

    rng = np.random.default_rng(seed)
    poses = []
    for centre in ([0.0, 0.0, 1.4], [0.5, 0.3, 1.3]):
        c2w = np.eye(4)
        c2w[:3, 3] = centre
        poses.append((c2w, prepare_panorama(*render_panorama(c2w, 256))))
    views = []
    for k in range(n):
        c2w, pano = poses[k % 2]
        cam = sample_camera(rng, long_side=96).camera
        R = random_rotation(rng) if k % 3 else np.eye(3)
        out = resample(pano, cam, c2w[:3, :3].T @ R, supersample=2, with_rays=True, depth_mode="supersample")
        views.append(CheckView(cam, out["rays"], out["depth"], out["mask"], R, c2w[:3, 3].copy()))
    return views


def test_fused_covisibility_equals_the_numpy_path(monkeypatch):
    from lenscope.train.engine import covis_online as co

    views = _check_views()
    got = {}
    for fused in (True, False):
        monkeypatch.setattr(_kernels, "AVAILABLE", fused)
        got[fused] = [co.directional_covisibility(a, b) for a in views for b in views]
    assert got[True] == got[False]
    assert any(0.0 < c < 1.0 for c in got[True])


def test_fused_ca_and_vignetting_are_bit_identical():
    rng = np.random.default_rng(3)
    for H, W in ((392, 518), (37, 61), (518, 294)):
        rgb = rng.uniform(0.0, 2.0, (H, W, 3)).astype(np.float32)
        rgb[rng.uniform(size=(H, W)) < 0.01] = np.nan
        rays = rng.normal(size=(H, W, 3))
        rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
        for dtype in (np.float32, np.float64):
            for ca, s in ((0.003, 0.4), (0.001, 0.0), (0.004, 0.25), (float(rng.uniform(0, 0.004)), 0.1)):
                ref = op.vignetting(op.lateral_ca(rgb, ca), rays.astype(dtype), s)
                out = ca_kernels.ca_vignette(rgb, ca, rays.astype(dtype), s)
                assert out.tobytes() == ref.tobytes(), (H, W, dtype, ca, s)


def test_apply_optics_with_the_fused_ca_and_vignetting_is_unchanged(monkeypatch):
    """apply_optics with the fused CA merge + vignetting against the same call with the numpy merge
    and vignetting in its place: the same bytes and record; the input is not written."""
    rng = np.random.default_rng(4)
    rgb = rng.uniform(0.0, 2.0, (60, 80, 3)).astype(np.float32)
    rays = rng.normal(size=(60, 80, 3)).astype(np.float32)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    mask = rng.uniform(size=(60, 80)) < 0.9
    keep = rgb.copy()
    fused = [op.apply_optics(rgb, rays, mask, np.random.default_rng(s), is_pano=s == 3) for s in range(6)]
    assert rgb.tobytes() == keep.tobytes()
    monkeypatch.setattr(ca_kernels, "ca_vignette", lambda x, ca, rays, s: op.vignetting(op.lateral_ca(x, ca), rays, s))
    for s, (a, ra) in enumerate(fused):
        b, rb = op.apply_optics(rgb, rays, mask, np.random.default_rng(s), is_pano=s == 3)
        assert ra == rb and a.tobytes() == b.tobytes()


def test_fused_tuple_scale_is_bit_identical(monkeypatch):
    from lenscope.train.engine import tuples as T
    rng = np.random.default_rng(4)
    views, poses = [], []
    for r, v in _ray_grids(6, seed=5):
        depth = rng.uniform(0.3, 12.0, v.shape).astype(np.float32)
        views.append({"rays": r, "depth": depth, "mask": v & (rng.random(v.shape) < 0.8)})
        poses.append((random_rotation(rng), rng.normal(size=3)))
    a = T.tuple_scale(views, poses)
    monkeypatch.setattr(_kernels, "AVAILABLE", False)
    b = T.tuple_scale(views, poses)
    assert a == b and a > 0
