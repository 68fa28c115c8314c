"""The padded panorama of the resampler and the direction -> panorama-pixel mapping (docs/conventions.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * np.pi


@dataclass
class Panorama:
    """An equirectangular render prepared for lookups (padded by one pixel on every side).

    ``rgb`` (H+2, W+2, 3) float32 scene-linear, ``depth`` (H+2, W+2) float32 radial metres with 0
    where invalid (the mask is ``depth > 0``); ``width``, ``height`` are the unpadded size. Labels
    (:mod:`.labels`): ``nearest`` names the packed nearest labels in ``packed`` (H+2, W+2, 4) uint32
    (normals world frame), ``albedo`` (H+2, W+2, 3) float32 scene-linear.
    """

    rgb: np.ndarray | None
    depth: np.ndarray | None
    width: int
    height: int
    nearest: tuple = ()
    packed: np.ndarray | None = None
    albedo: np.ndarray | None = None

    @property
    def labels(self) -> tuple[str, ...]:
        """The labels this panorama carries, in :data:`.labels.LABELS` order."""
        return self.nearest + (("albedo",) if self.albedo is not None else ())


def _pad_equirect(x: np.ndarray) -> np.ndarray:
    H, W = x.shape[:2]
    half = W // 2
    top = np.roll(x[:1], half, axis=1)
    bot = np.roll(x[-1:], half, axis=1)
    x = np.concatenate([top, x, bot], axis=0)
    return np.ascontiguousarray(np.concatenate([x[:, -1:], x, x[:, :1]], axis=1))


def prepare_panorama(rgb: np.ndarray | None = None, depth: np.ndarray | None = None,
                     mask: np.ndarray | None = None, labels: dict | None = None) -> Panorama:
    """Pad one panorama's RGB (H, W, 3) and depth (H, W) (zeroed where ``mask`` is False) and its
    ``labels`` by name (:mod:`.labels`; the arrays of the contract, each the panorama's size)."""
    from lenscope.train.engine.resample.labels import NEAREST, check_labels, label_array, pack_nearest

    ref = rgb if rgb is not None else depth
    if ref is None:
        raise ValueError("prepare_panorama needs rgb or depth")
    H, W = ref.shape[:2]
    if W != 2 * H:
        raise ValueError(f"an equirectangular panorama has W = 2H, got {W}x{H}")
    prgb = _pad_equirect(np.asarray(rgb, dtype=np.float32)) if rgb is not None else None
    pdep = None
    if depth is not None:
        d = np.asarray(depth, dtype=np.float32)
        if mask is not None:
            d = np.where(mask, d, np.float32(0.0))
        d = np.where(np.isfinite(d) & (d > 0), d, np.float32(0.0)).astype(np.float32)
        pdep = _pad_equirect(d)
    lab = {}
    for name in check_labels(labels or {}):
        lab[name] = label_array(name, labels[name])
        if lab[name].shape[:2] != (H, W):
            raise ValueError(f"{name}: expected the panorama's {H}x{W}, got {lab[name].shape}")
    packed = pack_nearest(lab)
    return Panorama(prgb, pdep, W, H, nearest=tuple(n for n in NEAREST if n in lab),
                    packed=_pad_equirect(packed) if packed is not None else None,
                    albedo=_pad_equirect(lab["albedo"]) if "albedo" in lab else None)


def rotate_rows(v: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``v @ R.T`` for (..., 3) rows, written out per component: no BLAS call, so no BLAS threads
    (OpenBLAS spreads even (N, 3) x (3, 3) products over every core) and the same bytes whatever
    the thread count."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([R[0, 0] * x + R[0, 1] * y + R[0, 2] * z,
                     R[1, 0] * x + R[1, 1] * y + R[1, 2] * z,
                     R[2, 0] * x + R[2, 1] * y + R[2, 2] * z], -1)


def rays_to_equirect(rays: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit rays (..., 3) in the panorama frame -> equirect pixel coordinates (u_e, v_e), float64."""
    x, y, z = rays[..., 0], rays[..., 1], rays[..., 2]
    lon = np.arctan2(x, z)
    lat = np.arcsin(np.clip(-y, -1.0, 1.0))
    return width * (lon / TWO_PI + 0.5) - 0.5, height * (0.5 - lat / np.pi) - 0.5
