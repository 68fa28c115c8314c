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
from dataclasses import dataclass, field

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


#: NYU-40 ids (the scene classes' table, generator/semantics.py: wall 1, floor 2, ceiling 22, box 29;
#: the trainer does not import the generator) of the room's six faces (-x, +x, -y, +y walls,
#: -z floor, +z ceiling) and of a box
WALL, FLOOR, CEILING, BOX_CLASS = 1, 2, 22, 29
FACE_CLASSES = np.array([WALL] * 4 + [FLOOR, CEILING], dtype=np.uint16)


@dataclass(frozen=True)
class BoxRoom:
    """An axis-aligned room ``[-ext, ext]`` (world, Z up, metres) with a procedural texture and
    optional axis-aligned boxes standing on its floor (the objects: instance ids 1, 2, ...)."""

    ext: np.ndarray  #: half extents (3,)
    colours: np.ndarray  #: base linear colour of the six faces (6, 3): -x, +x, -y, +y, -z, +z
    freq: np.ndarray  #: stripe frequency of each face, cycles per metre (6,)
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)))  #: (n, 2, 3) min and max corners
    box_colours: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  #: (n, 3) linear colours

    @classmethod
    def random(cls, rng: np.random.Generator, objects: int = 0) -> "BoxRoom":
        """A random room; ``objects`` boxes on its floor (drawn after the room, so the room's own
        draws do not depend on them)."""
        # walls carry stripes of 0.8-2.5 cycles/m; floor and ceiling a slow 0.2-0.6 cycles/m pattern
        # (plain painted ceilings, large floor tiles)
        freq = np.concatenate([rng.uniform(0.8, 2.5, 4), rng.uniform(0.2, 0.6, 2)])
        ext = rng.uniform([1.5, 1.5, 1.2], [3.0, 3.0, 1.6])
        colours = rng.uniform(0.1, 0.9, (6, 3))
        boxes = np.zeros((objects, 2, 3))
        for i in range(objects):
            size = rng.uniform([0.4, 0.4, 0.4], [0.9, 0.9, 1.0])
            # in one quadrant each (+-x, +-y), clear of the walls and of the room's centre
            sx, sy = (1 if i % 2 == 0 else -1), (1 if (i // 2) % 2 == 0 else -1)
            lo_xy = rng.uniform(0.3, 1.0 - 0.1, 2) * (ext[:2] - size[:2] - 0.1)
            centre = np.array([sx * (lo_xy[0] + size[0] / 2), sy * (lo_xy[1] + size[1] / 2)])
            boxes[i, 0] = [centre[0] - size[0] / 2, centre[1] - size[1] / 2, -ext[2]]
            boxes[i, 1] = [centre[0] + size[0] / 2, centre[1] + size[1] / 2, -ext[2] + size[2]]
        return cls(ext=ext, colours=colours, freq=freq, boxes=boxes, box_colours=rng.uniform(0.1, 0.9, (objects, 3)))

    def _hits(self, origin: np.ndarray, dirs: np.ndarray):
        """First hits of unit world rays (..., 3) from an inside ``origin``: distance, hit axis, the
        ray's sign along it, and the object (-1: the room's shell, else the box index)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            t_axis = (np.sign(dirs) * self.ext - origin) / dirs
        t_axis = np.where(np.abs(dirs) > 1e-12, t_axis, np.inf)
        axis = np.argmin(t_axis, axis=-1)
        t = np.take_along_axis(t_axis, axis[..., None], -1)[..., 0]
        obj = np.full(t.shape, -1, dtype=np.int64)
        for i, (lo, hi) in enumerate(self.boxes):
            with np.errstate(divide="ignore", invalid="ignore"):
                t0, t1 = (lo - origin) / dirs, (hi - origin) / dirs
            near = np.where(np.abs(dirs) > 1e-12, np.minimum(t0, t1), -np.inf)
            far = np.where(np.abs(dirs) > 1e-12, np.maximum(t0, t1), np.inf)
            tmin, tmax = near.max(-1), far.min(-1)
            hit = (tmin <= tmax) & (tmin > 1e-9) & (tmin < t)
            t = np.where(hit, tmin, t)
            axis = np.where(hit, np.argmax(near, axis=-1), axis)
            obj = np.where(hit, i, obj)
        sign = np.take_along_axis(dirs, axis[..., None], -1)[..., 0] > 0
        return t, axis, sign, obj

    def cast(self, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances along unit world rays (..., 3) from an inside ``origin`` and display-sRGB colours."""
        out = self.cast_labels(origin, dirs)
        return out["depth"], srgb_oetf(out["albedo"]).astype(np.float64)

    def cast_labels(self, origin: np.ndarray, dirs: np.ndarray) -> dict[str, np.ndarray]:
        """The exact labels of unit world rays (..., 3) from an inside ``origin``: ``depth`` (...)
        metres, ``albedo`` (..., 3) linear colour, ``normal`` (..., 3) world-frame face normal facing
        the ray (n . d < 0), ``semantic`` (...) NYU-40 class (wall, floor, ceiling, box) and
        ``instance`` (...) (0 for the shell, box ``i`` is ``i + 1``), the label contract's."""
        t, axis, sign, obj = self._hits(origin, dirs)
        hit = origin + t[..., None] * dirs
        face = 2 * axis + sign
        # in-plane coordinates of the hit point on its face
        a = np.take_along_axis(hit, ((axis + 1) % 3)[..., None], -1)[..., 0]
        b = np.take_along_axis(hit, ((axis + 2) % 3)[..., None], -1)[..., 0]
        f = self.freq[face]
        pattern = 0.7 + 0.3 * np.sin(2 * math.pi * f * a) * np.cos(2 * math.pi * f * b)
        base = self.colours[face]
        if len(self.boxes):
            base = np.where((obj >= 0)[..., None], self.box_colours[np.maximum(obj, 0)], base)
        normal = -np.where(sign, 1.0, -1.0)[..., None] * _AXES[axis]
        semantic = np.where(obj >= 0, BOX_CLASS, FACE_CLASSES[face]).astype(np.uint16)
        return {"depth": t, "albedo": base * pattern[..., None], "normal": normal, "semantic": semantic,
                "instance": (obj + 1).astype(np.uint16)}


def box_room_view(room: BoxRoom, c2w: np.ndarray, kind: str, h: int, w: int, fov_deg: float,
                  labels: bool = False) -> dict[str, np.ndarray]:
    """One view of ``room``: display RGB (h, w, 3) in [0, 1], rays, radial depth, mask, log aspect;
    with ``labels`` also ``normal`` (h, w, 3) in the view's OpenCV camera frame, ``semantic``,
    ``instance`` (h, w) uint16 and linear ``albedo`` (h, w, 3), 0 outside the valid area."""
    rays, valid, aspect = camera_rays(kind, h, w, fov_deg)
    dirs = rays @ c2w[:3, :3].T
    lab = room.cast_labels(c2w[:3, 3], dirs)
    depth, rgb = lab["depth"], srgb_oetf(lab["albedo"]).astype(np.float64)
    rgb = np.where(valid[..., None], rgb, 0.0)
    out = {"rgb": rgb, "rays": rays, "depth": np.where(valid, depth, 0.0), "mask": valid, "aspect": aspect}
    if labels:
        out["normal"] = np.where(valid[..., None], lab["normal"] @ c2w[:3, :3], 0.0).astype(np.float32)
        out["albedo"] = np.where(valid[..., None], lab["albedo"], 0.0).astype(np.float32)
        for name in ("semantic", "instance"):
            out[name] = np.where(valid, lab[name], 0).astype(np.uint16)
    return out


def box_room_labels(room: BoxRoom, c2w: np.ndarray, rays: np.ndarray) -> dict[str, np.ndarray]:
    """The exact labels of camera-frame unit rays (..., 3) of a camera at ``c2w`` (4, 4) in ``room``
    (:meth:`BoxRoom.cast_labels`; normals still in the world frame)."""
    return room.cast_labels(np.asarray(c2w)[:3, 3], np.asarray(rays, dtype=np.float64) @ np.asarray(c2w)[:3, :3].T)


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
                   kinds: tuple[str, ...] = ("pinhole", "fisheye", "equirect"), labels: tuple[str, ...] = (),
                   objects: int = 0) -> Batch:
    """A :class:`~lenscope.train.batch.Batch` of random box rooms (one room per tuple): per-view
    records in the tuple engine's contract (the engine's solid-angle weights, poses and scale);
    ``labels`` (names of :data:`lenscope.train.engine.resample.labels.LABELS`) adds those fields,
    ``objects`` boxes stand in each room (cameras outside them)."""
    from lenscope.train.engine.resample.labels import check_labels

    labels = check_labels(labels)
    h, w = bucket
    tuples, metas, scales = [], [], []
    for bi in range(batch_size):
        room = BoxRoom.random(rng, objects=objects)
        poses = [random_pose(rng, room) for _ in range(k)]
        for i in range(k):
            while _inside_box(room, poses[i][:3, 3]):
                poses[i] = random_pose(rng, room)
        ref_inv = np.linalg.inv(poses[0])
        views, rel, records = [], [], []
        for i, pose in enumerate(poses):
            kind = kinds[(bi + i) % len(kinds)] if i < len(kinds) else kinds[int(rng.integers(len(kinds)))]
            fov = {"pinhole": rng.uniform(60, 90), "fisheye": rng.uniform(160, 200), "equirect": 360.0}[kind]
            pose = poses[i]
            v = box_room_view(room, pose, kind, h, w, fov, labels=bool(labels))
            m = ref_inv @ pose
            rel.append((m[:3, :3], m[:3, 3]))
            rays = v["rays"].astype(np.float32)
            views.append({
                "img": ((v["rgb"].astype(np.float32) - IMAGENET_MEAN) / IMAGENET_STD).transpose(2, 0, 1),
                "aspect": float(v["aspect"]), "is_pano": kind == "equirect", "rays": rays,
                "depth": v["depth"].astype(np.float32), "mask": v["mask"],
                "weights": solid_angle_weights(rays, v["mask"]), **view_pose(*rel[-1]),
                **{n: (v[n].transpose(2, 0, 1) if n == "albedo" else v[n]) for n in labels}})
            records.append({"model": kind, "fov_deg": float(fov)})
        tuples.append(views)
        scales.append(tuple_scale(views, rel))
        metas.append({"scene": "boxroom", "poses": list(range(k)), "mode": "synthetic", "views": records, "index": bi})
    return Batch.from_views(tuples, metas, scales)


def _inside_box(room: BoxRoom, p: np.ndarray, margin: float = 0.1) -> bool:
    return any(np.all(p > lo - margin) and np.all(p < hi + margin) for lo, hi in room.boxes)


class SyntheticStream:
    """Deterministic, resumable, rank-aware stream of box-room batches.

    Batch ``n`` of rank ``r`` is a pure function of (seed, n * world_size + r); with ``pool > 0`` the
    stream cycles over the first ``pool`` batches. ``K`` is drawn per batch in ``[k_min, k_max]``, the
    bucket from ``buckets``; a batch holds ``floor(image_budget / K)`` tuples (at least one);
    ``labels`` and ``objects`` as :func:`box_room_batch` (with neither, the batches and the
    fingerprint are those of a stream without labels).
    """

    def __init__(self, seed: int = 0, image_budget: int = 6, k_min: int = 2, k_max: int = 3,
                 buckets=((28, 56),), pool: int = 0, rank: int = 0, world_size: int = 1,
                 labels: tuple[str, ...] = (), objects: int = 0):
        from lenscope.train.engine.resample.labels import check_labels

        self.seed, self.image_budget, self.k_min, self.k_max = seed, image_budget, k_min, k_max
        self.buckets = [tuple(int(s) for s in b) for b in buckets]
        self.pool, self.rank, self.world_size = pool, rank, world_size
        self.labels, self.objects = check_labels(labels), int(objects)
        self.index = 0
        extra = {"labels": list(self.labels), "objects": self.objects} if self.labels or self.objects else {}
        desc = json.dumps({"kind": "boxroom/2", "seed": seed, "image_budget": image_budget, "k": [k_min, k_max],
                           "buckets": self.buckets, "pool": pool, **extra}, sort_keys=True)
        self.fingerprint = hashlib.sha256(desc.encode()).hexdigest()
        self._cache: dict[int, dict] = {}

    def batch(self, n: int) -> Batch:
        n = n % self.pool if self.pool else n
        if n in self._cache:
            return self._cache[n]
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, n * self.world_size + self.rank]))
        k = int(rng.integers(self.k_min, self.k_max + 1))
        bucket = self.buckets[int(rng.integers(len(self.buckets)))]
        out = box_room_batch(rng, max(1, self.image_budget // k), k, bucket, labels=self.labels, objects=self.objects)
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


_READER_STREAM = 0x626F78  #: the reader's own sub-stream of its seed ("box")


class BoxRoomReader:
    """One analytic box room as a scene source with the shard reader's API (``scenes``, ``metadata``,
    ``covisibility``, ``read``, ``views``, ``view_covisibility``, ``read_views``,
    ``label_modalities``): exact ray-cast panoramas at every level, direct pinhole and fisheye
    renders of each pose and the label contract's labels (world-frame normals facing the camera,
    NYU-40 classes, instance ids, linear albedo), for the tuple engine's tests and benchmarks.

    Poses stand near the room's centre (0.6 m around it, outside the boxes) at random yaws; scene-
    linear RGB is the albedo times a shading of the face's orientation (floor and ceiling 1, walls
    and box sides 0.7). Levels 0, 1, 2 are ``width``, ``width / 4`` and ``width / 8`` wide.
    """

    LEVEL_FACTORS = {0: 1, 1: 4, 2: 8}
    SCENE = "boxroom"

    def __init__(self, seed: int = 0, n_poses: int = 4, width: int = 512, objects: int = 2, views: bool = True,
                 labels: tuple[str, ...] = ("normal", "semantic", "instance", "albedo")):
        from lenscope.camera_models import Pinhole

        rng = np.random.default_rng(np.random.SeedSequence([int(seed), _READER_STREAM]))
        self.room = BoxRoom.random(rng, objects=objects)
        self.name = f"boxroom-{seed}"
        self.width = int(width)
        self._labels = tuple(labels)
        poses = []
        while len(poses) < n_poses:
            p = np.array([*rng.uniform(-0.6, 0.6, 2), rng.uniform(-0.3, 0.3)])
            if _inside_box(self.room, p, margin=0.3):
                continue
            c2w = np.eye(4)
            c2w[:3, :3] = axis_angle(_AXES[2], rng.uniform(-math.pi, math.pi)) @ _R_BASE
            c2w[:3, 3] = p
            poses.append(c2w)
        self._poses = poses
        self._views: list[dict] = []
        if views:
            for k, c2w in enumerate(poses):
                yaw = axis_angle(_AXES[2], rng.uniform(-0.5, 0.5))
                pin = Pinhole.from_fov(120.0, 320, 240)
                fish = Fisheye624(width=192, height=192, fx=192 / math.pi, fy=192 / math.pi, cx=95.5, cy=95.5,
                                  max_fov_deg=180.0)
                for name, kind, cam in (("pinhole_0", "pinhole", pin), ("fisheye_0", "fisheye", fish)):
                    v2w = np.eye(4)
                    v2w[:3, :3] = yaw @ c2w[:3, :3]
                    v2w[:3, 3] = c2w[:3, 3]
                    self._views.append({"index": len(self._views), "pose": k, "name": name, "kind": kind,
                                        "camera": cam.to_dict(), "c2w": v2w.tolist(), "width": cam.width,
                                        "height": cam.height, "rays_analytic": True, "rays_max_abs_error": 0.0})
        self._memo: dict[tuple, dict] = {}

    # ------------------------------------------------------------------ the reader's API
    def scenes(self) -> list[str]:
        return [self.SCENE]

    def metadata(self, scene: str) -> dict:
        """Poses (``c2w`` camera-to-world, world frame, metres), panorama size and direct views."""
        return {"poses": [{"c2w": p.tolist()} for p in self._poses], "width": self.width,
                "height": self.width // 2, "views": [dict(v) for v in self._views], "generation": 1}

    def covisibility(self, scene: str) -> np.ndarray:
        """(P, P) float32: every pose sees most of every other's room (0.8 off the diagonal)."""
        n = len(self._poses)
        return np.where(np.eye(n, dtype=bool), 1.0, 0.8).astype(np.float32)

    def views(self, scene: str) -> list[dict]:
        return [dict(v) for v in self._views]

    def view_covisibility(self, scene: str) -> np.ndarray:
        n = len(self._views)
        return np.where(np.eye(n, dtype=bool), 1.0, 0.7).astype(np.float32)

    def label_modalities(self, scene: str) -> tuple[str, ...]:
        return self._labels

    def _render(self, key: tuple, c2w: np.ndarray, camera) -> dict:
        if key not in self._memo:
            rays, valid = camera.ray_grid()
            rays = np.where(np.asarray(valid)[..., None], np.asarray(rays, dtype=np.float64), 0.0)
            lab = box_room_labels(self.room, c2w, np.where(valid[..., None], rays, [0.0, 0.0, 1.0]))
            shade = np.where(np.abs(lab["normal"][..., 2]) > 0.5, 1.0, 0.7)
            v3 = valid[..., None]
            out = {"rgb": np.where(v3, lab["albedo"] * shade[..., None], 0.0).astype(np.float32),
                   "depth": np.where(valid, lab["depth"], 0.0).astype(np.float32), "mask": np.asarray(valid, bool),
                   "rays": rays.astype(np.float32),
                   "normal": np.where(v3, lab["normal"], 0.0).astype(np.float32),
                   "semantic": np.where(valid, lab["semantic"], 0).astype(np.uint16),
                   "instance": np.where(valid, lab["instance"], 0).astype(np.uint16),
                   "albedo": np.where(v3, lab["albedo"], 0.0).astype(np.float32)}
            self._memo[key] = out
        return self._memo[key]

    def _check(self, modalities) -> None:
        known = ("rgb", "depth", "mask", "rays", *self._labels)
        bad = [m for m in modalities if m not in known]
        if bad:
            raise ValueError(f"modalities: unknown {bad}, expected a subset of {known}")

    def read(self, scene: str, poses, modalities=("rgb", "depth", "mask"), level: int = 0) -> dict[str, np.ndarray]:
        """Stacked arrays of ``poses`` at ``level`` as ``ShardReader.read`` gives them (labels too)."""
        from lenscope.camera_models import Equirectangular

        self._check(modalities)
        w = self.width // self.LEVEL_FACTORS[level]
        cam = Equirectangular(width=w, height=w // 2)
        arr = [self._render(("pano", int(p), level), self._poses[int(p)], cam) for p in poses]
        return {m: np.stack([a[m] for a in arr]) for m in modalities}

    def read_views(self, scene: str, indices, modalities=("rgb", "depth", "mask")) -> dict[str, list[np.ndarray]]:
        """Arrays of the direct views ``indices`` as ``ShardReader.read_views`` gives them (labels too)."""
        from lenscope.camera_models import camera_from_dict

        self._check(modalities)
        arr = []
        for i in indices:
            v = self._views[int(i)]
            arr.append(self._render(("view", int(i)), np.asarray(v["c2w"]), camera_from_dict(v["camera"])))
        return {m: [a[m].copy() for a in arr] for m in modalities}
