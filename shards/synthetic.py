"""Synthetic scene directories for tests, benchmarks and demos (no Blender needed).

A box room (optionally split by a wall with a doorway, optionally with furniture boxes) is built with
trimesh; each panorama pose is ray cast at pixel centres with Embree: radial depth, a validity mask
(solid first hit), unit rays from the equirectangular formula of docs/conventions.md (written out here,
independently of ``lenscope.camera_models``) and a smooth Lambert-shaded HDR RGB with sensor noise. The
files follow the scene directory layout of docs/architecture.md. With ``views=True`` a scene is of
generation 1: each pose also gets direct views (two small pinholes and an equidistant 180-degree
fisheye, seeded orientations, rays from ``lenscope.camera_models``' ``ray_grid``) and ``views.json``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh

from lenscope.atomic import write_json
from lenscope.shards.exr import DEFAULT_COMPRESSION, write_exr

WALL = 0.10
#: camera-to-world rotation of a level camera looking along world +X (docs/conventions.md)
R_LOOK_X = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def slab(lo, hi) -> trimesh.Trimesh:
    """An axis-aligned box from corner ``lo`` to corner ``hi`` (world metres)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    box = trimesh.creation.box(extents=hi - lo)
    box.apply_translation(0.5 * (lo + hi))
    return box


