"""Offline covisibility between the panorama poses of a scene (paper, Section 3.2).

For an ordered pair of poses ``(k, l)``, ``cov(k -> l)`` is estimated from ``n_directions`` directions
spread uniformly over the sphere at the optical centre of ``k``:

1. each direction is cast from centre ``k`` to its first surface hit. The direction **counts** only if
   that hit is on a solid face (``face_solid``); a first hit on a non-solid face (glass, an emitter, an
   open portal) or a miss (a window to the sky) is *ambiguous* and is left out of both the numerator and
   the denominator, in line with the online test, which normalises by the valid pixels of a view;
2. a counted point ``p`` is covisible from ``l`` if ``l`` lies on the same side of the surface at ``p``
   as ``k`` (a point on the far side of a wall is not seen) and the straight segment from centre ``l``
   to ``p`` hits nothing (solid or not: glass hides the point from ``l``'s valid pixels) closer than
   ``|p - l| - tolerance``;
3. ``cov(k -> l)`` is the covisible fraction of the counted directions (0 if none counts), and the stored
   value is ``c_kl = min(cov(k -> l), cov(l -> k))`` with ``c_kk = 1``.

The direction set is a Fibonacci sphere (a low-discrepancy, equal-area set) turned by a rotation drawn
from ``numpy.random.default_rng(seed)``: deterministic, and the same at every pose of a scene. All rays
of all pairs go to Embree (:class:`lenscope.shards.raycast.EmbreeScene`) in two batched calls: one
intersection query for the ``K * n`` first hits and one occlusion query for the ``K * (K - 1) * n``
segments.
"""

from __future__ import annotations

import os

import numpy as np

from lenscope.camera_models.rotations import quaternion_to_matrix
from lenscope.errors import UserError
from lenscope.shards.raycast import EmbreeScene

