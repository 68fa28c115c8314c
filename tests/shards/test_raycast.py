"""The shared Embree wrapper: first hits, occlusion, local frames and their checks."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from lenscope.shards.raycast import EmbreeScene, box_centre

LO = np.array([-1.0, 2.0, 0.0])
HI = np.array([3.0, 5.0, 2.5])


def box() -> trimesh.Trimesh:
    return trimesh.creation.box(bounds=np.stack([LO, HI]))


def random_rays(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    origins = rng.uniform(LO + 0.2, HI - 0.2, size=(n, 3))
    dirs = rng.standard_normal((n, 3))
    return origins, dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def analytic_distance(origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        t = np.where(dirs > 0, (HI - origins) / dirs, np.where(dirs < 0, (LO - origins) / dirs, np.inf))
    return t.min(axis=1)


@pytest.mark.parametrize("frame", [{}, {"origin": np.zeros(3)}, {"origin": LO, "scale": 37.0}])
def test_first_hit_matches_the_box_in_any_frame(frame) -> None:
    mesh = box()
    scene = EmbreeScene(mesh.vertices, mesh.faces, **frame)
    origins, dirs = random_rays(np.random.default_rng(0), 2000)
    tri, t = scene.first_hit(origins, dirs)
    assert np.all(tri >= 0) and t.dtype == np.float64
    np.testing.assert_allclose(t, analytic_distance(origins, dirs), rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(scene.first_face(origins, dirs), tri)
    # rays from outside pointing away miss
    tri_out, t_out = scene.first_hit(np.full((3, 3), 10.0), np.tile([1.0, 0.0, 0.0], (3, 1)))
    assert np.all(tri_out == -1)


def test_occluded_within_distance_only() -> None:
    mesh = box()
    scene = EmbreeScene(mesh.vertices, mesh.faces, origin=LO, scale=3.0)
    origins, dirs = random_rays(np.random.default_rng(1), 500)
    t = analytic_distance(origins, dirs)
    assert not scene.occluded(origins, dirs, t - 1e-3).any()
    assert scene.occluded(origins, dirs, t + 1e-3).all()


def test_default_frame_is_the_box_centre_and_bad_input_raises() -> None:
    mesh = box()
    np.testing.assert_allclose(EmbreeScene(mesh.vertices, mesh.faces).origin, box_centre(np.asarray(mesh.vertices)))
    with pytest.raises(ValueError, match="vertices"):
        EmbreeScene(np.zeros((4, 2)), mesh.faces)
    with pytest.raises(ValueError, match="faces"):
        EmbreeScene(mesh.vertices, np.zeros((4, 2), dtype=int))
    with pytest.raises(ValueError, match="scale"):
        EmbreeScene(mesh.vertices, mesh.faces, scale=0.0)
