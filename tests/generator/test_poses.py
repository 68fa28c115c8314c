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
    load_poses,
    place_poses,
    pose_count,
    pose_rooms,
    poses_record,
)
from lenscope.generator.seeding import stage_rng
from lenscope.generator.spec import generate_spec

SEED = 3
CONFIG = PoseConfig(min_count=4, max_count=12)


@pytest.fixture(scope="module")
def scene():
    spec = generate_spec(SEED, SceneConfig(density="dense", rooms=(2, 2)))
    spec_d = json.loads(spec.to_json())
    mesh = build_meshes(spec)
    return spec_d, mesh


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
    rooms = {r["id"]: r for r in spec["rooms"]}
    ids = pose_rooms(spec, poses)
    assert all(i in rooms for i in ids)
    for t, i in zip(poses[:, :3, 3], ids):
        h = t[2] - rooms[i]["floor_z"]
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


def test_poses_json_round_trip_is_exact(scene, poses) -> None:
    spec, _ = scene
    rec = json.loads(json.dumps(poses_record(spec, poses, Equirectangular(width=64, height=32))))
    assert rec["camera"]["model"] == "equirectangular" and rec["camera"]["width"] == 64
    assert [p["index"] for p in rec["poses"]] == list(range(len(poses)))
    assert load_poses(rec).tobytes() == poses.tobytes()


def test_unsatisfiable_clearance_is_a_user_error(scene) -> None:
    spec, mesh = scene
    with pytest.raises(UserError, match="poses"):
        place_poses(spec, mesh, PoseConfig(clearance=3.0, min_count=2, attempts_per_pose=5), stage_rng(SEED, "poses"))


def test_bad_config_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="min_count"):
        PoseConfig(min_count=5, max_count=2)
    with pytest.raises(ValueError, match="height"):
        PoseConfig(height_min=2.0, height_max=1.0)
