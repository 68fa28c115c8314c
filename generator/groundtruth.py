"""Exact per-pixel ground truth of a panorama by ray casting the scene mesh at pixel centres.

For each pixel the unit ray of the camera model (OpenCV camera frame, pixel centres, see
docs/conventions.md) is rotated into the world and cast from the optical centre with Embree
(:class:`lenscope.shards.raycast.EmbreeScene`, package embreex). Embree finds the first triangle in float32; the
distance to that triangle's plane is then recomputed in float64, so depth does not carry Embree's
single-precision error. There is no pixel filter: every value belongs to the ray through the pixel
centre.

- depth: radial distance along the unit ray (``|X_c|``), metres, float32; 0 where invalid;
- rays: unit rays in the camera frame, float32, (H, W, 3);
- mask: True where the first hit is a solid face (``face_solid``); glass, emitters, open portals
  and misses are False;
- labels of the same first hits (every hit face counts, glass and emitters too): the unit world-frame
  geometric normal of the hit face turned to face the camera, its NYU-40 class (``face_semantic``) and
  its instance id (scene object id + 1, 0 for architecture); 0 on a miss.

:func:`render_groundtruth` casts once and gives all six; :func:`write_groundtruth` writes them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import trimesh

from lenscope.shards.raycast import EmbreeScene

#: rays per Embree call (bounds the temporary memory of one call)
CHUNK = 1 << 20


class RayCaster:
    """A scene mesh prepared once for many first-hit ray queries (Embree BVH, float64 distances)."""

    def __init__(self, mesh: Any) -> None:
        self.vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        self.face_solid = np.asarray(mesh.face_solid, dtype=bool)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise ValueError(f"mesh.vertices: expected (V, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise ValueError(f"mesh.faces: expected (F, 3), got {self.faces.shape}")
        if self.face_solid.shape != (len(self.faces),):
            raise ValueError(f"mesh.face_solid: expected ({len(self.faces)},), got {self.face_solid.shape}")
        tri = self.vertices[self.faces]
        # The BVH frame and query rounding of trimesh's RayMeshIntersector, which this caster used
        # before: origin at the vertex minimum, the bounding-box diagonal of the referenced vertices
        # scaled to 100 (keeps every earlier ground truth bit-identical).
        used = tri.reshape(-1, 3)
        diagonal = float((np.ptp(used, axis=0) ** 2).sum() ** 0.5) if len(used) else 1.0
        scale = 100.0 / diagonal if diagonal >= trimesh.tol.zero else 100.0
        self._scene = EmbreeScene(self.vertices, self.faces, origin=self.vertices.min(axis=0), scale=scale)
        self._v0 = tri[:, 0]
        self.face_normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        length = np.linalg.norm(self.face_normal, axis=1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            #: (F, 3) float64 unit geometric normals (0 for a degenerate face, which no ray hits)
            self.face_unit_normal = np.where(length > 0, self.face_normal / length, 0.0)

    def first_hit(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First triangle hit by each ray and the float64 distance to it (``inf`` on a miss).

        Args:
            origins: (N, 3) world points, metres.
            directions: (N, 3) world unit directions.

        Returns:
            (tri (N,) int64, -1 on a miss; t (N,) float64 distance along the unit direction).
        """
        origins = np.asarray(origins, dtype=np.float64)
        directions = np.asarray(directions, dtype=np.float64)
        if origins.shape != directions.shape or origins.ndim != 2 or origins.shape[1] != 3:
            raise ValueError(f"origins/directions: expected matching (N, 3), got {origins.shape}, {directions.shape}")
        n = len(origins)
        tri = np.empty(n, dtype=np.int64)
        for s in range(0, n, CHUNK):
            # float32 origins and float32-unitised directions: trimesh's ``intersects_first`` rounding
            o = origins[s : s + CHUNK].astype(np.float32)
            d = trimesh.util.unitize(directions[s : s + CHUNK].astype(np.float32))
            tri[s : s + CHUNK] = self._scene.first_face(o, d)
        t = np.full(n, np.inf)
        hit = tri >= 0
        nrm = self.face_normal[tri[hit]]
        denom = np.einsum("ij,ij->i", nrm, directions[hit])
        num = np.einsum("ij,ij->i", nrm, self._v0[tri[hit]] - origins[hit])
        with np.errstate(divide="ignore", invalid="ignore"):
            th = num / denom
        # a ray grazing its triangle's plane has no stable plane distance: keep it as a miss
        good = np.isfinite(th) & (th > 0)
        t[np.flatnonzero(hit)[good]] = th[good]
        tri[np.flatnonzero(hit)[~good]] = -1
        return tri, t


