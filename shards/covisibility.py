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

The direct views of generation-1 scenes get their own image-based covisibility
(:func:`view_covisibility`): sampled valid pixels of one view, lifted to world points with their depth
and rays, are projected into every other view and compared with its depth (docs/shard_format.md).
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


# ------------------------------------------------------------------------------ direct views
#: default number of sampled pixels per direct view
VIEW_SAMPLES = 1024
#: default depth agreement of the view covisibility test: max(VIEW_TOLERANCE_M, VIEW_RELATIVE * distance)
VIEW_TOLERANCE_M = 0.05
VIEW_RELATIVE = 0.03
_VIEW_SEED_TAG = 0x76696577  # "view"


def _as_camera(camera):
    from lenscope.camera_models import camera_from_dict

    return camera_from_dict(camera) if isinstance(camera, dict) else camera


def sample_view_points(depth: np.ndarray, mask: np.ndarray, rays: np.ndarray, c2w: np.ndarray, view: int,
                       samples: int = VIEW_SAMPLES, seed: int = 0) -> np.ndarray:
    """World points ``(N, 3)`` float64 (metres) of up to ``samples`` valid pixels of one direct view.

    ``depth (H, W)`` radial metres, ``mask (H, W)`` bool (a pixel is valid where the mask is set and the
    depth is finite and > 0), ``rays (H, W, 3)`` unit rays in the view's OpenCV camera frame,
    ``c2w (4, 4)`` camera-to-world (world frame, metres), ``view`` the view's index (it seeds the draw).
    When the view has more valid pixels than ``samples``, ``samples`` of them are drawn without
    replacement by ``numpy.random.default_rng(numpy.random.SeedSequence([seed, 0x76696577, view]))``
    (then taken in raster order); otherwise all are taken. Each point is
    ``c2w[:3, :3] @ (depth * ray) + c2w[:3, 3]``, exactly, in float64.
    """
    if samples < 1:
        raise ValueError(f"samples: must be >= 1, got {samples}")
    depth = np.asarray(depth)
    mask = np.asarray(mask, dtype=bool)
    rays = np.asarray(rays)
    if mask.shape != depth.shape or rays.shape != (*depth.shape, 3):
        raise ValueError(f"depth {depth.shape}, mask {mask.shape} and rays {rays.shape} do not match")
    c2w = np.asarray(c2w, dtype=np.float64)
    flat = np.flatnonzero(mask & np.isfinite(depth) & (depth > 0))
    if flat.size > samples:
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), _VIEW_SEED_TAG, int(view)]))
        flat = flat[np.sort(rng.choice(flat.size, size=samples, replace=False))]
    d = depth.reshape(-1)[flat].astype(np.float64)
    r = rays.reshape(-1, 3)[flat].astype(np.float64)
    return (r * d[:, None]) @ c2w[:3, :3].T + c2w[:3, 3]


def points_seen_by_view(points: np.ndarray, depth: np.ndarray, mask: np.ndarray, c2w: np.ndarray, camera,
                        tolerance: float = VIEW_TOLERANCE_M, relative: float = VIEW_RELATIVE) -> np.ndarray:
    """``(...,)`` bool: which world points ``(..., 3)`` (metres) direct view b sees.

    A point is seen when it projects validly (``camera.project`` in b's OpenCV camera frame, from
    ``c2w (4, 4)`` camera-to-world) inside b's image, b's ``mask (H, W)`` is set at the nearest pixel
    (pixel (i, j) covers ``[i - 0.5, i + 0.5) x [j - 0.5, j + 0.5)``) and its distance ``s`` to b's
    optical centre agrees with b's radial ``depth (H, W)`` there: ``|s - depth| <= max(tolerance,
    relative * s)``. ``camera`` is a camera model or its record.
    """
    camera = _as_camera(camera)
    points = np.asarray(points, dtype=np.float64)
    c2w = np.asarray(c2w, dtype=np.float64)
    h, w = depth.shape
    if (camera.width, camera.height) != (w, h) or mask.shape != depth.shape:
        raise ValueError(f"depth {depth.shape} and mask {mask.shape} must have the camera's shape "
                         f"{(camera.height, camera.width)}")
    local = (points - c2w[:3, 3]) @ c2w[:3, :3]  # R^T (p - t), batched
    pix, valid = camera.project(local)
    i = np.floor(pix[..., 0] + 0.5)
    j = np.floor(pix[..., 1] + 0.5)
    inside = valid & (i >= 0) & (i < w) & (j >= 0) & (j < h)
    ii = np.where(inside, i, 0).astype(np.intp)
    jj = np.where(inside, j, 0).astype(np.intp)
    dist = np.linalg.norm(local, axis=-1)
    db = depth[jj, ii].astype(np.float64)
    return inside & mask[jj, ii] & (np.abs(dist - db) <= np.maximum(tolerance, relative * dist))


