"""Resampling a panorama through any camera: maps, wrap, poles, depth exactness, supersampling, torch."""

import numpy as np
import pytest
import torch

from lenscope.camera_models import EUCM, Equirectangular, Fisheye624, OpenCV, Pinhole, SphericalCrop
from lenscope.camera_models.manifold import sample_camera
from lenscope.camera_models.rotations import look_at, roll_tilt_matrix
from lenscope.train.engine import resample as rs

from tuple_scenes import cast, render_panorama


def equirect_maps(camera, R, pano_width, pano_height, **kw):
    """``(map_u, map_v, valid)``: ``view_maps`` (no rays) split into (h, w) float32 maps."""
    muv, va, _ = rs.view_maps(camera, R, pano_width, pano_height, **kw)
    return np.ascontiguousarray(muv[..., 0]), np.ascontiguousarray(muv[..., 1]), va


def fast_ray_grid(camera, step=8, tol_ray=None):
    """``camera.ray_grid()`` through the coarse-lattice path: ``(rays (h, w, 3) float32, valid)``."""
    _, valid, rays = rs.view_maps(camera, np.eye(3), 2, 1, step=step, tol_ray=tol_ray, want_rays=True, want_maps=False)
    return rays, valid


def _cameras():
    return [
        Pinhole.from_fov(80.0, 160, 120),
        OpenCV.from_fov(100.0, 160, 120, k1=-0.05, k2=0.01),
        Fisheye624.from_fov(190.0, 128, 128),
        EUCM.from_fov(170.0, 128, 128, alpha=0.6, beta=1.0),
        SphericalCrop.from_fov(200.0, 200, 100),
        Equirectangular(width=192, height=96),
    ]


@pytest.mark.parametrize("cam", _cameras(), ids=lambda c: type(c).__name__)
def test_coarse_maps_match_exact(cam):
    W, H = 1024, 512
    R = roll_tilt_matrix(7.0, 9.0, -90.0)
    mu, mv, va = equirect_maps(cam, R, W, H, step=8, tol_px=0.05)
    eu, ev, eva = equirect_maps(cam, R, W, H, exact=True)
    np.testing.assert_array_equal(va, eva)
    du = np.abs(mu - eu)
    du = np.minimum(du, W - du)
    err = np.hypot(du, mv - ev)[va]
    assert err.max() <= 0.06, err.max()


def test_coarse_maps_with_random_manifold_draws():
    rng = np.random.default_rng(0)
    for _ in range(6):
        d = sample_camera(rng, long_side=96)
        R = look_at(rng.normal(size=3))
        mu, mv, va = equirect_maps(d.camera, R, 768, 384, step=8, tol_px=0.1)
        eu, ev, eva = equirect_maps(d.camera, R, 768, 384, exact=True)
        assert (va != eva).mean() < 1e-3
        du = np.minimum(np.abs(mu - eu), 768 - np.abs(mu - eu))
        assert np.hypot(du, mv - ev)[va & eva].max() <= 0.11


def test_fast_ray_grid_matches_camera():
    for cam in _cameras():
        rays, valid = fast_ray_grid(cam, step=8, tol_ray=1e-4)
        ref, rvalid = cam.ray_grid()
        np.testing.assert_array_equal(valid, rvalid)
        assert np.abs(rays[valid] - ref[valid]).max() < 2e-4
        # default tolerance: a twentieth of the pixel pitch (checked against a tenth)
        rays, valid = fast_ray_grid(cam, step=8)
        pitch = np.median(np.linalg.norm(np.diff(ref, axis=1), axis=-1)[rvalid[:, 1:] & rvalid[:, :-1]])
        assert np.linalg.norm(rays[valid] - ref[valid], axis=-1).max() < 0.1 * pitch