def camera_rays(camera: Any) -> np.ndarray:
    """(H, W, 3) float64 unit rays at pixel centres in the OpenCV camera frame, from the camera model."""
    rays, valid = camera.ray_grid()
    rays = np.asarray(rays, dtype=np.float64)
    if rays.shape != (camera.height, camera.width, 3):
        raise ValueError(f"camera.ray_grid: expected ({camera.height}, {camera.width}, 3), got {rays.shape}")
    return rays


def cast_camera(
    mesh: Any, c2w: np.ndarray, camera: Any, *, caster: RayCaster | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First hits of a camera's pixel-centre rays.

    Returns:
        rays (H, W, 3) float64 unit camera-frame rays, dirs (H*W, 3) float64 world directions,
        tri (H*W,) int64 first-hit face (-1 on a miss), t (H*W,) float64 distance (``inf`` on a miss).
    """
    c2w = np.asarray(c2w, dtype=np.float64)
    if c2w.shape != (4, 4):
        raise ValueError(f"c2w: expected (4, 4), got {c2w.shape}")
    caster = caster if caster is not None else RayCaster(mesh)
    rays = camera_rays(camera)
    dirs = rays.reshape(-1, 3) @ c2w[:3, :3].T
    origins = np.broadcast_to(c2w[:3, 3], dirs.shape)
    tri, t = caster.first_hit(origins, dirs)
    return rays, dirs, tri, t


def exact_groundtruth(
    mesh: Any, c2w: np.ndarray, camera: Any, *, caster: RayCaster | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact depth, rays and validity mask of one panorama.

    Args:
        mesh: SceneMesh (vertices (V,3) world metres, faces (F,3), face_solid (F,)).
        c2w: (4, 4) camera-to-world pose, OpenCV camera axes, world frame.
        camera: a camera model with ``width``, ``height`` and ``ray_grid()`` (normally Equirectangular).
        caster: a RayCaster of ``mesh`` to reuse across poses (built here when None).

    Returns:
        depth (H, W) float32 radial metres (0 where invalid), rays (H, W, 3) float32 unit camera-frame
        rays, mask (H, W) bool.
    """
    caster = caster if caster is not None else RayCaster(mesh)
    rays, _, tri, t = cast_camera(mesh, c2w, camera, caster=caster)
    return groundtruth_from_hits(caster, rays, tri, t)


def groundtruth_from_hits(caster: RayCaster, rays: np.ndarray, tri: np.ndarray,
                          t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth, rays and mask (as :func:`exact_groundtruth`) from the hits of :func:`cast_camera`."""
    h, w = rays.shape[:2]
    mask = tri >= 0
    mask[mask] = caster.face_solid[tri[mask]]
    depth = np.where(mask, t, 0.0).astype(np.float32)
    return depth.reshape(h, w), rays.astype(np.float32), mask.reshape(h, w)


def face_instance_ids(mesh: Any) -> np.ndarray:
    """(F,) uint16 instance id of every face: scene object ``id + 1`` for faces of ``objects`` (mesh
    rows named ``obj<id>_<category>``), 0 for architecture (rooms, openings)."""
    row_id = np.zeros(len(mesh.objects) + 1, dtype=np.uint16)
    for i, o in enumerate(mesh.objects):
        name = o["name"]
        if name.startswith("obj"):
            row_id[i] = int(name[3:].split("_", 1)[0]) + 1
    return row_id[np.asarray(mesh.face_object, dtype=np.int64)]


def labels_from_hits(caster: RayCaster, face_semantic: np.ndarray, face_instance: np.ndarray, shape: tuple[int, int],
                     dirs: np.ndarray, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-pixel labels of the first hits: every hit face counts (glass and emitters too).

    Returns:
        normal (H, W, 3) float32 unit world-frame geometric normal of the hit face, turned to face the
        camera (``n . d < 0``), 0 on a miss; semantic (H, W) uint16 NYU-40 id, 0 on a miss; instance
        (H, W) uint16 object id (:func:`face_instance_ids`), 0 for architecture and misses.
    """
    # whole-array gathers (a miss reads face 0, then is zeroed): no boolean-masked copies per pixel
    hit = tri >= 0
    face = np.where(hit, tri, 0)
    n = caster.face_unit_normal[face]
    n *= np.where(np.einsum("ij,ij->i", n, dirs) > 0, -1.0, 1.0)[:, None]
    n[~hit] = 0.0
    semantic = np.asarray(face_semantic).astype(np.uint16)[face] * hit
    instance = np.asarray(face_instance, dtype=np.uint16)[face] * hit
    h, w = shape
    return (n.astype(np.float32).reshape(h, w, 3), semantic.astype(np.uint16).reshape(h, w),
            instance.astype(np.uint16).reshape(h, w))


def render_groundtruth(mesh: Any, c2w: np.ndarray, camera: Any, *, caster: RayCaster | None = None,
                       face_instance: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The exact ground truth and labels of one render from ONE cast of its pixel-centre rays.

    Args:
        mesh: SceneMesh (vertices, faces, face_solid, face_semantic, face_object, objects).
        c2w: (4, 4) camera-to-world pose, OpenCV camera axes, world frame.
        camera: a camera model with ``width``, ``height`` and ``ray_grid()``.
        caster: a RayCaster of ``mesh`` to reuse across renders (built here when None).
        face_instance: :func:`face_instance_ids` of ``mesh`` to reuse (computed here when None).

    Returns:
        ``depth`` (H, W) float32, ``rays`` (H, W, 3) float32, ``mask`` (H, W) bool (as
        :func:`exact_groundtruth`), ``normal`` (H, W, 3) float32 world frame, ``semantic`` and
        ``instance`` (H, W) uint16 (as :func:`labels_from_hits`).
    """
    caster = caster if caster is not None else RayCaster(mesh)
    face_instance = face_instance if face_instance is not None else face_instance_ids(mesh)
    rays, dirs, tri, t = cast_camera(mesh, c2w, camera, caster=caster)
    depth, rays32, mask = groundtruth_from_hits(caster, rays, tri, t)
    normal, semantic, instance = labels_from_hits(caster, mesh.face_semantic, face_instance, mask.shape, dirs, tri)
    return {"depth": depth, "rays": rays32, "mask": mask, "normal": normal, "semantic": semantic,
            "instance": instance}


def mask_png_bytes(mask: np.ndarray) -> bytes:
    """An (H, W) bool mask as an 8-bit greyscale 0/255 PNG (deterministic bytes)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.where(mask, 255, 0).astype(np.uint8), mode="L").save(buf, format="PNG", compress_level=6)
    return buf.getvalue()


def write_groundtruth(folder: Any, gt: dict[str, np.ndarray]) -> list[str]:
    """Write one render's :func:`render_groundtruth` into ``folder`` atomically: ``depth.exr``,
    ``rays.exr``, ``mask.png`` (``scene_folder.GROUND_TRUTH``), then the labels (:func:`write_labels`).
    Returns the file names written, in that order."""
    from pathlib import Path

    from lenscope import scene_folder as sf
    from lenscope.atomic import write_bytes
    from lenscope.shards.exr import write_exr

    d = Path(folder)
    rays = gt["rays"]
    write_exr(d / sf.DEPTH, {"Z": gt["depth"]})
    write_exr(d / sf.RAYS, {"X": rays[..., 0], "Y": rays[..., 1], "Z": rays[..., 2]})
    write_bytes(d / sf.MASK, mask_png_bytes(gt["mask"]))
    return [*sf.GROUND_TRUTH, *write_labels(d, gt["normal"], gt["semantic"], gt["instance"])]


def write_labels(folder: Any, normal: np.ndarray, semantic: np.ndarray, instance: np.ndarray) -> list[str]:
    """Write one render's labels (:func:`labels_from_hits`) into ``folder`` atomically: ``normal.exr``
    (float32 X, Y, Z), ``semantic.png`` and ``instance.png`` (16-bit greyscale). Returns
    ``scene_folder.LABELS``."""
    from pathlib import Path

    from lenscope import scene_folder as sf
    from lenscope.atomic import write_bytes
    from lenscope.shards.exr import write_exr
    from lenscope.shards.format import encode_u16_png

    d = Path(folder)
    write_exr(d / sf.NORMAL, {c: np.ascontiguousarray(normal[..., i]) for i, c in enumerate("XYZ")})
    write_bytes(d / sf.SEMANTIC, encode_u16_png(semantic))
    write_bytes(d / sf.INSTANCE, encode_u16_png(instance))
    return list(sf.LABELS)
