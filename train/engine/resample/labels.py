"""Per-pixel labels through the resampler: normals, semantic and instance ids, albedo.

The labels of a panorama (or of a direct render) follow the view's pixels through the very maps
its RGB and depth take (docs/tuples.md, "Labels"):

- ``normal`` (H, W, 3) float32, ``semantic`` and ``instance`` (H, W) uint16 are NEAREST: each view
  pixel takes the source pixel nearest the exact source point of its centre ray, the pixel its depth
  comes from (never blended). Normals stay in the WORLD frame here; :func:`normals_to_camera` turns
  them into a view's OpenCV camera frame.
- ``albedo`` (H, W, 3) float32 scene-linear is one bilinear lookup at each pixel's centre (the map the
  depth and the nearest labels take, not RGB's 2x samples) and takes no optics layer.

Pixels outside the camera's valid area read 0 in every label (a miss's labels are 0 too).

Speed: the three nearest labels travel packed, four 32-bit words a pixel (:func:`pack_nearest`:
the normal's float32 bits and ``semantic | instance << 16``), so one gather of 16 bytes, at the
depth's own pixel index, serves all three.
"""

from __future__ import annotations

import numpy as np

from lenscope.train.engine import _kernels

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


def pack_nearest(labels: dict[str, np.ndarray]) -> np.ndarray | None:
    """The nearest labels among ``labels`` (:func:`label_array` forms, one size) packed (H, W, 4)
    uint32: words 0-2 the normal's float32 bits, word 3 ``semantic | instance << 16`` (a missing
    label packs as 0); None when there is none."""
    names = [n for n in NEAREST if n in labels]
    if not names:
        return None
    H, W = labels[names[0]].shape[:2]
    out = np.zeros((H, W, 4), dtype=np.uint32)
    if "normal" in labels:
        out[..., :3] = labels["normal"].view(np.uint32)
    if "semantic" in labels:
        out[..., 3] = labels["semantic"]
    if "instance" in labels:
        out[..., 3] |= labels["instance"].astype(np.uint32) << np.uint32(16)
    return out


def unpack_nearest(values: np.ndarray, names, R_c2w: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Packed values (h, w, 4) uint32 (:func:`pack_nearest`) -> the labels ``names`` (of
    :data:`NEAREST`); with ``R_c2w`` the normals turned from the world frame into that camera's
    frame (:func:`normals_to_camera`), in the same pass where numba is installed."""
    values = np.ascontiguousarray(values, dtype=np.uint32)
    h, w = values.shape[:2]
    if _kernels.AVAILABLE and values.ndim == 3:
        normal = np.empty((h, w, 3), np.float32)
        sem, inst = np.empty((h, w), np.uint16), np.empty((h, w), np.uint16)
        Rt = (np.eye(3) if R_c2w is None else np.asarray(R_c2w, dtype=np.float64)).T.astype(np.float32)
        _unpack_kernel(values, values.view(np.float32), np.ascontiguousarray(Rt), R_c2w is not None,
                       "normal" in names, normal, sem, inst)
        both = {"normal": normal, "semantic": sem, "instance": inst}
        return {n: both[n] for n in NEAREST if n in names}
    out = {}
    if "normal" in names:
        n = np.ascontiguousarray(values[..., :3]).view(np.float32)
        out["normal"] = n if R_c2w is None else normals_to_camera(n, R_c2w)
    if "semantic" in names:
        out["semantic"] = (values[..., 3] & np.uint32(0xFFFF)).astype(np.uint16)
    if "instance" in names:
        out["instance"] = (values[..., 3] >> np.uint32(16)).astype(np.uint16)
    return out


if _kernels.AVAILABLE:
    import numba as _nb

    @_nb.njit(cache=True, nogil=True)
    def _unpack_kernel(pu, pf, Rt, rotate, want_normal, normal, sem, inst):  # pragma: no cover - compiled
        h, w = sem.shape
        for y in range(h):
            for x in range(w):
                word = pu[y, x, 3]
                sem[y, x] = word & 0xFFFF
                inst[y, x] = word >> 16
                if want_normal:
                    a, b, c = pf[y, x, 0], pf[y, x, 1], pf[y, x, 2]
                    if rotate:
                        normal[y, x, 0] = Rt[0, 0] * a + Rt[0, 1] * b + Rt[0, 2] * c
                        normal[y, x, 1] = Rt[1, 0] * a + Rt[1, 1] * b + Rt[1, 2] * c
                        normal[y, x, 2] = Rt[2, 0] * a + Rt[2, 1] * b + Rt[2, 2] * c
                    else:
                        normal[y, x, 0], normal[y, x, 1], normal[y, x, 2] = a, b, c


def nearest_index(map_xy: np.ndarray, valid: np.ndarray, hp: int, wp: int) -> np.ndarray:
    """Row-major pixel indices (h, w) int64 into an (hp, wp) image of the pixels nearest a float32 map
    ``map_xy`` (h, w, 2) (rounded to even, edges clamped, as the fused pass's), -1 where ``valid`` is False."""
    xi = np.clip(np.rint(map_xy[..., 0]).astype(np.int64), 0, wp - 1)
    yi = np.clip(np.rint(map_xy[..., 1]).astype(np.int64), 0, hp - 1)
    return np.where(valid, yi * wp + xi, -1)


def take_packed(packed: np.ndarray, index: np.ndarray) -> np.ndarray:
    """The rows of ``packed`` (hp, wp, 4) uint32 at the row-major pixel indices ``index`` (h, w)
    (-1 reads 0): (h, w, 4) uint32, one 16-byte element a pixel."""
    flat = np.ascontiguousarray(packed, dtype=np.uint32).view(np.complex128).reshape(-1)
    out = np.take(flat, index, mode="clip")
    outside = index < 0
    if outside.any():
        out[outside] = 0
    return out.view(np.uint32).reshape(*index.shape, 4)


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
