"""The ten tensor shapes (buckets) of the network input and the anisotropic resize into them.

All views of a batch are resized, without cropping, to one bucket ``(h, w)`` whose sides are
multiples of 14 (the ViT patch size); the width-to-height ratios span 0.49 to 3.08 (paper,
Section 3.3). At the default long side of 518 px:

| # | w x h | w/h |
|---|---|---|
| 0 | 252 x 518 | 0.486 |
| 1 | 294 x 518 | 0.568 |
| 2 | 392 x 518 | 0.757 |
| 3 | 518 x 518 | 1.000 |
| 4 | 518 x 392 | 1.321 |
| 5 | 518 x 336 | 1.542 |
| 6 | 518 x 294 | 1.762 |
| 7 | 518 x 252 | 2.056 |
| 8 | 518 x 210 | 2.467 |
| 9 | 518 x 168 | 3.083 |

Other long sides scale every side and round it to a multiple of 14 (at least 14), so small test
buckets keep the order of the ratios but not their exact values.

The resize maps bucket pixel ``(u, v)`` to native pixel ``((u + 0.5) W / w - 0.5, (v + 0.5) H / h
- 0.5)`` (pixel centres at integers, docs/conventions.md). RGB is filtered (area when shrinking,
bilinear otherwise); rays are interpolated bilinearly through the same map and renormalised;
depth and mask take the nearest native pixel, so no depth is blended across an edge. Labels
(:func:`resize_labels`): normals and ids by the nearest native pixel too, albedo like RGB.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from lenscope.train.engine import _kernels, bucket_kernels

#: (w, h) of the ten buckets at long side 518 (multiples of 14).
BUCKETS_518: tuple[tuple[int, int], ...] = (
    (252, 518), (294, 518), (392, 518), (518, 518), (518, 392),
    (518, 336), (518, 294), (518, 252), (518, 210), (518, 168),
)


def buckets(long_side: int = 518) -> list[tuple[int, int]]:
    """The ten buckets as (h, w) at ``long_side`` (a multiple of 14)."""
    if long_side % 14 or long_side < 14:
        raise ValueError(f"long_side must be a positive multiple of 14, got {long_side}")
    f = long_side / 518.0
    out = []
    for w, h in BUCKETS_518:
        out.append((max(14, 14 * round(h * f / 14)), max(14, 14 * round(w * f / 14))))
    return out


def closest_bucket(aspect: float, long_side: int = 518) -> tuple[int, int]:
    """The bucket (h, w) whose ratio w/h is closest to ``aspect`` in log space (inference)."""
    bs = buckets(long_side)
    return min(bs, key=lambda hw: abs(np.log(hw[1] / hw[0]) - np.log(aspect)))


@lru_cache(maxsize=64)
def _maps(h: int, w: int, H: int, W: int) -> tuple[np.ndarray, np.ndarray]:
    u = (np.arange(w, dtype=np.float32) + 0.5) * (W / w) - 0.5
    v = (np.arange(h, dtype=np.float32) + 0.5) * (H / h) - 0.5
    mu, mv = np.meshgrid(u, v)
    mu.setflags(write=False)
    mv.setflags(write=False)
    return mu, mv


@lru_cache(maxsize=64)
def _nearest_index(h: int, w: int, H: int, W: int) -> tuple[np.ndarray, np.ndarray]:
    mu, mv = _maps(h, w, H, W)
    iu = np.clip(np.rint(mu[0]).astype(np.int64), 0, W - 1)
    iv = np.clip(np.rint(mv[:, 0]).astype(np.int64), 0, H - 1)
    iu.setflags(write=False)
    iv.setflags(write=False)
    return iv, iu


@lru_cache(maxsize=64)
def _fixed_index(h: int, w: int, H: int, W: int) -> tuple[np.ndarray, np.ndarray]:
    """The bucket map's columns and rows in cv2.remap's 1/32 px fixed point (the float32 map times
    32, rounded to even)."""
    mu, mv = _maps(h, w, H, W)
    ix, iy = np.rint(mu[0] * np.float32(32.0)).astype(np.int64), np.rint(mv[:, 0] * np.float32(32.0)).astype(np.int64)
    ix.setflags(write=False)
    iy.setflags(write=False)
    return ix, iy


def resize_rgb(rgb: np.ndarray, h: int, w: int) -> np.ndarray:
    """RGB (H, W, 3) float32 -> (h, w, 3): area filter where a side shrinks, bilinear otherwise."""
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"rgb must be (H, W, 3), got {rgb.shape}")
    H, W = rgb.shape[:2]
    if (H, W) == (h, w):
        return rgb.copy()
    interp = cv2.INTER_AREA if (h <= H and w <= W) else cv2.INTER_LINEAR
    return cv2.resize(rgb, (w, h), interpolation=interp)


def resize_rays(rays: np.ndarray, h: int, w: int) -> np.ndarray:
    """Unit rays (H, W, 3) -> (h, w, 3): bilinear through the bucket map, then renormalised."""
    H, W = rays.shape[:2]
    mu, mv = _maps(h, w, H, W)
    out = cv2.remap(np.asarray(rays, dtype=np.float32), mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    if _kernels.AVAILABLE and out.flags.c_contiguous:  # the same arithmetic in one pass (bit-identical)
        return bucket_kernels.divide_rows(out)
    n = np.einsum("...i,...i->...", out, out)  # float32 squared norms in one pass
    np.sqrt(n, out=n)
    np.maximum(n, np.float32(1e-12), out=n)
    out /= n[..., None]
    return out


def resize_nearest(x: np.ndarray, h: int, w: int) -> np.ndarray:
    """Depth, mask or any (H, W, ...) array -> (h, w, ...) by the nearest native pixel."""
    iv, iu = _nearest_index(h, w, x.shape[0], x.shape[1])
    return x[iv][:, iu]


def resize_view(view: dict, h: int, w: int) -> dict:
    """Resize the arrays ``rgb``, ``rays``, ``depth``, ``mask`` and, when present, ``valid`` of a
    native view into bucket (h, w) (depth 0 outside the mask)."""
    out = dict(view)
    out["rgb"] = resize_rgb(view["rgb"], h, w)
    H, W = view["mask"].shape
    valid = view.get("valid")
    if _kernels.AVAILABLE and view["rays"].dtype == np.float32 and view["depth"].dtype == np.float32:
        # rays, depth, mask and validity in one pass, bit-identical to the calls below
        ix, iy = _fixed_index(h, w, H, W)
        iv, iu = _nearest_index(h, w, H, W)
        mask = np.ascontiguousarray(view["mask"], dtype=bool)
        rays, depth, mask, v = bucket_kernels.bucket_geometry(
            np.ascontiguousarray(view["rays"]), np.ascontiguousarray(view["depth"]), mask,
            mask if valid is None else np.ascontiguousarray(valid, dtype=bool), ix, iy, iu, iv)
        out.update(rays=rays, depth=depth, mask=mask)
        if valid is not None:
            out["valid"] = v
        return out
    out["rays"] = resize_rays(view["rays"], h, w)
    out["depth"] = resize_nearest(view["depth"], h, w)
    out["mask"] = resize_nearest(view["mask"], h, w)
    out["depth"] = np.where(out["mask"], out["depth"], 0.0).astype(np.float32)
    if valid is not None:
        out["valid"] = resize_nearest(valid, h, w)
    return out


def resize_labels(labels: dict[str, np.ndarray], h: int, w: int) -> dict[str, np.ndarray]:
    """Per-pixel labels (``normal`` (H, W, 3), ``semantic``/``instance`` (H, W), ``albedo`` (H, W, 3),
    or the nearest ones ``packed`` (H, W, 4) uint32) -> (h, w, ...): albedo filtered like RGB
    (:func:`resize_rgb`), the others by the nearest native pixel (never blended: an id or a normal
    of one surface only)."""
    out = {}
    for name, x in labels.items():
        if x.shape[:2] == (h, w):
            out[name] = x
        elif name == "albedo":
            out[name] = resize_rgb(x, h, w)
        elif name == "packed":  # (H, W, 4) uint32: one 16-byte element a pixel
            flat = np.ascontiguousarray(x).view(np.complex128).reshape(-1)
            out[name] = np.take(flat, _flat_index(h, w, *x.shape[:2])).view(np.uint32).reshape(h, w, 4)
        else:
            out[name] = np.ascontiguousarray(resize_nearest(x, h, w))
    return out


@lru_cache(maxsize=64)
def _flat_index(h: int, w: int, H: int, W: int) -> np.ndarray:
    iv, iu = _nearest_index(h, w, H, W)
    out = (iv[:, None] * W + iu[None, :]).astype(np.int64)
    out.setflags(write=False)
    return out
