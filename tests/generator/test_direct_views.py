"""First-generation direct views: the seeded view plan, and each projection proved against Cycles.

Cycles' own depth pass of a direct view (real bpy, a fresh worker process) must equal the exact
ground truth (Embree ray casts through the camera model's pixel centres) away from depth edges: that
holds only if Cycles renders exactly the recorded camera (focal length, principal point, image
circle, orientation and pixel-centre convention).
"""

import json
import math

import numpy as np
import pytest

from lenscope.camera_models import Equirectangular, Fisheye624, Pinhole, camera_from_dict
from lenscope.errors import UserError
from lenscope.generator.blender_jobs import run_worker
from lenscope.generator.groundtruth import exact_groundtruth
from lenscope.generator.poses import R_HORIZONTAL
from lenscope.generator.presets import RenderSettings
from lenscope.generator.views import ViewConfig, plan_views, view_config_for, view_rotation
from lenscope.scene_records import CameraRecord, PoseRecord, read_views, write_poses, write_views
from lenscope.shards.exr import read_exr

from boxroom import box_room, look_pose, save_inputs


def _poses(n=3):
    c2w = np.tile(np.eye(4), (n, 1, 1))
    for k in range(n):
        c2w[k, :3, :3] = view_rotation(R_HORIZONTAL, 40.0 * k, 0.0, 0.0)
        c2w[k, :3, 3] = [0.5 * k, 0.2, 1.4]
    return c2w


# ----------------------------------------------------------------------------------- the plan
def test_plan_is_seeded_and_records_every_view():
    cfg = view_config_for("gen1")
    a = plan_views(_poses(), cfg, np.random.default_rng(7))
    b = plan_views(_poses(), cfg, np.random.default_rng(7))
    c = plan_views(_poses(), cfg, np.random.default_rng(8))
    assert [v.to_dict() for v in a] == [v.to_dict() for v in b] != [v.to_dict() for v in c]
    assert len(a) == 3 * 7
    assert [v.name for v in a[:7]] == [f"pinhole{i}" for i in range(5)] + ["fisheye0", "fisheye1"]
    for v in a:
        cam = camera_from_dict(v.camera)
        c2w = v.c2w
        pose = _poses()[v.pose]
        np.testing.assert_allclose(c2w[:3, 3], pose[:3, 3])
        np.testing.assert_allclose(c2w[:3, :3] @ c2w[:3, :3].T, np.eye(3), atol=1e-10)
        assert abs(v.fov_deg - cam.fov_deg) < 1e-5
        assert abs(v.px_per_deg - cam.fx * math.pi / 180.0) < 1e-5
        if v.kind == "pinhole":
            assert isinstance(cam, Pinhole) and cam.fx == cam.fy
            assert 47.9 <= v.fov_deg <= 95.5 and max(cam.width, cam.height) <= cfg.max_long_side
            # the resolution is the paper's range unless the size cap lowered it (never below 18 at <= 95 deg)
            assert 18.0 <= v.px_per_deg <= 40.0 + 1e-6
            assert abs(cam.cx - (cam.width / 2 - 0.5)) <= 0.05 * cam.width + 1e-9
        else:
            assert isinstance(cam, Fisheye624) and cam.width == cam.height == cfg.fisheye_size
            assert 120.0 - 1e-6 <= v.fov_deg <= 210.0 + 1e-6


def test_fisheyes_are_equidistant_or_equisolid_at_the_configured_share():
    from lenscope.camera_models.fisheye624 import EQUISOLID_K

    poses = np.tile(np.eye(4), (100, 1, 1))
    for share in (0.0, 0.5, 1.0):
        cams = [camera_from_dict(v.camera) for v in plan_views(poses, ViewConfig(fisheye_equisolid=share),
                                                               np.random.default_rng(1)) if v.kind == "fisheye"]
        solid = [c.radial == EQUISOLID_K for c in cams]
        assert all(s or c.radial == (0.0,) * 6 for s, c in zip(solid, cams))
        assert abs(np.mean(solid) - share) < 0.1
        for c in cams:  # the image circle touches the sides whichever the projection
            edge = c.project(np.array([[np.sin(c.theta_max), 0.0, np.cos(c.theta_max)]]))[0][0, 0]
            assert abs(edge - (c.width - 0.5)) < 1e-6
    with pytest.raises(UserError, match="fisheye_equisolid"):
        ViewConfig(fisheye_equisolid=1.5)


def test_plan_size_cap_keeps_the_field_of_view():
    big = plan_views(_poses(1), ViewConfig(), np.random.default_rng(3))
    small = plan_views(_poses(1), ViewConfig(max_long_side=48, fisheye_size=32), np.random.default_rng(3))
    for a, b in zip(big, small):
        assert a.kind == b.kind and np.array_equal(a.c2w, b.c2w)
        if a.kind == "pinhole":
            assert max(b.camera["width"], b.camera["height"]) <= 48
            assert abs(a.fov_deg - b.fov_deg) < 3.0  # the same draw, rounded to a small grid
        assert b.px_per_deg < a.px_per_deg


def test_bad_view_documents_are_user_errors(tmp_path):
    poses = [PoseRecord(i, -1, c) for i, c in enumerate(_poses(1))]  # no room holds them
    write_poses(tmp_path, CameraRecord(Equirectangular(width=64, height=32).to_dict()), poses)
    views = plan_views(_poses(1), ViewConfig(pinhole=1, fisheye=0), np.random.default_rng(0))
    path = write_views(tmp_path, views, ViewConfig(pinhole=1, fisheye=0).to_dict())
    back = read_views(tmp_path, poses, camera_from_dict)
    assert [v.to_dict() for v in back] == [v.to_dict() for v in views]
    doc = json.loads(path.read_text())
    path.write_text(json.dumps({"format": "other"}))
    with pytest.raises(UserError, match="views.json: expected"):
        read_views(tmp_path, poses, camera_from_dict)
    path.write_text(json.dumps({**doc, "views": [{**doc["views"][0], "camera": {"model": "nope"}}]}))
    with pytest.raises(UserError, match=r"views\[0\].camera"):
        read_views(tmp_path, poses, camera_from_dict)
    with pytest.raises(UserError, match="pinhole_fov_deg"):
        ViewConfig(pinhole_fov_deg=(100.0, 50.0))


