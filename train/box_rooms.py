"""Synthetic box rooms: exact ray-cast geometry for CPU training runs and tests (``[data] source =
"synthetic"``).

A box room is an axis-aligned box (metres, world Z up) with one colour and a sine pattern per face;
views of pinhole, equidistant fisheye and equirectangular cameras are ray cast exactly and handed
to the trainer as :class:`~lenscope.train.batch.Batch` es through the same producer, poses, scale
and solid-angle weights as the shard stream's. :class:`SyntheticStream` is deterministic,
resumable and rank-aware.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass

import numpy as np

from lenscope.camera_models import Equirectangular, Fisheye624, Pinhole
from lenscope.camera_models.base import centred
from lenscope.camera_models.rotations import axis_angle, look_at
from lenscope.colour import srgb_oetf
from lenscope.train.batch import Batch
from lenscope.train.engine.tuples import IMAGENET_MEAN, IMAGENET_STD, solid_angle_weights, tuple_scale, view_pose

#: OpenCV camera axes of a camera looking along world +X, Z up (docs/conventions.md)
_R_BASE = look_at(np.array([1.0, 0.0, 0.0]))
_AXES = np.eye(3)


def camera_rays(kind: str, h: int, w: int, fov_deg: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Rays (h, w, 3) (OpenCV frame), validity (h, w) and native log aspect of a camera whose full
    native image is resized anisotropically to (h, w). ``kind``: "pinhole" (native 4:3, horizontal
    FoV), "fisheye" (equidistant circular image inscribed in a 1:1 frame, FoV of the circle) or
    "equirect" (full 360 x 180 panorama, native 2:1). The models are ``lenscope.camera_models``'."""
    cx, cy = centred(w, h)
    if kind == "pinhole":
        tx = math.tan(math.radians(fov_deg) / 2)
        rays, _ = Pinhole(width=w, height=h, fx=w / (2 * tx), fy=h / (1.5 * tx), cx=cx, cy=cy).ray_grid()
        return rays, np.ones((h, w), bool), math.log(4 / 3)
    if kind == "fisheye":
        fov = math.radians(fov_deg)
        cam = Fisheye624(width=w, height=h, fx=w / fov, fy=h / fov, cx=cx, cy=cy, max_fov_deg=fov_deg)
        pix = cam.pixel_grid()
        c = np.array([cx, cy])
        r = np.linalg.norm((pix - c) / (np.array([w, h]) / 2), axis=-1)  # 1 on the image circle
        # pixels outside the circle keep the ray of the rim point in their direction (a smooth ray field)
        rays, _ = cam.unproject(c + (pix - c) / np.maximum(r, 1.0)[..., None])
        return rays, r <= 1.0, 0.0
    if kind == "equirect":
        rays, _ = Equirectangular(width=w, height=h).ray_grid()
        return rays, np.ones((h, w), bool), math.log(2.0)
    raise ValueError(f"kind must be pinhole, fisheye or equirect, got {kind!r}")


