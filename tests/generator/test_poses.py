"""Pose placement invariants on a real generated scene (generate_spec + build_meshes)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from lenscope.camera_models.equirectangular import Equirectangular
from lenscope.errors import UserError
from lenscope.generator.config import SceneConfig
from lenscope.generator.meshes import build_meshes
from lenscope.generator.poses import (
    R_HORIZONTAL,
    PoseConfig,
    _furniture_boxes,
    place_poses,
    pose_count,
    pose_records,
    pose_rooms,
)
from lenscope.generator.seeding import stage_rng
from lenscope.generator.spec import generate_spec
from lenscope.scene_records import CameraRecord, pose_matrices, read_poses, write_poses

SEED = 3
CONFIG = PoseConfig(min_count=4, max_count=12)


@pytest.fixture(scope="module")
def scene():
    spec = generate_spec(SEED, SceneConfig(density="dense", rooms=(2, 2)))
    return spec, build_meshes(spec)


@pytest.fixture(scope="module")
def poses(scene):
    spec, mesh = scene
    return place_poses(spec, mesh, CONFIG, stage_rng(SEED, "poses"))


def test_count_and_shape(scene, poses) -> None:
    spec, mesh = scene
    assert poses.shape == (pose_count(spec, mesh, CONFIG), 4, 4)
    assert CONFIG.min_count <= len(poses) <= CONFIG.max_count
    assert poses.dtype == np.float64 and np.all(poses[:, 3] == [0, 0, 0, 1])


def test_rotations_are_gravity_aligned_yaws(poses) -> None:
    R = poses[:, :3, :3]
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    # camera y (down) is world -Z for every pose; the forward axis is horizontal
    np.testing.assert_allclose(R[:, :, 1], np.broadcast_to([0.0, 0.0, -1.0], (len(R), 3)), atol=1e-12)
    assert np.all(np.abs(R[:, 2, 2]) < 1e-12)
    # R = Rz(yaw) @ R_HORIZONTAL: Rz = R @ R_HORIZONTAL^T is a rotation about Z
    rz = R @ R_HORIZONTAL.T
    np.testing.assert_allclose(rz[:, 2], np.broadcast_to([0, 0, 1.0], (len(R), 3)), atol=1e-12)
    yaws = np.arctan2(rz[:, 1, 0], rz[:, 0, 0])
    assert len(np.unique(np.round(yaws, 6))) == len(yaws)


def test_centres_in_rooms_at_heights_and_spaced(scene, poses) -> None:
    spec, _ = scene
    rooms = {r.id: r for r in spec.rooms}
    ids = pose_rooms(spec, poses)
    assert all(i in rooms for i in ids)
    for t, i in zip(poses[:, :3, 3], ids):
        h = t[2] - rooms[i].floor_z
        assert CONFIG.height_min <= h <= CONFIG.height_max
    d = np.linalg.norm(poses[:, None, :3, 3] - poses[None, :, :3, 3], axis=-1)
    d[np.arange(len(d)), np.arange(len(d))] = np.inf
    assert d.min() >= CONFIG.min_spacing


def test_clearance_against_the_mesh_and_outside_furniture(scene, poses) -> None:
    """Nearest-surface distance by brute force over every triangle (no bounding-box prefilter)."""
    _, mesh = scene
    tris = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.faces)]
    for t in poses[:, :3, 3]:
        closest = trimesh.triangles.closest_point(tris, np.repeat(t[None], len(tris), axis=0))
        assert np.linalg.norm(closest - t, axis=1).min() >= CONFIG.clearance
    boxes = _furniture_boxes(mesh)
    assert len(boxes) > 0
    t = poses[:, :3, 3]
    inside = np.all((t[:, None] >= boxes[None, :, 0]) & (t[:, None] <= boxes[None, :, 1]), axis=2)
    assert not inside.any()


def test_deterministic(scene, poses) -> None:
    spec, mesh = scene
    again = place_poses(spec, mesh, CONFIG, stage_rng(SEED, "poses"))
    assert again.tobytes() == poses.tobytes()
    other = place_poses(spec, mesh, CONFIG, stage_rng(SEED + 1, "poses"))
    assert other.shape != poses.shape or not np.array_equal(other, poses)


def test_poses_json_round_trip_is_exact(scene, poses, tmp_path) -> None:
    spec, _ = scene
    camera = CameraRecord(Equirectangular(width=64, height=32).to_dict())
    path = write_poses(tmp_path, camera, pose_records(spec, poses))
    rec = json.loads(path.read_text())
    assert rec["camera"]["model"] == "equirectangular" and rec["camera"]["width"] == 64
    assert [p["index"] for p in rec["poses"]] == list(range(len(poses)))
    back_camera, back = read_poses(tmp_path)
    assert back_camera.record == camera.record and pose_matrices(back).tobytes() == poses.tobytes()
    write_poses(tmp_path / "again", back_camera, back)
    assert (tmp_path / "again" / "poses.json").read_bytes() == path.read_bytes()


def test_unsatisfiable_clearance_is_a_user_error(scene) -> None:
    spec, mesh = scene
    with pytest.raises(UserError, match="poses"):
        place_poses(spec, mesh, PoseConfig(clearance=3.0, min_count=2, attempts_per_pose=5), stage_rng(SEED, "poses"))


def test_bad_config_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="min_count"):
        PoseConfig(min_count=5, max_count=2)
    with pytest.raises(ValueError, match="height"):
        PoseConfig(height_min=2.0, height_max=1.0)


@pytest.mark.timeout(120)
def test_catalog_models_exclude_their_hull_not_their_box():
    """A catalog model (mesh row with an asset) shaped as a triangular prism keeps cameras out of its
    hull grown by the clearance; the free corner of its bounding box takes cameras. A procedural
    piece of the same shape keeps its whole box."""
    from types import SimpleNamespace

    from lenscope.generator.poses import PoseConfig, free_floor_area, place_poses
    from lenscope.generator.records import Room

    tri = np.array([[1.0, 1.0], [3.0, 1.0], [1.0, 3.0]])
    v = np.array([[x, y, z] for z in (0.0, 2.4) for x, y in tri])
    f = np.array([[0, 1, 2], [3, 5, 4], [0, 3, 4], [0, 4, 1], [1, 4, 5], [1, 5, 2], [2, 5, 3], [2, 3, 0]], np.int32)
    spec = SimpleNamespace(rooms=[Room(id=0, type="living_room", rect=(0.0, 0.0, 4.0, 4.0), floor_z=0.0, height=2.6)])
    cfg = PoseConfig(per_m2=6.0, min_count=1, max_count=60, clearance=0.2, min_spacing=0.1)

    def poses(asset):
        row = {"name": "obj0_sofa", "category": "sofa", "semantic": "sofa", "face_start": 0, "face_count": len(f)}
        if asset:
            row["asset"] = "corner"
        mesh = SimpleNamespace(vertices=v, faces=f, objects=[row])
        return place_poses(spec, mesh, cfg, np.random.default_rng(0))[:, :3, 3], free_floor_area(spec, mesh)

    box, box_area = poses(False)
    hull, hull_area = poses(True)
    in_box = lambda p: (p[:, 0] > 0.8) & (p[:, 0] < 3.2) & (p[:, 1] > 0.8) & (p[:, 1] < 3.2)  # noqa: E731
    assert not in_box(box).any()
    corner = hull[in_box(hull)]
    import shapely

    outline = shapely.Polygon(tri)
    assert len(corner) > 0 and all(outline.distance(shapely.Point(p[:2])) >= 0.2 - 1e-9 for p in corner)
    assert (corner[:, 0] + corner[:, 1] > 4.5).any()  # the free half of the box holds cameras
    assert box_area == pytest.approx(16 - 4) and hull_area == pytest.approx(16 - 2)
