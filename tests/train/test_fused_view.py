"""The compiled view pass (resample.view_pass, resample.lattice_pass) against the lattice + OpenCV path it replaces and the exact maps."""

import cv2
import numpy as np
import pytest

from lenscope.camera_models.manifold import sample_camera
from lenscope.camera_models.rotations import look_at
from lenscope.train.engine import _kernels
from lenscope.train.engine import resample as rs
from lenscope.train.engine.resample import cpu, lattice, lattice_pass, panorama_lookups, view_pass

from tuple_scenes import render_panorama

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="numba is not installed")
MODELS = ("pinhole", "opencv", "fisheye624", "eucm", "mei", "spherical_crop", "equirectangular")


def _draws(n_each, long_side, seed):
    """``n_each`` manifold cameras of every model, each with a random rotation that also looks
    across the seam and near the poles."""
    rng = np.random.default_rng(seed)
    out = {m: [] for m in MODELS}
    for _ in range(5000):
        d = sample_camera(rng, long_side=long_side, aimed=bool(rng.random() < 0.5))
        if len(out[d.camera.model_name]) < n_each:
            out[d.camera.model_name].append((d.camera, look_at(rng.normal(size=3))))
        if all(len(v) == n_each for v in out.values()):
            break
    return out


@pytest.fixture(scope="module")
def pano():
    c2w = np.eye(4)
    c2w[:3, 3] = [0.3, -0.2, 1.4]
    return rs.prepare_panorama(*render_panorama(c2w, 384))


def _reference(pano, cam, R, depth_mode="centre"):
    """The same view through the numpy lattice + OpenCV path."""
    keep = cpu._fused_resample
    cpu._fused_resample = lambda *a, **k: None
    try:
        return rs.resample(pano, cam, R, supersample=2, with_rays=True, depth_mode=depth_mode)
    finally:
        cpu._fused_resample = keep


@pytest.mark.parametrize("model", MODELS)
def test_compiled_lattice_equals_the_numpy_lattice(model):
    agree_blocked = []
    for cam, R in _draws(2, 384, 0)[model]:
        for want_rays in (True, False):
            lat = lattice._lattice(cam, R, 1536, 768, 4, 80.0, want_rays, None)
            a1, a2 = lattice.cell_modes(lat, 0.25, 0.1, want_rays)
            nu, nv, nr, b1, b2, blocked = lattice_pass.lattice_modes(cam, R, 1536, 768, 4, 0.25, 0.1, want_rays, coarse=False)
            assert nu.tobytes() == lat.nodes_u.tobytes() and nv.tobytes() == lat.nodes_v.tobytes()
            assert nr.tobytes() == lat.node_rays.tobytes()
            np.testing.assert_array_equal(b1, a1)
            np.testing.assert_array_equal(b2, a2)
            assert set(np.unique(b2)) <= {0, 1, 2, 3} and not blocked.any()
            # coarse blocks: the same nodes; a passing block's cells are interpolated, a block with no
            # valid point leaves its cells invalid (the numpy reference, testing each cell on its own
            # checks, agrees)
            cu, cvv, cr, c1, c2, blocked = lattice_pass.lattice_modes(cam, R, 1536, 768, 4, 0.25, 0.1, want_rays)
            assert cu.tobytes() == nu.tobytes() and cr.tobytes() == nr.tobytes()
            assert np.all((c1[blocked] == 0) | (c1[blocked] == 1)) and np.all(c2[blocked] == c1[blocked])
            agree_blocked.append(np.concatenate([a1[blocked] == c1[blocked], a2[blocked] == c2[blocked]]))
            assert np.mean(c2[~blocked] == a2[~blocked]) > 0.99
    agree = np.concatenate(agree_blocked)
    assert agree.size > 200 and agree.mean() > 0.99, (agree.size, agree.mean())


@pytest.mark.parametrize("model", MODELS)
def test_fused_view_matches_the_lattice_path(pano, model):
    for cam, R in _draws(3, 80, 1)[model]:
        a = rs.resample(pano, cam, R, supersample=2, with_rays=True)
        b = _reference(pano, cam, R)
        assert (a["valid"] != b["valid"]).mean() < 1e-3, model
        both = a["valid"] & b["valid"]
        # rays: interpolated as the reference does, exact where it refines, so never farther from the truth
        _, ev, er = rs.view_maps(cam, R, pano.width, pano.height, exact=True, want_rays=True)
        ok = both & ev
        assert np.abs(a["rays"] - er)[ok].max() <= np.abs(b["rays"] - er)[ok].max() + 1e-6, model
        np.testing.assert_array_equal(a["rays"][~a["valid"]], 0.0)
        # depth: the nearest pixel of the centre map; off the exact render no more often than the reference
        ex = rs.resample(pano, cam, R, supersample=2, exact=True)["depth"]
        assert (a["depth"] != ex)[ok].mean() <= (b["depth"] != ex)[ok].mean() + 1e-3, model
        assert (a["depth"] != b["depth"])[both].mean() < 5e-3, model
        np.testing.assert_array_equal(a["mask"], a["depth"] > 0)
        diff = np.abs(a["rgb"] - b["rgb"])[both]
        assert diff.mean() < 2e-3 and np.percentile(diff, 99) < 0.03, model
        assert np.all(a["rgb"][~a["valid"]] == 0) and np.all(a["depth"][~a["valid"]] == 0)


