"""Per-pixel labels through the resampler: normals, semantic and instance ids, albedo.

The labels of a panorama (or of a direct render) follow the view's pixels through the very maps
its RGB and depth take (docs/tuples.md, "Labels"):

- ``normal`` (H, W, 3) float32, ``semantic`` and ``instance`` (H, W) uint16 are NEAREST: each view
  pixel takes the source pixel nearest the exact source point of its centre ray, the pixel its depth
  comes from (never blended). Normals stay in the WORLD frame here; :func:`normals_to_camera` turns
  them into a view's OpenCV camera frame.
- ``albedo`` (H, W, 3) float32 scene-linear is filtered like RGB (bilinear on the 2x grid, 2x2 box
  mean) and takes no optics layer.

Pixels outside the camera's valid area read 0 in every label (a miss's labels are 0 too).
"""

from __future__ import annotations

import cv2
import numpy as np

#: every label modality, in the Batch's field order
LABELS = ("normal", "semantic", "instance", "albedo")
#: the labels looked up at the nearest source pixel
NEAREST = ("normal", "semantic", "instance")
_DTYPES = {"normal": np.float32, "semantic": np.uint16, "instance": np.uint16, "albedo": np.float32}


def check_labels(names) -> tuple[str, ...]:
    """``names`` as a tuple in :data:`LABELS` order (ValueError naming an unknown label)."""
    names = tuple(names)
    bad = [n for n in names if n not in LABELS]
    if bad:
        raise ValueError(f"labels: unknown label {bad[0]!r} (known: {', '.join(LABELS)})")
    return tuple(n for n in LABELS if n in names)


def label_array(name: str, x: np.ndarray) -> np.ndarray:
    """``x`` as the label's dtype, C-contiguous: normals/albedo (H, W, 3) float32, ids (H, W) uint16."""
    x = np.ascontiguousarray(x, dtype=_DTYPES[name])
    want = 3 if name in ("normal", "albedo") else 2
    if x.ndim != want or (want == 3 and x.shape[2] != 3):
        raise ValueError(f"{name}: expected {'(H, W, 3)' if want == 3 else '(H, W)'}, got {x.shape}")
    return x


def take_nearest(padded: np.ndarray, index: np.ndarray) -> np.ndarray:
    """The values of ``padded`` (hp, wp[, C]) at the row-major pixel indices ``index`` (h, w) int64
    (``fused.fused_view``'s ``index``; -1 reads 0): (h, w[, C])."""
    flat = padded.reshape(padded.shape[0] * padded.shape[1], *padded.shape[2:])
    out = np.take(flat, index, axis=0, mode="clip")
    outside = index < 0
    if outside.any():
        out[outside] = 0
    return out


def remap_nearest(img: np.ndarray, map_xy: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``img`` (H, W[, C]) at the nearest pixel of the float32 map ``map_xy`` (h, w, 2) (cv2.remap's
    INTER_NEAREST, the depth lookup's), 0 where ``valid`` (h, w) is False."""
    out = cv2.remap(img, map_xy, None, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    if not valid.all():
        out[~valid] = 0
    return out


def normals_to_camera(normal: np.ndarray, R_c2w: np.ndarray) -> np.ndarray:
    """World-frame normals (h, w, 3) -> the OpenCV camera frame of a view with camera-to-world
    rotation ``R_c2w`` (3, 3): ``R^T n`` per pixel, float32 (zero normals stay zero)."""
    Rt = np.asarray(R_c2w, dtype=np.float32).T
    n = np.asarray(normal, dtype=np.float32)
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    out = np.empty(n.shape, dtype=np.float32)
    for i in range(3):
        out[..., i] = Rt[i, 0] * x + Rt[i, 1] * y + Rt[i, 2] * z
    return out