def _concat(parts: list[trimesh.Trimesh], solid: list[bool]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    vertices, faces, face_solid, offset = [], [], [], 0
    for part, s in zip(parts, solid):
        vertices.append(part.vertices)
        faces.append(part.faces + offset)
        face_solid.append(np.full(len(part.faces), s))
        offset += len(part.vertices)
    return np.concatenate(vertices), np.concatenate(faces).astype(np.int32), np.concatenate(face_solid)


def rooms_mesh(
    length: float = 8.0, depth: float = 4.0, height: float = 2.5, wall_x: float | None = None,
    door: float = 0.0, glass: bool = False, furniture: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed room ``[0, length] x [0, depth] x [0, height]`` (inner faces; 10 cm slabs), optionally split
    by a wall at ``x = wall_x`` with a centred doorway ``door`` metres wide and 2.1 m high, the doorway
    optionally closed by a non-solid glass pane, optionally with furniture boxes.
    Returns ``vertices (V,3) float64, faces (F,3) int32, face_solid (F,) bool``."""
    t = WALL
    parts = [
        slab((-t, -t, -t), (length + t, depth + t, 0)),
        slab((-t, -t, height), (length + t, depth + t, height + t)),
        slab((-t, -t, 0), (0, depth + t, height)),
        slab((length, -t, 0), (length + t, depth + t, height)),
        slab((0, -t, 0), (length, 0, height)),
        slab((0, depth, 0), (length, depth + t, height)),
    ]
    solid = [True] * len(parts)
    if wall_x is not None:
        x0, x1 = wall_x - t / 2, wall_x + t / 2
        if door <= 0:
            parts.append(slab((x0, 0, 0), (x1, depth, height)))
            solid.append(True)
        else:
            y0, y1 = depth / 2 - door / 2, depth / 2 + door / 2
            parts += [slab((x0, 0, 0), (x1, y0, height)), slab((x0, y1, 0), (x1, depth, height)),
                      slab((x0, y0, 2.1), (x1, y1, height))]
            solid += [True, True, True]
            if glass:
                parts.append(slab((wall_x - 0.005, y0, 0), (wall_x + 0.005, y1, 2.1)))
                solid.append(False)
    if furniture:
        # boxes given as fractions of the room, clear of a middle wall at x = length / 2
        size = np.array([length, depth, 1.0])
        for lo, hi in [((0.08, 0.075, 0), (0.33, 0.3, 0.8)), ((0.67, 0.625, 0), (0.92, 0.95, 1.9)),
                       ((0.6, 0.45, 0), (0.7, 0.65, 0.45)), ((0.03, 0.75, 1.2), (0.23, 0.975, 1.5))]:
            parts.append(slab(np.array(lo) * size, np.array(hi) * size))
            solid.append(True)
        # a window pane (non-solid) in the back wall
        parts.append(slab((length * 0.15, depth - 0.005, 1.0), (length * 0.3, depth + 0.005, 1.8)))
        solid.append(False)
    return _concat(parts, solid)


def equirect_rays(width: int, height: int) -> np.ndarray:
    """Unit rays ``(H, W, 3)`` float64 of an equirectangular image (docs/conventions.md), camera frame."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    lon = 2 * np.pi * (u - 0.5)
    lat = np.pi * (0.5 - v)
    lon, lat = np.meshgrid(lon, lat)
    return np.stack([np.cos(lat) * np.sin(lon), -np.sin(lat), np.cos(lat) * np.cos(lon)], axis=-1)


def yaw_pose(centre, yaw_deg: float) -> np.ndarray:
    """A level camera-to-world pose at ``centre`` looking along +X turned by ``yaw_deg`` about +Z."""
    a = np.deg2rad(yaw_deg)
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    c2w = np.eye(4)
    c2w[:3, :3] = rz @ R_LOOK_X
    c2w[:3, 3] = centre
    return c2w


def _cast_and_shade(mesh: trimesh.Trimesh, face_solid: np.ndarray, c2w: np.ndarray, rays: np.ndarray,
                    rng: np.random.Generator, albedo: np.ndarray, light: np.ndarray):
    """Ray cast unit rays ``(N, 3)`` (camera frame) from the centre of ``c2w`` and shade the hits:
    ``rgb (N, 3) float64`` linear HDR with sensor noise, ``depth (N,)`` radial metres (0 where
    invalid), ``mask (N,) bool`` (solid first hit)."""
    from lenscope.shards.raycast import EmbreeScene

    world = rays @ c2w[:3, :3].T
    scene = EmbreeScene(mesh.vertices, mesh.faces)
    origin = np.broadcast_to(c2w[:3, 3], world.shape)
    tri, dist = scene.first_hit(origin, world)
    hit = tri >= 0
    mask = np.zeros(len(tri), bool)
    mask[hit] = face_solid[tri[hit]]
    depth = np.where(mask, dist, 0.0)
    points = origin + world * np.where(hit, dist, 0.0)[:, None]
    normals = mesh.face_normals[np.where(hit, tri, 0)]
    to_light = light - points
    dl = np.linalg.norm(to_light, axis=1, keepdims=True)
    lambert = np.abs(np.sum(normals * to_light / np.maximum(dl, 1e-9), axis=1))
    shade = 0.15 + 2.5 * lambert / np.maximum(dl[:, 0], 0.5) ** 2
    # smooth texture: a low-frequency pattern in world coordinates
    tex = 0.85 + 0.15 * np.sin(3.0 * points[:, 0]) * np.cos(2.0 * points[:, 1] + points[:, 2])
    rgb = albedo[np.where(hit, tri, 0)] * (shade * tex)[:, None]
    rgb = np.where(hit[:, None], rgb, np.array([0.4, 0.6, 1.2]))  # sky beyond a miss
    rgb = np.where((hit & ~mask)[:, None], 0.5 * rgb + 0.3, rgb)  # glass: a veil
    rgb = rgb * (1.0 + rng.normal(0.0, 0.02, rgb.shape)) + rng.normal(0.0, 0.003, rgb.shape)
    return np.clip(rgb, 0, None), depth, mask


def render_panorama(mesh: trimesh.Trimesh, face_solid: np.ndarray, c2w: np.ndarray, width: int, height: int,
                    rng: np.random.Generator, albedo: np.ndarray, light: np.ndarray):
    """Ray cast one panorama: ``rgb (H,W,3) float32`` linear HDR, ``depth (H,W) float32`` radial metres
    (0 where invalid), ``mask (H,W) bool``, ``rays (H,W,3) float32`` camera frame."""
    rays = equirect_rays(width, height)
    rgb, depth, mask = _cast_and_shade(mesh, face_solid, c2w, rays.reshape(-1, 3), rng, albedo, light)
    return (rgb.reshape(height, width, 3).astype(np.float32),
            depth.reshape(height, width).astype(np.float32), mask.reshape(height, width),
            rays.astype(np.float32))


def render_view(mesh: trimesh.Trimesh, face_solid: np.ndarray, c2w: np.ndarray, camera,
                rng: np.random.Generator, albedo: np.ndarray, light: np.ndarray):
    """Ray cast one direct view of ``camera`` (a ``lenscope.camera_models`` model) at the camera-to-world
    ``c2w (4, 4)`` (world frame, metres), through every pixel centre the model has a ray for
    (``ray_grid``): ``rgb (H,W,3) float32`` linear HDR, ``depth (H,W) float32`` radial metres,
    ``mask (H,W) bool``, ``rays (H,W,3) float32`` (OpenCV camera frame); rgb, depth, mask and rays are
    0 where the model has no ray (outside a fisheye's image circle)."""
    grid, valid = camera.ray_grid()
    h, w = valid.shape
    rgb = np.zeros((h * w, 3))
    depth = np.zeros(h * w)
    mask = np.zeros(h * w, bool)
    flat = valid.reshape(-1)
    if flat.any():
        rgb[flat], depth[flat], mask[flat] = _cast_and_shade(mesh, face_solid, np.asarray(c2w, np.float64),
                                                             grid.reshape(-1, 3)[flat], rng, albedo, light)
    return (rgb.reshape(h, w, 3).astype(np.float32), depth.reshape(h, w).astype(np.float32), mask.reshape(h, w),
            np.asarray(grid, dtype=np.float32))


def _axis_rotation(axis: int, deg: float) -> np.ndarray:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    i, j = [k for k in range(3) if k != axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def view_cameras() -> list[tuple[str, str, object]]:
    """The direct views of every pose of a synthetic generation-1 scene: ``(name, kind, camera)`` for
    two pinholes (40x30 and 36x27 px, not multiples of 8) and an equidistant fisheye (``Fisheye624``,
    all coefficients 0, 32x32 px, ``max_fov_deg`` 180)."""
    from lenscope.camera_models import Fisheye624, Pinhole

    return [("pinhole0", "pinhole", Pinhole.from_fov(80.0, 40, 30)),
            ("pinhole1", "pinhole", Pinhole.from_fov(70.0, 36, 27)),
            ("fisheye0", "fisheye", Fisheye624.from_fov(180.0, 32, 32))]


def write_views(d: Path, poses: list[np.ndarray], mesh: trimesh.Trimesh, face_solid: np.ndarray,
                albedo: np.ndarray, light: np.ndarray, seed: int, exr_compression: str) -> list[dict]:
    """Render and write the direct views of every pose (``renders/<iiii>/views/<name>/`` with rgb.exr,
    depth.exr, rays.exr, mask.png and camera.json) and ``views.json`` into scene directory ``d``;
    returns the views.json entries. Each view is centred at its pose's centre, turned from the pose by a
    seeded yaw (about the camera y axis) and pitch (about the camera x axis)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x76696577]))  # "view": apart from the panoramas
    entries = []
    for i, pose in enumerate(poses):
        for name, kind, camera in view_cameras():
            turn = _axis_rotation(1, float(rng.uniform(-180, 180))) @ _axis_rotation(0, float(rng.uniform(-30, 30)))
            c2w = np.eye(4)
            c2w[:3, :3] = pose[:3, :3] @ turn
            c2w[:3, 3] = pose[:3, 3]
            c2w = np.round(c2w, 12)
            rgb, dep, mask, rays = render_view(mesh, face_solid, c2w, camera, rng, albedo, light)
            vd = d / "renders" / f"{i:04d}" / "views" / name
            write_render(vd, rgb, dep, mask, rays, exr_compression)
            write_json(vd / "camera.json", {"camera": camera.to_dict(), "c2w": c2w.tolist()})
            entries.append({"pose": i, "name": name, "kind": kind, "camera": camera.to_dict(), "c2w": c2w.tolist()})
    write_json(d / "views.json", {"format": "lenscope.views", "version": 1, "views": entries})
    return entries


def write_mask_png(path: str | os.PathLike, mask: np.ndarray) -> None:
    """An 8-bit 0/255 greyscale PNG (deterministic bytes, atomic)."""
    import io

    from PIL import Image

    from lenscope.atomic import write_bytes

    buf = io.BytesIO()
    Image.fromarray(np.where(mask, 255, 0).astype(np.uint8), mode="L").save(buf, format="PNG")
    write_bytes(path, buf.getvalue())


def write_render(directory: str | os.PathLike, rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray,
                 rays: np.ndarray | None = None, compression: str = DEFAULT_COMPRESSION) -> None:
    """One pose's files of a scene directory (docs/architecture.md) in ``directory``, each atomic:
    ``rgb.exr`` (half R, G, B), ``depth.exr`` (float32 Z), ``rays.exr`` (X, Y, Z; only when ``rays``
    is given) and ``mask.png`` (0/255)."""
    r = Path(directory)
    r.mkdir(parents=True, exist_ok=True)
    write_exr(r / "rgb.exr", {c: rgb[..., j].astype(np.float16) for j, c in enumerate("RGB")}, compression)
    write_exr(r / "depth.exr", {"Z": depth}, compression)
    if rays is not None:
        write_exr(r / "rays.exr", {c: rays[..., j] for j, c in enumerate("XYZ")}, compression)
    write_mask_png(r / "mask.png", mask)


def _free_centres(rng: np.random.Generator, n: int, length: float, depth: float, wall_x: float | None,
                  boxes: list[tuple]) -> np.ndarray:
    """``n`` camera centres in free space: 0.3 m from walls and furniture, 1.2-1.7 m high."""
    out = []
    while len(out) < n:
        c = np.array([rng.uniform(0.3, length - 0.3), rng.uniform(0.3, depth - 0.3), rng.uniform(1.2, 1.7)])
        if wall_x is not None and abs(c[0] - wall_x) < 0.3:
            continue
        if any(np.all(c[:2] > np.array(lo[:2]) - 0.3) and np.all(c[:2] < np.array(hi[:2]) + 0.3) and c[2] < hi[2] + 0.3
               for lo, hi in boxes):
            continue
        out.append(c)
    return np.array(out)


def make_scene_dir(root: str | os.PathLike, name: str, *, width: int = 64, height: int = 32, n_poses: int = 3,
                   seed: int = 0, two_rooms: bool = False, rays_file: bool = True, camera: dict | None = None,
                   covisibility: bool = True, exr_compression: str = "zip", views: bool = False) -> Path:
    """Write a complete synthetic scene directory ``root/name`` and return its path.

    The scene is a furnished 6 x 4 m room, or with ``two_rooms`` an 8 x 4 m space split by a wall with a
    1.2 m doorway. Poses lie in free space with random yaw, drawn from ``numpy.random.default_rng``
    seeded by ``seed``. ``camera`` is the poses.json camera record (default
    ``Equirectangular(width, height).to_dict()``). With ``views`` the scene is of generation 1: every pose
    also gets the direct views of :func:`view_cameras` (:func:`write_views`); the panoramas are the
    same as without.
    """
    from lenscope.shards.covisibility import offline_covisibility

    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5CE4E]))
    d = Path(root) / name
    d.mkdir(parents=True, exist_ok=True)
    room_l, room_d, room_h = (8.0, 4.0, 2.6) if two_rooms else (6.0, 4.0, 2.6)
    wall_x = room_l / 2 if two_rooms else None
    vertices, faces, face_solid = rooms_mesh(room_l, room_d, room_h, wall_x=wall_x, door=1.2 if two_rooms else 0.0,
                                             furniture=True)
    np.savez(d / "mesh.npz", vertices=vertices, faces=faces, face_solid=face_solid)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    albedo = rng.uniform(0.2, 0.9, (len(faces), 3))
    light = np.array([room_l / 2, room_d / 2, room_h - 0.2])
    size = np.array([room_l, room_d, 1.0])
    boxes = [(np.array(lo) * size, np.array(hi) * size) for lo, hi in
             [((0.08, 0.075, 0), (0.33, 0.3, 0.8)), ((0.67, 0.625, 0), (0.92, 0.95, 1.9)),
              ((0.6, 0.45, 0), (0.7, 0.65, 0.45)), ((0.03, 0.75, 1.2), (0.23, 0.975, 1.5))]]
    centres = _free_centres(rng, n_poses, room_l, room_d, wall_x, boxes)
    poses = [yaw_pose(c, float(rng.uniform(-180, 180))) for c in centres]
    if camera is None:
        from lenscope.camera_models import Equirectangular

        camera = Equirectangular(width, height).to_dict()
    write_json(d / "poses.json", {"camera": camera, "poses": [
        {"index": i, "room": int(wall_x is not None and c[0] > wall_x), "c2w": np.round(p, 12).tolist()} for i, (p, c) in enumerate(zip(poses, centres))]})
    for i, c2w in enumerate(poses):
        rgb, dep, mask, rays = render_panorama(mesh, face_solid, c2w, width, height, rng, albedo, light)
        write_render(d / "renders" / f"{i:04d}", rgb, dep, mask, rays if rays_file else None, exr_compression)
    if views:
        write_views(d, [np.round(p, 12) for p in poses], mesh, face_solid, albedo, light, seed, exr_compression)
    if covisibility:
        np.save(d / "covisibility.npy", offline_covisibility(vertices, faces, face_solid, centres, seed=seed))
    write_json(d / "scene.json", {
        "schema": "lenscope.scene/1", "generator_version": "synthetic", "seed": seed,
        "rooms": [{"id": i, "type": "living_room", "rect": r, "floor_z": 0.0, "height": room_h}
                  for i, r in enumerate([[0.0, 0.0, room_l / 2, room_d], [room_l / 2, 0.0, room_l, room_d]]
                                        if two_rooms else [[0.0, 0.0, room_l, room_d]])],
        "provenance": [{"asset": "synthetic box room", "licence": "CC0-1.0", "source": "lenscope.shards.synthetic"}],
    })
    write_json(d / "manifest.json", {"seed": seed, "versions": {"generator": "synthetic"},
                                      "settings": {"width": width, "height": height}, "device": "cpu"})
    return d