def view_covisibility_from_points(points: list[np.ndarray], targets, tolerance: float = VIEW_TOLERANCE_M,
                                  relative: float = VIEW_RELATIVE) -> np.ndarray:
    """The ``(V, V)`` float32 view covisibility from each view's sampled world points.

    ``points``: per view a, its sampled world points ``(N_a, 3)`` (:func:`sample_view_points`).
    ``targets``: an iterable over the same views in order, yielding ``(depth, mask, c2w, camera)`` of view
    b; it is consumed once, one view at a time, so that a caller can decode one view's arrays at a time
    (bounded memory). For each b, the points of every view are tested at once
    (:func:`points_seen_by_view`). ``cov(a -> b)`` is the fraction of a's points seen by b (0 when a
    has none), ``c_ab = min(cov(a -> b), cov(b -> a))``, ``c_aa = 1``.
    """
    v_count = len(points)
    counts = np.array([len(p) for p in points], dtype=np.int64)
    directed = np.zeros((v_count, v_count), dtype=np.float64)  # directed[a, b] = cov(a -> b)
    flat = np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in points] or [np.zeros((0, 3))])
    owner = np.repeat(np.arange(v_count), counts)
    b = -1
    for b, (depth, mask, c2w, camera) in enumerate(targets):
        if b >= v_count:
            raise ValueError(f"targets: more than the {v_count} views of points")
        seen = points_seen_by_view(flat, np.asarray(depth), np.asarray(mask, dtype=bool), c2w, camera,
                                   tolerance, relative)
        hits = np.bincount(owner[seen], minlength=v_count)
        directed[:, b] = np.where(counts > 0, hits / np.maximum(counts, 1), 0.0)
    if b != v_count - 1:
        raise ValueError(f"targets: {b + 1} views, points has {v_count}")
    cov = np.minimum(directed, directed.T).astype(np.float32)
    np.fill_diagonal(cov, 1.0)
    return cov


def view_covisibility(depths: list[np.ndarray], masks: list[np.ndarray], rays: list[np.ndarray],
                      c2ws: list[np.ndarray], cameras: list, samples: int = VIEW_SAMPLES, seed: int = 0,
                      tolerance: float = VIEW_TOLERANCE_M, relative: float = VIEW_RELATIVE) -> np.ndarray:
    """The ``(V, V)`` float32 covisibility ``c_ab`` of ``V`` direct views (docs/shard_format.md).

    Per view: ``depths[a] (H, W)`` radial metres (0 where invalid), ``masks[a] (H, W)`` bool,
    ``rays[a] (H, W, 3)`` unit rays in its OpenCV camera frame, ``c2ws[a] (4, 4)`` camera-to-world
    (world frame, metres) and ``cameras[a]`` its camera model (or record). For each view a, up to
    ``samples`` valid pixels (seeded by ``seed`` and a) are lifted to world points with the exact depth
    and rays; ``cov(a -> b)`` is the fraction of them that view b sees (projects validly inside b's
    image, b's mask set at the nearest pixel, ``|distance to b's centre - b's depth there| <=
    max(tolerance, relative * distance)``), 0 if a has no valid pixel. The result is
    ``c_ab = min(cov(a -> b), cov(b -> a))`` with ``c_aa = 1``: symmetric, in ``[0, 1]``.
    """
    v_count = len(depths)
    if not (len(masks) == len(rays) == len(c2ws) == len(cameras) == v_count):
        raise ValueError("depths, masks, rays, c2ws and cameras must have one entry per view")
    pts = [sample_view_points(depths[a], masks[a], rays[a], c2ws[a], a, samples, seed) for a in range(v_count)]
    return view_covisibility_from_points(pts, zip(depths, masks, c2ws, cameras), tolerance, relative)