def test_longitude_wrap_blends_across_the_seam():
    H, W = 64, 128
    rgb = np.full((H, W, 3), 0.5, np.float32)
    rgb[:, 0] = 1.0
    rgb[:, -1] = 0.0
    pano = rs.prepare_panorama(rgb, np.ones((H, W), np.float32))
    cam = Pinhole.from_fov(20.0, 9, 9)  # odd width: the centre column looks exactly along -z (the seam)
    R = look_at(np.array([0.0, 0.0, -1.0]), up=np.array([0.0, -1.0, 0.0]))
    out = rs.resample(pano, cam, R, exact=True)
    assert abs(out["rgb"][4, 4, 0] - 0.5) < 0.02  # the mean of the last and the first column
    assert out["mask"].all()


def test_poles_are_smooth():
    # Panorama colour = a smooth function of the ray direction: any view must reproduce it, also at the pole.
    H, W = 256, 512
    rays, _ = Equirectangular(width=W, height=H).ray_grid()
    rgb = (0.5 + 0.5 * rays).astype(np.float32)
    pano = rs.prepare_panorama(rgb, np.ones((H, W), np.float32))
    cam = Pinhole.from_fov(60.0, 64, 64)
    R = look_at(np.array([0.0, -1.0, 1e-9]), up=np.array([0.0, 0.0, 1.0]))  # straight up (-y in the panorama frame)
    out = rs.resample(pano, cam, R)
    cr, _ = cam.ray_grid()
    ref = 0.5 + 0.5 * (cr @ R.T)
    assert np.abs(out["rgb"] - ref).max() < 0.01


def test_depth_is_exact_radial_distance():
    c2w = np.eye(4)
    c2w[:3, :3] = look_at(np.array([1.0, 0.2, 0.0]))
    c2w[:3, 3] = [0.3, -0.2, 1.4]
    rgb, depth, mask = render_panorama(c2w, 1024)
    pano = rs.prepare_panorama(rgb, depth, mask)
    cam = Fisheye624.from_fov(180.0, 96, 96)
    Rv = look_at(np.array([0.2, 1.0, -0.3]))  # view camera-to-world
    out = rs.resample(pano, cam, c2w[:3, :3].T @ Rv, with_rays=True)
    m = out["mask"]
    dirs = out["rays"][m] @ Rv.T
    t, *_ = cast(np.broadcast_to(c2w[:3, 3], dirs.shape), dirs.astype(np.float64))
    rel = np.abs(out["depth"][m] - t) / t
    assert np.mean(rel < 0.01) > 0.97  # nearest lookup: exact except at depth edges
    assert set(np.unique(out["depth"][m])) <= set(np.unique(depth))  # never blended
    _, valid = cam.ray_grid()
    assert not m[~valid].any() and np.all(out["rgb"][~valid] == 0)


def test_supersampling_rgb_is_the_box_mean_and_depth_is_valid_aware():
    c2w = np.eye(4)
    c2w[:3, 3] = [0.0, 0.0, 1.2]
    c2w[:3, :3] = look_at(np.array([1.0, 0.0, 0.0]))
    rgb, depth, mask = render_panorama(c2w, 512)
    pano = rs.prepare_panorama(rgb, depth, mask)
    cam = Pinhole.from_fov(90.0, 48, 40)
    R = np.eye(3)
    hi = rs.resample(pano, cam.resized(96, 80), R, exact=True)
    lo = rs.resample(pano, cam, R, supersample=2, exact=True, depth_mode="supersample")
    box = hi["rgb"].reshape(40, 2, 48, 2, 3).mean((1, 3))
    np.testing.assert_allclose(lo["rgb"], box, atol=1e-5)
    s = hi["depth"].reshape(40, 2, 48, 2).transpose(0, 2, 1, 3).reshape(40, 48, 4)
    m = lo["mask"]
    assert np.array_equal(m, (s > 0).sum(-1) >= 2)
    smax = s.max(-1)
    smin = np.where(s > 0, s, np.inf).min(-1)
    assert np.all(lo["depth"][m] <= smax[m] + 1e-6) and np.all(lo["depth"][m] >= smin[m] - 1e-6)
    # a pixel straddling a depth edge takes one of its samples, never a blend
    edge = m & (smax > 1.05 * smin)
    assert edge.any()
    assert np.all(np.any(s[edge] == lo["depth"][edge][:, None], axis=-1))
    # default: depth and mask of the pixel-centre rays, identical to the 1x render
    centre = rs.resample(pano, cam, R, supersample=2, exact=True)
    one = rs.resample(pano, cam, R, supersample=1, exact=True)
    np.testing.assert_array_equal(centre["depth"], one["depth"])
    np.testing.assert_allclose(centre["rgb"], box, atol=1e-5)


