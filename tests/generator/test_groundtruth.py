"""Exact ground truth on an analytic box room: depth, rays, mask against closed-form values."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import trimesh
from trimesh.ray.ray_pyembree import RayMeshIntersector

from lenscope.camera_models.equirectangular import Equirectangular
from lenscope.generator.groundtruth import RayCaster, exact_groundtruth
from lenscope.generator.poses import yaw_rotation

from synthetic_scenes import rooms_mesh

LO = np.array([0.0, 0.0, 0.0])
HI = np.array([4.0, 3.0, 2.5])


def box_room() -> SimpleNamespace:
    """A closed 4 x 3 x 2.5 m box; the two triangles of the wall x = 4 are glass (not solid)."""
    box = trimesh.creation.box(bounds=np.stack([LO, HI]))
    tri = box.vertices[box.faces]
    glass = np.all(np.isclose(tri[:, :, 0], HI[0]), axis=1)
    assert glass.sum() == 2
    return SimpleNamespace(vertices=np.asarray(box.vertices), faces=np.asarray(box.faces, dtype=np.int32),
                           face_solid=~glass)


def analytic(origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from ``origin`` inside the box to its walls along ``dirs`` and the axis of the wall hit."""
    with np.errstate(divide="ignore"):
        t_hi = (HI - origin) / dirs
        t_lo = (LO - origin) / dirs
    t = np.where(dirs > 0, t_hi, np.where(dirs < 0, t_lo, np.inf))
    axis = np.argmin(t, axis=1)
    hit_hi = dirs[np.arange(len(dirs)), axis] > 0
    return t.min(axis=1), axis * 2 + hit_hi


def pose(t: list[float], yaw: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = yaw_rotation(yaw)
    m[:3, 3] = t
    return m


def test_depth_rays_mask_match_the_box() -> None:
    mesh = box_room()
    cam = Equirectangular(width=128, height=64)
    c2w = pose([1.3, 1.1, 1.4], 0.7)
    depth, rays, mask = exact_groundtruth(mesh, c2w, cam)
    assert depth.dtype == np.float32 and rays.dtype == np.float32 and mask.dtype == bool
    assert depth.shape == (64, 128) and rays.shape == (64, 128, 3) and mask.shape == (64, 128)
    ref_rays, _ = cam.ray_grid()
    np.testing.assert_array_equal(rays, ref_rays.astype(np.float32))
    dirs = ref_rays.reshape(-1, 3) @ c2w[:3, :3].T
    t, wall = analytic(c2w[:3, 3], dirs)
    glass = (wall == 1).reshape(64, 128)  # axis x, high side: the glass wall
    assert glass.any() and (~glass).any()
    np.testing.assert_array_equal(mask, ~glass)
    assert np.all(depth[glass] == 0.0)
    np.testing.assert_allclose(depth[~glass], t.reshape(64, 128)[~glass], rtol=0, atol=1e-5)


def test_deterministic_and_caster_reuse() -> None:
    mesh = box_room()
    cam = Equirectangular(width=64, height=32)
    caster = RayCaster(mesh)
    a = exact_groundtruth(mesh, pose([2.0, 1.5, 1.0], 2.1), cam, caster=caster)
    b = exact_groundtruth(mesh, pose([2.0, 1.5, 1.0], 2.1), cam)
    for x, y in zip(a, b):
        assert x.tobytes() == y.tobytes()


def test_miss_is_invalid() -> None:
    """A camera outside an open mesh: rays that hit nothing are invalid with depth 0."""
    plane = trimesh.creation.box(bounds=[[-1, -1, -0.1], [1, 1, 0.0]])
    mesh = SimpleNamespace(vertices=np.asarray(plane.vertices), faces=np.asarray(plane.faces),
                           face_solid=np.ones(len(plane.faces), bool))
    depth, _, mask = exact_groundtruth(mesh, pose([0.0, 0.0, 1.0], 0.0), Equirectangular(width=32, height=16))
    assert mask[-1].all() and not mask[0].any()  # bottom row sees the slab, the top row the sky
    assert np.all(depth[~mask] == 0) and np.allclose(depth[-1], 1.0 / np.sin(np.pi * (0.5 - 0.5 / 16)), atol=1e-5)


def test_raycaster_faces_equal_trimesh_intersects_first() -> None:
    """RayCaster keeps the frame and rounding of trimesh's RayMeshIntersector, face for face."""
    v, f, s = rooms_mesh(wall_x=4.0, door=1.2, furniture=True)
    v = v + np.array([120.0, -35.0, 3.0])  # away from the world origin, where the frame matters
    caster = RayCaster(SimpleNamespace(vertices=v, faces=f, face_solid=s))
    reference = RayMeshIntersector(trimesh.Trimesh(v, f, process=False, validate=False))
    rng = np.random.default_rng(2)
    origins = rng.uniform(v.min(axis=0) + 0.3, v.max(axis=0) - 0.3, size=(20000, 3))
    dirs = rng.standard_normal((20000, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    tri, t = caster.first_hit(origins, dirs)
    expected = reference.intersects_first(origins, dirs)
    keep = tri >= 0  # RayCaster also drops grazing hits, which trimesh keeps
    np.testing.assert_array_equal(tri[keep], expected[keep])
    assert keep.mean() > 0.99 and np.all(np.isfinite(t[keep]))
