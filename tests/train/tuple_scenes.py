"""Tiny synthetic scenes for the tuple-engine tests: analytic box rooms rendered as panoramas.

A room is an axis-aligned box (metres, world Z up) with a few boxes inside and one window
(mask 0, depth 0) on the +X wall. Panoramas are ray-cast analytically with the equirectangular
mapping of docs/conventions.md (the real camera model's ray grid), coloured with a checker texture
so that resampling has something to show, written as real scene directories (poses.json, EXR
renders, mask PNG, covisibility.npy) and packed by the real shard writer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lenscope.atomic import write_json
from lenscope.camera_models import Equirectangular
from lenscope.camera_models.rotations import look_at

from synthetic_scenes import write_render

ROOM = (np.array([-3.0, -2.0, 0.0]), np.array([3.0, 2.0, 2.6]))
BOXES = [
    (np.array([-1.6, -1.9, 0.0]), np.array([-0.6, -1.2, 0.9])),
    (np.array([1.0, 0.8, 0.0]), np.array([2.2, 1.9, 1.8])),
    (np.array([-0.3, 0.6, 0.0]), np.array([0.3, 1.2, 0.5])),
]
WINDOW = ((-0.6, 0.6), (1.0, 2.0))  # (y range, z range) on the wall x = +3


def _slab(o, d, lo, hi):
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0 = (lo - o) * inv
        t1 = (hi - o) * inv
    tmin = np.nanmax(np.minimum(t0, t1), axis=-1)
    tmax = np.nanmin(np.maximum(t0, t1), axis=-1)
    return tmin, tmax


def cast(origins: np.ndarray, dirs: np.ndarray):
    """First hit of rays (N, 3) in the room: (distance, surface id, hit point, window flag)."""
    _, t_room = _slab(origins, dirs, *ROOM)
    t = t_room.copy()
    sid = np.zeros(len(dirs), dtype=np.int64)
    for i, (lo, hi) in enumerate(BOXES):
        tmin, tmax = _slab(origins, dirs, lo, hi)
        hit = (tmin <= tmax) & (tmin > 1e-6) & (tmin < t)
        t = np.where(hit, tmin, t)
        sid = np.where(hit, i + 1, sid)
    p = origins + t[:, None] * dirs
    window = (sid == 0) & (np.abs(p[:, 0] - ROOM[1][0]) < 1e-6) & (p[:, 1] > WINDOW[0][0]) & (p[:, 1] < WINDOW[0][1]) \
        & (p[:, 2] > WINDOW[1][0]) & (p[:, 2] < WINDOW[1][1])
    return t, sid, p, window


def render_panorama(c2w: np.ndarray, width: int):
    """rgb (H, W, 3) float32 scene-linear, depth (H, W) float32 radial, mask (H, W) bool."""
    cam = Equirectangular(width=width, height=width // 2)
    rays, _ = cam.ray_grid()
    dirs = rays.reshape(-1, 3) @ c2w[:3, :3].T
    o = np.broadcast_to(c2w[:3, 3], dirs.shape)
    t, sid, p, window = cast(o, dirs)
    check = (np.floor(p * 3.0).astype(np.int64).sum(-1) % 2).astype(np.float32)
    base = np.array([[0.8, 0.7, 0.6], [0.9, 0.2, 0.2], [0.2, 0.8, 0.3], [0.2, 0.3, 0.9]], dtype=np.float32)[sid]
    shade = 0.35 + 0.65 * check[:, None]
    light = 1.0 + 0.5 * (p[:, 2:3] / 2.6)
    rgb = (base * shade * light).astype(np.float32)
    rgb[window] = np.array([4.0, 4.0, 4.5], dtype=np.float32)  # a bright sky
    mask = ~window
    depth = np.where(mask, t, 0.0).astype(np.float32)
    H = width // 2
    return rgb.reshape(H, width, 3), depth.reshape(H, width), mask.reshape(H, width)


def fibonacci(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    th = np.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], -1)


def covisibility(centres: np.ndarray, n: int = 96) -> np.ndarray:
    """Offline covisibility c_kl = min(cov(k->l), cov(l->k)) with ``n`` sphere directions (5 cm)."""
    K = len(centres)
    dirs = fibonacci(n)
    cov = np.eye(K, dtype=np.float64)
    frac = np.zeros((K, K))
    for k in range(K):
        t, _, p, window = cast(np.broadcast_to(centres[k], dirs.shape), dirs)
        p = p[~window]
        for l in range(K):
            if l == k:
                continue
            v = p - centres[l]
            dist = np.linalg.norm(v, axis=-1)
            tt, *_ = cast(np.broadcast_to(centres[l], v.shape), v / dist[:, None])
            frac[k, l] = np.mean(np.abs(tt - dist) < 0.05) if len(p) else 0.0
    cov = np.minimum(frac, frac.T)
    np.fill_diagonal(cov, 1.0)
    return cov.astype(np.float32)


def pose_positions(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` optical centres in the free space of the room (away from the walls and boxes)."""
    out = []
    while len(out) < n:
        c = rng.uniform([-2.5, -1.6, 1.1], [2.5, 1.6, 1.7])
        if all(not (np.all(c > lo - 0.3) and np.all(c < hi + 0.3)) for lo, hi in BOXES):
            out.append(c)
    return np.array(out)


def write_scene_dir(path: Path, seed: int, n_poses: int = 6, width: int = 256) -> Path:
    """A scene directory laid out as docs/architecture.md says (poses, renders, covisibility)."""
    rng = np.random.default_rng(seed)
    path.mkdir(parents=True, exist_ok=True)
    centres = pose_positions(rng, n_poses)
    poses = []
    for i, c in enumerate(centres):
        yaw = rng.uniform(-np.pi, np.pi)
        c2w = np.eye(4)
        c2w[:3, :3] = look_at(np.array([np.cos(yaw), np.sin(yaw), 0.0]))
        c2w[:3, 3] = c
        poses.append({"index": i, "room": 0, "c2w": c2w.tolist()})
        rgb, depth, mask = render_panorama(c2w, width)
        write_render(path / "renders" / f"{i:04d}", rgb, depth, mask)
    cam = Equirectangular(width=width, height=width // 2)
    write_json(path / "poses.json", {"camera": cam.to_dict(), "poses": poses})
    np.save(path / "covisibility.npy", covisibility(centres))
    write_json(path / "scene.json", {"seed": seed})
    return path


def make_shard(root: Path, n_scenes: int = 2, n_poses: int = 6, width: int = 256, name: str = "s.tar") -> Path:
    """Write ``n_scenes`` synthetic scenes into one real shard under ``root``; returns its path."""
    from lenscope.shards.writer import write_shard

    dirs = [write_scene_dir(root / f"scene{s:03d}", seed=s, n_poses=n_poses, width=width) for s in range(n_scenes)]
    out = root / name
    write_shard(dirs, out)
    return out