# ------------------------------------------------------------------- each projection in Cycles
def _edge_free(depth: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Pixels whose 3x3 neighbourhood is valid and whose depth its row and column neighbours
    predict linearly to 2% (a smooth surface: no depth edge nearby)."""
    d = np.where(mask, depth, np.nan)
    pad = np.pad(d, 1, mode="constant", constant_values=np.nan)
    h, w = depth.shape
    ok = mask.copy()
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            ok &= np.isfinite(pad[1 + dv:1 + dv + h, 1 + du:1 + du + w])
    with np.errstate(invalid="ignore"):
        ok &= np.abs(pad[1:-1, :-2] + pad[1:-1, 2:] - 2 * d) <= 0.02 * d
        ok &= np.abs(pad[:-2, 1:-1] + pad[2:, 1:-1] - 2 * d) <= 0.02 * d
    return ok


@pytest.mark.blender
@pytest.mark.cycles
def test_cycles_renders_each_direct_projection_exactly(tmp_path):
    spec, mesh = box_room(furniture_box=True, seed=5)
    sp, mp = save_inputs(tmp_path, spec, mesh)
    blend = tmp_path / "scene.blend"
    run_worker({"kind": "build", "spec": sp, "mesh": mp, "out": str(blend), "exposure": False},
               tmp_path, timeout=300)
    pose = look_pose([0.4, 0.7, 1.3], 30.0)
    cams = {
        # landscape, portrait and an off-centre principal point: focal, shift signs and pixel centres
        "wide": Pinhole(width=48, height=30, fx=40.0, fy=40.0, cx=21.0, cy=17.5),
        "tall": Pinhole(width=24, height=40, fx=30.0, fy=30.0, cx=12.5, cy=18.0),
        "fish190": Fisheye624.from_fov(190.0, 40, 40),
        "fish125": Fisheye624.from_fov(125.0, 32, 32),
        "equisolid200": Fisheye624.equisolid(200.0, 40, 40),
        "equisolid130": Fisheye624.equisolid(130.0, 32, 32),
    }
    c2ws = {n: np.block([[view_rotation(pose[:3, :3], 25.0 * i, 10.0 - 7.0 * i, 4.0 * i), pose[:3, 3:]],
                         [np.zeros((1, 3)), np.ones((1, 1))]]) for i, n in enumerate(cams)}
    views = [{"dir": n, "camera": c.to_dict(), "c2w": c2ws[n].tolist()} for n, c in cams.items()]
    settings = RenderSettings(width=64, height=32, samples=1, device="CPU")
    info = run_worker({"kind": "views", "blend": str(blend), "views": views, "out_dir": str(tmp_path / "v"),
                       "settings": settings.to_dict(), "cycles_depth": True}, tmp_path, timeout=300)
    assert len(info["seconds_per_view"]) == len(cams)
    for name, cam in cams.items():
        z = read_exr(tmp_path / "v" / name / "cycles_depth.exr")["Z"]
        rgb = read_exr(tmp_path / "v" / name / "rgb.exr")
        assert z.shape == rgb["R"].shape == (cam.height, cam.width)
        depth, rays, mask = exact_groundtruth(mesh_obj(mesh), c2ws[name], cam)
        # Cycles' Z pass is planar (along the optical axis) for perspective cameras, radial for panoramic ones
        radial = z / rays[..., 2] if isinstance(cam, Pinhole) else z
        keep = _edge_free(depth, mask)
        assert keep.mean() > 0.5, name
        err = np.abs(radial - depth)[keep]
        assert err.max() < 1e-3, (name, float(err.max()))
        if isinstance(cam, Fisheye624):
            # outside the image circle Cycles casts no ray: no depth there, and none in the ground truth
            outside = ~cam.ray_grid()[1]
            assert outside.any()
            assert not mask[outside].any() and np.all(z[outside] > 1e9)


def mesh_obj(mesh: dict):
    """A SceneMesh-like object of a box-room mesh dict (the ground truth needs attributes)."""
    from types import SimpleNamespace

    return SimpleNamespace(vertices=np.asarray(mesh["vertices"]), faces=np.asarray(mesh["faces"]),
                           face_solid=np.asarray(mesh["face_solid"]))


@pytest.mark.blender
@pytest.mark.cycles
def test_cycles_refuses_a_projection_it_cannot_render_exactly(tmp_path):
    spec, mesh = box_room(seed=1)
    sp, mp = save_inputs(tmp_path, spec, mesh)
    blend = tmp_path / "scene.blend"
    run_worker({"kind": "build", "spec": sp, "mesh": mp, "out": str(blend), "exposure": False},
               tmp_path, timeout=300)
    distorted = Fisheye624.from_fov(150.0, 32, 32).replace(k0=0.01)
    views = [{"dir": "d", "camera": distorted.to_dict(), "c2w": look_pose([0.4, 0.7, 1.3], 0.0).tolist()}]
    with pytest.raises(RuntimeError, match="no exact projection"):
        run_worker({"kind": "views", "blend": str(blend), "views": views, "out_dir": str(tmp_path / "v"),
                    "settings": RenderSettings(width=64, height=32, samples=1, device="CPU").to_dict()},
                   tmp_path, timeout=300)
