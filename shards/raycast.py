"""The one Embree wrapper of the project: a triangle mesh prepared once for batched ray queries.

Embree (package ``embreex``, the backend of ``trimesh.ray.ray_pyembree``) works in float32. The mesh
is moved into a local frame ``(x - origin) * scale`` before it is handed to Embree so that float32
keeps its precision near the geometry; queries take world origins (metres) and unit directions and
are moved into the same frame. Distances come back in world metres (Embree's float32 ``tfar``
divided by ``scale``).

Users: :mod:`lenscope.generator.groundtruth` (first hits, then float64 plane distances) and
:mod:`lenscope.shards.covisibility` and the test scenes of ``tests/fixtures/synthetic_scenes.py`` (first hits and occlusion).
"""

from __future__ import annotations

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh


def box_centre(vertices: np.ndarray) -> np.ndarray:
    """(3,) float64 centre of the axis-aligned bounding box of ``vertices (V, 3)``."""
    return 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))


class EmbreeScene:
    """An Embree BVH of ``vertices (V, 3)`` world metres and ``faces (F, 3)`` vertex indices.

    Args:
        vertices: (V, 3) world points, metres.
        faces: (F, 3) vertex indices.
        origin: (3,) world point that becomes the local origin (default: the bounding-box centre).
        scale: local units per metre (default 1).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, *, origin: np.ndarray | None = None,
                 scale: float = 1.0) -> None:
        vertices = np.asarray(vertices, dtype=np.float64)
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise ValueError(f"vertices: expected (V, 3), got {vertices.shape}")
        faces = np.asarray(faces)
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise ValueError(f"faces: expected (F, 3), got {faces.shape}")
        if not scale > 0:
            raise ValueError(f"scale: must be > 0, got {scale}")
        self.origin = box_centre(vertices) if origin is None else np.asarray(origin, dtype=np.float64)
        self.scale = float(scale)
        self.scene = rtcore_scene.EmbreeScene()
        self._mesh = TriangleMesh(scene=self.scene, vertices=self._local(vertices),
                                  indices=np.ascontiguousarray(faces, dtype=np.int32))

    def _local(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> float32 local frame of the BVH."""
        local = np.asarray(points, dtype=np.float64) - self.origin
        if self.scale != 1.0:
            local = local * self.scale
        return local.astype(np.float32)

    def first_face(self, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """(N,) int face index of the first hit of each ray, -1 on a miss (no distances computed).

        Args:
            origins: (N, 3) world points, metres.
            dirs: (N, 3) world unit directions.
        """
        return np.asarray(self.scene.run(self._local(origins), np.asarray(dirs).astype(np.float32)))

    def first_hit(self, origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(face index or -1 (N,) int, float32 Embree distance in metres as float64 (N,)) of each unit ray."""
        out = self.scene.run(self._local(origins), np.asarray(dirs).astype(np.float32), output=1)
        t = np.asarray(out["tfar"], dtype=np.float64)
        if self.scale != 1.0:
            t = t / self.scale
        return np.asarray(out["primID"]), t

    def occluded(self, origins: np.ndarray, dirs: np.ndarray, dists: np.ndarray) -> np.ndarray:
        """(N,) bool: whether each unit ray hits any face within ``(0, dists)`` metres."""
        out = self.scene.run(
            self._local(origins),
            np.asarray(dirs).astype(np.float32),
            dists=(np.asarray(dists, dtype=np.float64) * self.scale).astype(np.float32),
            query="OCCLUDED",
        )
        return np.asarray(out) != -1