#: default number of directions per pose (paper: 96)
N_DIRECTIONS = 96
#: default distance (m) by which the segment from ``l`` may stop short of the point
TOLERANCE_M = 0.05


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` unit vectors ``(n, 3)`` float64 spread uniformly (equal area) over the sphere."""
    if n < 1:
        raise ValueError(f"n: must be >= 1, got {n}")
    i = np.arange(n, dtype=np.float64) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def sphere_directions(n: int = N_DIRECTIONS, seed: int = 0) -> np.ndarray:
    """The covisibility direction set: a Fibonacci sphere of ``n`` points turned by a seeded rotation.

    The rotation comes from a uniformly random unit quaternion drawn from
    ``numpy.random.default_rng(seed)``; returns ``(n, 3)`` float64 unit vectors (world frame).
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x636F7669]))  # "covi"
    rot = quaternion_to_matrix(rng.standard_normal(4))  # normalised there
    return fibonacci_sphere(n) @ rot.T


def load_scene_mesh(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read ``vertices (V,3) float64``, ``faces (F,3) int32`` and ``face_solid (F,) bool`` of a mesh.npz.

    Only these three arrays are read (plain ``numpy.load``, no pickles). Raises
    :class:`lenscope.errors.UserError` naming the file when it is missing or lacks an array.
    """
    try:
        with np.load(os.fspath(path), allow_pickle=False) as z:
            missing = [k for k in ("vertices", "faces", "face_solid") if k not in z.files]
            if missing:
                raise UserError(f"{path}: mesh.npz lacks array(s) {missing}")
            vertices = np.asarray(z["vertices"], dtype=np.float64)
            faces = np.asarray(z["faces"], dtype=np.int32)
            face_solid = np.asarray(z["face_solid"], dtype=bool)
    except FileNotFoundError:
        raise UserError(f"{path}: no such mesh file") from None
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: not a readable mesh.npz ({exc})") from None
    _check_mesh(vertices, faces, face_solid)
    return vertices, faces, face_solid


def _check_mesh(vertices: np.ndarray, faces: np.ndarray, face_solid: np.ndarray) -> None:
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"vertices: expected shape (V, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces: expected shape (F, 3), got {faces.shape}")
    if face_solid.shape != (faces.shape[0],):
        raise ValueError(f"face_solid: expected shape ({faces.shape[0]},), got {face_solid.shape}")
    if faces.size and (faces.min() < 0 or faces.max() >= vertices.shape[0]):
        raise ValueError("faces: vertex index out of range")


def offline_covisibility(
    vertices: np.ndarray,
    faces: np.ndarray,
    face_solid: np.ndarray,
    centres: np.ndarray,
    n_directions: int = N_DIRECTIONS,
    seed: int = 0,
    tolerance: float = TOLERANCE_M,
) -> np.ndarray:
    """The ``(K, K)`` float32 offline covisibility ``c_kl`` of ``K`` panorama centres (world, metres).

    ``vertices (V,3)`` world metres, ``faces (F,3)`` vertex indices, ``face_solid (F,)`` bool,
    ``centres (K,3)`` the optical centres (the translations of the camera-to-world poses). The result
    is symmetric, in ``[0, 1]``, with ones on the diagonal; see the module docstring for the test.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    face_solid = np.asarray(face_solid, dtype=bool)
    centres = np.asarray(centres, dtype=np.float64)
    _check_mesh(vertices, faces, face_solid)
    if centres.ndim != 2 or centres.shape[1] != 3:
        raise ValueError(f"centres: expected shape (K, 3), got {centres.shape}")
    if not np.all(np.isfinite(centres)):
        raise ValueError("centres: must be finite")
    if n_directions < 1:
        raise ValueError(f"n_directions: must be >= 1, got {n_directions}")
    if not tolerance >= 0:
        raise ValueError(f"tolerance: must be >= 0, got {tolerance}")
    k_count = centres.shape[0]
    cov = np.eye(k_count, dtype=np.float32)
    if k_count < 2 or faces.shape[0] == 0:
        return cov

    scene = EmbreeScene(vertices, faces)
    dirs = sphere_directions(n_directions, seed)  # (n, 3)
    n = dirs.shape[0]

    # 1. first hits from every centre: points p[k, i] and whether direction i of k counts
    origins = np.repeat(centres, n, axis=0)
    all_dirs = np.tile(dirs, (k_count, 1))
    tri, dist = scene.first_hit(origins, all_dirs)
    hit = tri >= 0
    counts = np.zeros(k_count * n, dtype=bool)
    counts[hit] = face_solid[tri[hit]]
    points = origins + all_dirs * np.where(counts, dist, 0.0)[:, None]
    tri_vertices = vertices[faces[np.where(counts, tri, 0)]]
    normals = np.cross(tri_vertices[:, 1] - tri_vertices[:, 0], tri_vertices[:, 2] - tri_vertices[:, 0])
    points = points.reshape(k_count, n, 3)
    counts = counts.reshape(k_count, n)
    normals = normals.reshape(k_count, n, 3)

    # 2. segments from every other centre l to every counted point of k, in one occlusion query.
    # Arrays are indexed [k, l, i]; dot products go through matmuls instead of (K, K, n, 3) gathers.
    n_dot_p = np.einsum("kic,kic->ki", normals, points)
    side_k = np.einsum("kic,kc->ki", normals, centres) - n_dot_p  # n . (c_k - p)
    side_l = np.einsum("kic,lc->kli", normals, centres) - n_dot_p[:, None, :]  # n . (c_l - p)
    sq = np.einsum("kic,kic->ki", points, points)[:, None, :] + np.einsum("lc,lc->l", centres, centres)[None, :, None] \
        - 2.0 * np.einsum("kic,lc->kli", points, centres)
    length = np.sqrt(np.clip(sq, 0.0, None))  # |p - c_l|
    counted = counts[:, None, :] & ~np.eye(k_count, dtype=bool)[:, :, None]
    test = counted & (side_k[:, None, :] * side_l > 0) & (length > tolerance)
    visible = counted & (length <= tolerance)  # l stands (almost) at the point
    k_idx, l_idx, i_idx = np.nonzero(test)
    if k_idx.size:
        src = centres[l_idx]
        seg = points[k_idx, i_idx] - src
        seg_len = np.linalg.norm(seg, axis=1)
        occ = scene.occluded(src, seg / seg_len[:, None], seg_len - tolerance)
        visible[k_idx, l_idx, i_idx] = ~occ
    n_counted = counts.sum(axis=1).astype(np.float64)  # (K,)
    directed = np.where(n_counted[:, None] > 0, visible.sum(axis=2) / np.maximum(n_counted, 1)[:, None], 0.0)
    np.fill_diagonal(directed, 1.0)  # directed[k, l] = cov(k -> l)
    cov = np.minimum(directed, directed.T).astype(np.float32)
    np.fill_diagonal(cov, 1.0)
    return cov