def test_downsample_depth2_matches_a_sort_reference():
    rng = np.random.default_rng(0)
    d = np.where(rng.random((20, 30)) < 0.3, 0.0, rng.choice([1.0, 1.01, 3.0], (20, 30))).astype(np.float32)
    out = rs.downsample_depth2(d)
    s = d.reshape(10, 2, 15, 2).transpose(0, 2, 1, 3).reshape(10, 15, 4)
    for i in range(10):
        for j in range(15):
            v = np.sort(s[i, j][s[i, j] > 0])
            if len(v) < 2:
                assert out[i, j] == 0
            elif v[-1] <= v[0] * 1.05:
                assert np.isclose(out[i, j], v.mean())
            else:
                assert out[i, j] == v[(len(v) - 1) // 2]


def test_bad_arguments():
    pano = rs.prepare_panorama(np.zeros((8, 16, 3), np.float32))
    with pytest.raises(ValueError, match="supersample"):
        rs.resample(pano, Pinhole.from_fov(60.0, 8, 8), np.eye(3), supersample=3)
    with pytest.raises(ValueError, match="W = 2H"):
        rs.prepare_panorama(np.zeros((8, 8, 3), np.float32))
    with pytest.raises(ValueError, match="R must be"):
        equirect_maps(Pinhole.from_fov(60.0, 8, 8), np.eye(4), 16, 8)


def test_torch_path_matches_numpy():
    c2w = np.eye(4)
    c2w[:3, 3] = [0.2, 0.1, 1.3]
    rgb, depth, mask = render_panorama(c2w, 512)
    pano = rs.prepare_panorama(rgb, depth, mask)
    pt = rs.panorama_to_torch(pano, "cpu")
    for cam in (Pinhole.from_fov(80.0, 64, 48), Fisheye624.from_fov(200.0, 64, 64), Equirectangular(width=96, height=48)):
        R = roll_tilt_matrix(5.0, 8.0, 30.0)
        for ss, mode in ((1, "centre"), (2, "centre"), (2, "supersample")):
            a = rs.resample(pano, cam, R, supersample=ss, exact=True, depth_mode=mode)
            b = rs.resample_torch(pt, cam, torch.as_tensor(R), supersample=ss, depth_mode=mode)
            assert b["rgb"].dtype == torch.float32
            np.testing.assert_array_equal(a["mask"].shape, b["mask"].shape)
            assert (b["mask"].numpy() == a["mask"]).mean() > 0.98
            both = a["mask"] & b["mask"].numpy()
            diff = np.abs(b["rgb"].numpy() - a["rgb"])[both]
            # float32 maps on the device against float64 maps and OpenCV's 1/32 px weights
            assert np.percentile(diff, 99) < 0.015 and diff.max() < 0.1
            assert np.mean(np.isclose(a["depth"][both], b["depth"].numpy()[both], rtol=1e-4)) > 0.97


@pytest.mark.parametrize("cam", _cameras(), ids=lambda c: type(c).__name__)
def test_supersampled_maps_share_one_lattice_and_match_exact(cam):
    # one lattice serves the 1x and the 2x maps; seam cells are interpolated through the shifted cut
    W, H = 1024, 512
    R = roll_tilt_matrix(7.0, 9.0, -90.0) @ look_at(np.array([0.3, -0.2, -1.0]))  # looks across the seam
    m1, v1, r1, m2, v2 = rs.supersampled_maps(cam, R, W, H, step=4, tol1_px=0.25, tol2_px=0.1, want_rays=True)
    e1, ev1, er1 = rs.view_maps(cam, R, W, H, exact=True, want_rays=True)
    e2, ev2, _ = rs.view_maps(cam.resized(2 * cam.width, 2 * cam.height), R, W, H, exact=True)
    for m, v, e, ev, tol in ((m1, v1, e1, ev1, 0.26), (m2, v2, e2, ev2, 0.11)):
        assert (v != ev).mean() < 1e-3
        both = v & ev
        du = np.abs(m[..., 0] - e[..., 0])
        du = np.minimum(du, W - du)
        assert np.hypot(du, m[..., 1] - e[..., 1])[both].max() <= tol
        assert m[..., 0].min() >= -0.5 - 1e-3 and m[..., 0].max() <= W - 0.5 + 1e-3
    np.testing.assert_allclose(r1[v1 & ev1], er1[v1 & ev1], atol=1e-3)


def test_supersampled_maps_with_random_manifold_draws():
    rng = np.random.default_rng(3)
    W, H = 1536, 768
    for _ in range(8):
        d = sample_camera(rng, long_side=128)
        R = look_at(rng.normal(size=3)) @ roll_tilt_matrix(*rng.uniform(-40, 40, 2), 0.0)
        m1, v1, _, m2, v2 = rs.supersampled_maps(d.camera, R, W, H, step=4)
        cam2 = d.camera.resized(2 * d.camera.width, 2 * d.camera.height)
        for cam, m, v, tol in ((d.camera, m1, v1, 0.26), (cam2, m2, v2, 0.11)):
            e, ev, _ = rs.view_maps(cam, R, W, H, exact=True)
            assert (v != ev).mean() < 1e-3
            du = np.abs(m[..., 0] - e[..., 0])
            du = np.minimum(du, W - du)
            assert np.hypot(du, m[..., 1] - e[..., 1])[v & ev].max() <= tol


def test_supersampled_maps_looking_at_a_pole():
    # cells near (not holding) a pole are refined from exact 1x samples; the pole's own cells are exact
    W, H = 1536, 768
    for cam in (Pinhole.from_fov(90.0, 96, 72), Fisheye624.from_fov(190.0, 96, 96)):
        for up in (1.0, -1.0):
            R = look_at(np.array([0.05, up, 0.1]))
            m1, v1, _, m2, v2 = rs.supersampled_maps(cam, R, W, H, step=4)
            cam2 = cam.resized(2 * cam.width, 2 * cam.height)
            for c, m, v, tol in ((cam, m1, v1, 0.26), (cam2, m2, v2, 0.11)):
                e, ev, _ = rs.view_maps(c, R, W, H, exact=True)
                assert (v != ev).mean() < 1e-3
                du = np.abs(m[..., 0] - e[..., 0])
                du = np.minimum(du, W - du)
                assert np.hypot(du, m[..., 1] - e[..., 1])[v & ev].max() <= tol


def test_per_point_newton_matches_the_batch_loop():
    # camera_models.base.newton2d iterates only unconverged points on large numpy batches, and
    # Fisheye624's theta solve starts from a table above 4096 points; small batches (200 points)
    # take the original whole-batch loops: both agree per pixel
    from lenscope.camera_models import Mei

    for cam in (OpenCV.from_fov(120.0, 96, 72, k1=-0.2, k2=0.05), Fisheye624.from_fov(200.0, 64, 64),
                Mei.from_fov(170.0, 64, 64)):
        pix = np.stack(np.meshgrid(np.arange(-2, cam.width + 2, 0.7), np.arange(-2, cam.height + 2, 0.9)), -1).reshape(-1, 2)
        big, vb = cam.unproject(pix)
        parts = [cam.unproject(pix[i:i + 200]) for i in range(0, len(pix), 200)]
        small = np.concatenate([p[0] for p in parts])
        vs = np.concatenate([p[1] for p in parts])
        np.testing.assert_array_equal(vb, vs)
        assert np.abs(big - small).max() <= 1e-9