@pytest.mark.parametrize("model", MODELS)
def test_fused_2x_maps_are_within_tolerance_of_the_exact_maps(model):
    # the kernel's fixed-point 2x maps decoded back to panorama px against the exact 2x maps
    W, H = 1536, 768
    for cam, R in _draws(1, 96, 2)[model] + _draws(1, 320, 4)[model]:  # 320 px: coarse blocks pass
        nu, nv, nr, m1, m2, _ = lattice_pass.lattice_modes(cam, R, W, H, 4, 0.25, 0.1, True)
        out = view_pass.fused_view(cam, R, W, H, 4, nu, nv, nr, m1, m2, None, None, False, want_maps=True)
        e, ev, er = rs.view_maps(cam.resized(2 * cam.width, 2 * cam.height), R, W, H, exact=True, map_offset=1.0)
        got = out["map_xy"].astype(np.float64) + np.stack([out["map_frac"] % 32, out["map_frac"] // 32], -1) / 32.0
        # (under an invalid 1x pixel, whose RGB is zero, the kernel marks every 2x sample invalid)
        v2, parent = out["map_xy"][..., 0] != view_pass.OUTSIDE, np.repeat(np.repeat(out["valid"], 2, 0), 2, 1)
        assert not (v2 & ~parent).any()
        assert (v2 != ev)[parent].mean() < 1e-3, model
        both = v2 & ev
        du = np.abs(got[..., 0] - e[..., 0])
        du = np.minimum(du, W - du)
        assert np.hypot(du, got[..., 1] - e[..., 1])[both].max() <= 0.1 + 1.5 / 32, model
        # 1x validity and rays against the exact 1x grid
        e1, ev1, er1 = rs.view_maps(cam, R, W, H, exact=True, want_rays=True)
        assert (out["valid"] != ev1).mean() < 1e-3
        ok = out["valid"] & ev1
        np.testing.assert_allclose(out["rays"][ok], er1[ok], atol=1e-3)


@pytest.mark.parametrize("model", MODELS)
def test_fused_rgb_is_opencvs_lookup_of_its_own_maps(pano, model):
    # the kernel's RGB, looked up cell row by cell row, against cv2.remap of the same fixed-point
    # 2x maps and cv2.resize(INTER_AREA): the same bits
    for cam, R in _draws(2, 96, 5)[model]:
        nu, nv, nr, m1, m2, _ = lattice_pass.lattice_modes(cam, R, pano.width, pano.height, 4, 0.25, 0.1, True)
        out = view_pass.fused_view(cam, R, pano.width, pano.height, 4, nu, nv, nr, m1, m2, pano.rgb, pano.depth, False,
                               want_maps=True)
        big = cv2.remap(pano.rgb, out["map_xy"], out["map_frac"], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                        borderValue=0)
        ref = cv2.resize(big, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
        assert out["rgb"].tobytes() == ref.tobytes(), model
        assert panorama_lookups.lookup2(pano.rgb, out["map_xy"], out["map_frac"]).tobytes() == ref.tobytes(), model


def test_lookup2_is_remap_and_area_bit_for_bit():
    # random fixed-point maps reaching past every border (taps partly or wholly outside read 0)
    rng = np.random.default_rng(0)
    img = rng.uniform(0, 4, (37, 53, 3)).astype(np.float32)
    h, w = 29, 41
    xy = np.stack([rng.integers(-3, 56, (2 * h, 2 * w)), rng.integers(-3, 40, (2 * h, 2 * w))], -1).astype(np.int16)
    frac = rng.integers(0, 1024, (2 * h, 2 * w)).astype(np.uint16)
    big = cv2.remap(img, xy, frac, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    ref = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)
    assert panorama_lookups.lookup2(img, xy, frac).tobytes() == ref.tobytes()
    with pytest.raises(ValueError, match="maps must be"):
        panorama_lookups.lookup2(img, xy[:, :-1], frac)


@pytest.mark.parametrize("model", MODELS)
def test_fused_check_render_depth_is_the_valid_aware_reduction(pano, model):
    # depth_mode="supersample" (the covisibility check's renders): the four 2x nearest samples
    # reduced as downsample_depth2, identical to the lattice path up to map rounding
    low = rs.prepare_panorama(None, pano.depth[1:-1, 1:-1], pano.depth[1:-1, 1:-1] > 0)
    for cam, R in _draws(2, 48, 3)[model]:
        a = rs.resample(low, cam, R, supersample=2, with_rays=True, depth_mode="supersample")
        b = _reference(low, cam, R, depth_mode="supersample")
        assert a["rgb"] is None
        assert (a["valid"] != b["valid"]).mean() < 2e-3, model
        both = a["valid"] & b["valid"]
        assert (a["depth"] != b["depth"])[both].mean() < 5e-3, model
        assert (a["mask"] != b["mask"])[both].mean() < 5e-3, model
        # the rays of a check render are those of a final view of the same camera (to rounding)
        c = rs.resample(low, cam, R, supersample=2, with_rays=True)
        np.testing.assert_allclose(a["rays"], c["rays"], rtol=0, atol=1e-6)
        _, ev, er = rs.view_maps(cam, R, low.width, low.height, exact=True, want_rays=True)
        ok = both & ev
        assert np.abs(a["rays"] - er)[ok].max() <= np.abs(b["rays"] - er)[ok].max() + 1e-6, model


def test_exact_ties_round_as_the_float32_maps():
    # an unrotated equirect view of a panorama: maps land exactly on pixel boundaries, where the
    # nearest pixel must be the one the float32 map picks (ties to even), as in the exact render
    c2w = np.eye(4)
    c2w[:3, 3] = [0.1, 0.0, 1.2]
    pano = rs.prepare_panorama(*render_panorama(c2w, 256))
    from lenscope.camera_models import Equirectangular

    cam = Equirectangular(width=112, height=56)
    a = rs.resample(pano, cam, np.eye(3), supersample=2, with_rays=True)
    e = rs.resample(pano, cam, np.eye(3), supersample=2, with_rays=True, exact=True)
    np.testing.assert_array_equal(a["depth"], e["depth"])
