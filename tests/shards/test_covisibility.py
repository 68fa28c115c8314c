"""Offline covisibility on scenes with a known answer (meshes built with trimesh)."""

from __future__ import annotations

import numpy as np
import pytest

from lenscope.errors import UserError
from lenscope.shards.covisibility import fibonacci_sphere, load_scene_mesh, offline_covisibility, sphere_directions

from synthetic_scenes import rooms_mesh

#: one pose in each half of an 8 x 4 m room, 2 m from the middle
CENTRES = np.array([[2.0, 2.0, 1.5], [6.0, 2.0, 1.5]])


def test_directions_are_uniform_unit_and_seeded() -> None:
    d = sphere_directions(96, seed=0)
    assert d.shape == (96, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    assert np.abs(d.mean(axis=0)).max() < 0.02  # balanced over the sphere
    # equal-area: each octant holds about 1/8 of a large set
    big = fibonacci_sphere(8000)
    octant = (big > 0) @ np.array([1, 2, 4])
    assert np.abs(np.bincount(octant, minlength=8) / 8000 - 1 / 8).max() < 0.01
    np.testing.assert_array_equal(d, sphere_directions(96, seed=0))
    assert not np.allclose(d, sphere_directions(96, seed=1))
    assert sphere_directions(40, seed=0).shape == (40, 3)


def test_empty_box_room_is_fully_covisible() -> None:
    cov = offline_covisibility(*rooms_mesh(), CENTRES)
    assert cov.dtype == np.float32 and cov.shape == (2, 2)
    assert cov[0, 1] > 0.97
    np.testing.assert_array_equal(cov, cov.T)
    np.testing.assert_array_equal(np.diag(cov), 1.0)


def test_closed_wall_gives_zero() -> None:
    cov = offline_covisibility(*rooms_mesh(wall_x=4.0), CENTRES)
    assert cov[0, 1] == 0.0


def test_doorway_is_in_between_and_grows_with_the_door() -> None:
    values = [offline_covisibility(*rooms_mesh(wall_x=4.0, door=w), CENTRES, n_directions=400)[0, 1]
              for w in (0.5, 1.0, 2.0, 3.0)]
    assert 0.0 < values[0] < values[-1] < 0.97
    assert all(a < b for a, b in zip(values, values[1:])), values


def test_glass_pane_hides_and_does_not_count() -> None:
    # the doorway closed by glass: nothing is covisible through it
    assert offline_covisibility(*rooms_mesh(wall_x=4.0, door=2.0, glass=True), CENTRES)[0, 1] == 0.0
    # a pose that sees only glass-free surfaces is unaffected by a far glass pane
    v, f, s = rooms_mesh(furniture=True)
    cov = offline_covisibility(v, f, s, np.array([[3.0, 1.0, 1.5], [3.5, 1.2, 1.4], [3.0, 1.0, 1.5]]))
    assert cov[0, 2] == 1.0 and 0.5 < cov[0, 1] <= 1.0


def test_many_poses_symmetric_in_range_and_deterministic() -> None:
    rng = np.random.default_rng(0)
    centres = np.c_[rng.uniform(0.3, 7.7, 20), rng.uniform(0.3, 3.7, 20), rng.uniform(1.0, 2.0, 20)]
    mesh = rooms_mesh(wall_x=4.0, door=1.0, furniture=True)
    cov = offline_covisibility(*mesh, centres)
    assert cov.shape == (20, 20)
    np.testing.assert_array_equal(cov, cov.T)
    assert cov.min() >= 0 and cov.max() <= 1
    np.testing.assert_array_equal(cov, offline_covisibility(*mesh, centres))
    # same-side poses see more of each other than poses split by the wall
    left = centres[:, 0] < 4.0
    same = cov[np.ix_(left, left)][~np.eye(left.sum(), dtype=bool)].mean()
    cross = cov[np.ix_(left, ~left)].mean()
    assert same > 2 * cross


def test_invalid_parameters_raise() -> None:
    mesh = rooms_mesh()
    with pytest.raises(ValueError, match="centres"):
        offline_covisibility(*mesh, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="n_directions"):
        offline_covisibility(*mesh, CENTRES, n_directions=0)
    with pytest.raises(ValueError, match="face_solid"):
        offline_covisibility(mesh[0], mesh[1], mesh[2][:-1], CENTRES)


def test_load_scene_mesh(tmp_path) -> None:
    v, f, s = rooms_mesh()
    np.savez(tmp_path / "mesh.npz", vertices=v, faces=f, face_solid=s, uv=np.zeros((len(f), 3, 2), np.float32))
    v2, f2, s2 = load_scene_mesh(tmp_path / "mesh.npz")
    np.testing.assert_array_equal(v2, v)
    assert f2.dtype == np.int32 and s2.dtype == bool
    np.savez(tmp_path / "bad.npz", vertices=v, faces=f)
    with pytest.raises(UserError, match="face_solid"):
        load_scene_mesh(tmp_path / "bad.npz")
    with pytest.raises(UserError, match="no such"):
        load_scene_mesh(tmp_path / "missing.npz")