@dataclass(frozen=True)
class BoxRoom:
    """An axis-aligned room ``[-ext, ext]`` (world, Z up, metres) with a procedural texture."""

    ext: np.ndarray  #: half extents (3,)
    colours: np.ndarray  #: base linear colour of the six faces (6, 3): -x, +x, -y, +y, -z, +z
    freq: np.ndarray  #: stripe frequency of each face, cycles per metre (6,)

    @classmethod
    def random(cls, rng: np.random.Generator) -> "BoxRoom":
        # walls carry stripes of 0.8-2.5 cycles/m; floor and ceiling a slow 0.2-0.6 cycles/m pattern
        # (plain painted ceilings, large floor tiles)
        freq = np.concatenate([rng.uniform(0.8, 2.5, 4), rng.uniform(0.2, 0.6, 2)])
        return cls(ext=rng.uniform([1.5, 1.5, 1.2], [3.0, 3.0, 1.6]), colours=rng.uniform(0.1, 0.9, (6, 3)), freq=freq)

    def cast(self, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances along unit world rays (..., 3) from an inside ``origin`` and display-sRGB colours."""
        with np.errstate(divide="ignore", invalid="ignore"):
            t_axis = (np.sign(dirs) * self.ext - origin) / dirs
        t_axis = np.where(np.abs(dirs) > 1e-12, t_axis, np.inf)
        axis = np.argmin(t_axis, axis=-1)
        t = np.take_along_axis(t_axis, axis[..., None], -1)[..., 0]
        hit = origin + t[..., None] * dirs
        face = 2 * axis + (np.take_along_axis(dirs, axis[..., None], -1)[..., 0] > 0)
        # in-plane coordinates of the hit point on its face
        a = np.take_along_axis(hit, ((axis + 1) % 3)[..., None], -1)[..., 0]
        b = np.take_along_axis(hit, ((axis + 2) % 3)[..., None], -1)[..., 0]
        f = self.freq[face]
        pattern = 0.7 + 0.3 * np.sin(2 * math.pi * f * a) * np.cos(2 * math.pi * f * b)
        rgb = srgb_oetf(self.colours[face] * pattern[..., None]).astype(np.float64)
        return t, rgb


def box_room_view(room: BoxRoom, c2w: np.ndarray, kind: str, h: int, w: int, fov_deg: float) -> dict[str, np.ndarray]:
    """One view of ``room``: display RGB (h, w, 3) in [0, 1], rays, radial depth, mask, log aspect."""
    rays, valid, aspect = camera_rays(kind, h, w, fov_deg)
    dirs = rays @ c2w[:3, :3].T
    depth, rgb = room.cast(c2w[:3, 3], dirs)
    rgb = np.where(valid[..., None], rgb, 0.0)
    return {"rgb": rgb, "rays": rays, "depth": np.where(valid, depth, 0.0), "mask": valid, "aspect": aspect}


def random_pose(rng: np.random.Generator, room: BoxRoom, margin: float = 0.5, pitch_deg: float = 20.0,
                roll_deg: float = 10.0) -> np.ndarray:
    """A camera-to-world 4x4 inside ``room``: random yaw, pitch within ``pitch_deg``, roll within ``roll_deg``."""
    yaw = axis_angle(_AXES[2], rng.uniform(-math.pi, math.pi))
    pitch = axis_angle(_AXES[1], math.radians(rng.uniform(-pitch_deg, pitch_deg)))
    roll = axis_angle(_AXES[0], math.radians(rng.uniform(-roll_deg, roll_deg)))
    rot = yaw @ pitch @ roll @ _R_BASE
    t = rng.uniform(-(room.ext - margin), room.ext - margin)
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rot, t
    return out


def box_room_batch(rng: np.random.Generator, batch_size: int, k: int, bucket: tuple[int, int],
                   kinds: tuple[str, ...] = ("pinhole", "fisheye", "equirect")) -> Batch:
    """A :class:`~lenscope.train.batch.Batch` of random box rooms (one room per tuple): per-view
    records in the tuple engine's contract (the engine's solid-angle weights, poses and scale)."""
    h, w = bucket
    tuples, metas, scales = [], [], []
    for bi in range(batch_size):
        room = BoxRoom.random(rng)
        poses = [random_pose(rng, room) for _ in range(k)]
        ref_inv = np.linalg.inv(poses[0])
        views, rel, records = [], [], []
        for i, pose in enumerate(poses):
            kind = kinds[(bi + i) % len(kinds)] if i < len(kinds) else kinds[int(rng.integers(len(kinds)))]
            fov = {"pinhole": rng.uniform(60, 90), "fisheye": rng.uniform(160, 200), "equirect": 360.0}[kind]
            v = box_room_view(room, pose, kind, h, w, fov)
            m = ref_inv @ pose
            rel.append((m[:3, :3], m[:3, 3]))
            rays = v["rays"].astype(np.float32)
            views.append({
                "img": ((v["rgb"].astype(np.float32) - IMAGENET_MEAN) / IMAGENET_STD).transpose(2, 0, 1),
                "aspect": float(v["aspect"]), "is_pano": kind == "equirect", "rays": rays,
                "depth": v["depth"].astype(np.float32), "mask": v["mask"],
                "weights": solid_angle_weights(rays, v["mask"]), **view_pose(*rel[-1])})
            records.append({"model": kind, "fov_deg": float(fov)})
        tuples.append(views)
        scales.append(tuple_scale(views, rel))
        metas.append({"scene": "boxroom", "poses": list(range(k)), "mode": "synthetic", "views": records, "index": bi})
    return Batch.from_views(tuples, metas, scales)


class SyntheticStream:
    """Deterministic, resumable, rank-aware stream of box-room batches.

    Batch ``n`` of rank ``r`` is a pure function of (seed, n * world_size + r); with ``pool > 0`` the
    stream cycles over the first ``pool`` batches. ``K`` is drawn per batch in ``[k_min, k_max]``, the
    bucket from ``buckets``; a batch holds ``floor(image_budget / K)`` tuples (at least one).
    """

    def __init__(self, seed: int = 0, image_budget: int = 6, k_min: int = 2, k_max: int = 3,
                 buckets=((28, 56),), pool: int = 0, rank: int = 0, world_size: int = 1):
        self.seed, self.image_budget, self.k_min, self.k_max = seed, image_budget, k_min, k_max
        self.buckets = [tuple(int(s) for s in b) for b in buckets]
        self.pool, self.rank, self.world_size = pool, rank, world_size
        self.index = 0
        desc = json.dumps({"kind": "boxroom/2", "seed": seed, "image_budget": image_budget, "k": [k_min, k_max],
                           "buckets": self.buckets, "pool": pool}, sort_keys=True)
        self.fingerprint = hashlib.sha256(desc.encode()).hexdigest()
        self._cache: dict[int, dict] = {}

    def batch(self, n: int) -> Batch:
        n = n % self.pool if self.pool else n
        if n in self._cache:
            return self._cache[n]
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, n * self.world_size + self.rank]))
        k = int(rng.integers(self.k_min, self.k_max + 1))
        bucket = self.buckets[int(rng.integers(len(self.buckets)))]
        out = box_room_batch(rng, max(1, self.image_budget // k), k, bucket)
        if self.pool:
            self._cache[n] = out
        return out

    def __iter__(self):
        return self

    def __next__(self) -> Batch:
        out = self.batch(self.index)
        self.index += 1
        return out

    def state_dict(self) -> dict:
        return {"index": self.index}

    def load_state_dict(self, state: dict) -> None:
        self.index = int(state["index"])
