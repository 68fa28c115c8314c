"""The files the exports share: display PNGs, masks, depth maps and the frames' covisibility.

Images are display sRGB, 8-bit RGB PNG (``lenscope.colour.to_display_srgb8``, exposure 0: the renders
are exposed at render time); masks 8-bit 0/255 greyscale PNG; depth either one float32 EXR channel
``Y`` (OpenCV and so MapAnything read only R, G, B, A or Y channels) or 16-bit greyscale PNG in
millimetres (nerfstudio). Every write is atomic and byte-deterministic.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from lenscope.atomic import write_bytes
from lenscope.colour import to_display_srgb8
from lenscope.shards.exr import write_exr

MM_PER_M = 1000.0
#: depth range of a 16-bit millimetre PNG (metres); deeper valid pixels are written 0 (invalid)
MAX_MM_DEPTH_M = 65.535
#: a point of one frame is covisible in another where their depths agree within this many metres
#: plus ``COVIS_REL`` of the depth (the two frames see the same surface there)
COVIS_ABS_M = 0.02
COVIS_REL = 0.02
COVIS_POINTS = 1024  #: sample of each frame's valid pixels used for its covisibility row


def _png(arr: np.ndarray) -> bytes:
    """PNG bytes of a uint8 (H, W) / (H, W, 3) or uint16 (H, W) array (mode L, RGB or I;16)."""
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(arr)).save(buf, format="PNG")
    return buf.getvalue()


def write_rgb_png(path: Path, rgb: np.ndarray) -> None:
    """``rgb`` (H, W, 3) scene-linear float -> 8-bit display-sRGB PNG."""
    write_bytes(path, _png(to_display_srgb8(rgb)))


def write_mask_png(path: Path, mask: np.ndarray) -> None:
    """``mask`` (H, W) bool -> 8-bit 0/255 greyscale PNG."""
    write_bytes(path, _png(np.where(mask, 255, 0).astype(np.uint8)))


def write_depth_exr(path: Path, depth: np.ndarray) -> None:
    """``depth`` (H, W) metres -> float32 EXR, one channel ``Y``, ZIP compression."""
    write_exr(path, {"Y": np.ascontiguousarray(depth, dtype=np.float32)}, "zip")


def write_depth_png_mm(path: Path, depth: np.ndarray) -> None:
    """``depth`` (H, W) metres -> 16-bit greyscale PNG of millimetres (rounded; 0 invalid and beyond
    ``MAX_MM_DEPTH_M``)."""
    mm = np.round(np.asarray(depth, np.float64) * MM_PER_M)
    mm = np.where((mm > 0) & (mm <= 65535), mm, 0).astype(np.uint16)
    write_bytes(path, _png(mm))


def write_npy(path: Path, arr: np.ndarray) -> None:
    """``arr`` as a ``.npy`` file (atomic)."""
    buf = io.BytesIO()
    np.save(buf, arr)
    write_bytes(path, buf.getvalue())


def z_depth(depth: np.ndarray, rays: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Planar depth (the camera-frame z, metres) of radial ``depth`` along unit ``rays``, and the mask
    left where it is positive (a ray beyond 90 degrees off axis has none)."""
    z = (depth * rays[..., 2]).astype(np.float32)
    ok = mask & (z > 0)
    return np.where(ok, z, np.float32(0.0)).astype(np.float32), ok


def world_points(rays: np.ndarray, depth: np.ndarray, c2w: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """World points (N, 3) metres of the flat pixel indices ``idx`` of a frame's unit camera ``rays``
    (H, W, 3), radial ``depth`` (H, W) and camera-to-world ``c2w`` (4, 4)."""
    pc = rays.reshape(-1, 3)[idx].astype(np.float64) * depth.reshape(-1)[idx, None].astype(np.float64)
    return pc @ c2w[:3, :3].T + c2w[:3, 3]


@dataclass
class CovisFrame:
    """What the covisibility needs of one frame: its camera model, camera-to-world (4, 4), radial
    depth (H, W) metres, mask (H, W) and a sample of its valid pixels' world points (N, 3)."""

    camera: object
    c2w: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    points: np.ndarray


def covis_frame(frame, rng: np.random.Generator) -> CovisFrame:
    """The :class:`CovisFrame` of an export frame (``COVIS_POINTS`` of its valid pixels, drawn by ``rng``)."""
    valid = np.flatnonzero(frame.mask.reshape(-1))
    if len(valid) > COVIS_POINTS:
        valid = np.sort(rng.choice(valid, COVIS_POINTS, replace=False))
    return CovisFrame(frame.camera, frame.c2w, frame.depth, frame.mask,
                      world_points(frame.rays, frame.depth, frame.c2w, valid))


def covisibility(frames: list[CovisFrame]) -> np.ndarray:
    """(N, N) float32: entry (i, j) the share of frame i's sampled points that frame j sees at a
    consistent depth (its nearest pixel valid, radial depths within ``COVIS_ABS_M + COVIS_REL`` of the
    depth); 1 on the diagonal."""
    n = len(frames)
    cov = np.eye(n, dtype=np.float32)
    for j, g in enumerate(frames):
        R, t = g.c2w[:3, :3], g.c2w[:3, 3]
        h, w = g.depth.shape
        for i in range(n):
            if i == j or len(frames[i].points) == 0:
                continue
            pc = (frames[i].points - t) @ R
            uv, ok = g.camera.project(pc)
            u = np.round(uv[:, 0]).astype(np.int64)
            v = np.round(uv[:, 1]).astype(np.int64)
            ok = np.asarray(ok, bool) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
            u, v = np.clip(u, 0, w - 1), np.clip(v, 0, h - 1)
            dist = np.linalg.norm(pc, axis=-1)
            hit = ok & g.mask[v, u] & (np.abs(g.depth[v, u] - dist) <= COVIS_ABS_M + COVIS_REL * dist)
            cov[i, j] = float(hit.mean())
    return cov
