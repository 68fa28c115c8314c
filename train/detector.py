"""Full-panorama detector (paper, Appendix C).

On a copy resized to 128 rows (width in proportion):

* ``rho_seam = MAE(I[:, W-1], I[:, 0]) / P90{MAE(I[:, k], I[:, k+1])}``: the wrap-around seam
  against the interior column-to-column differences (MAE = mean absolute colour difference over
  rows and channels);
* ``rho_pole = (sigma_top + sigma_bottom) / 2 / sigma_middle``: mean horizontal colour standard
  deviation (std along a row, mean over channels and rows) of the top and bottom H/16 rows against the
  middle H/8 rows;
* the guard ``eta``: the fraction of rows in the central half whose 1%-wide left and right edge strips
  both hold mostly (more than half) non-black pixels (a pixel is black when all channels are below
  ``black_level``); it rejects circular fisheyes with black corners.

``is_pano = eta >= 0.5 and rho_seam < 3 and rho_pole < 0.55``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

ROWS = 128
SEAM_MAX = 3.0
POLE_MAX = 0.55
ETA_MIN = 0.5


@dataclass(frozen=True)
class PanoDetection:
    """The detector's cues and flag for one image."""

    is_pano: bool
    rho_seam: float
    rho_pole: float
    eta: float


def _to_float(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img)
    if img.ndim == 2:
        img = img[..., None]
    if img.ndim != 3 or img.shape[-1] not in (1, 3, 4):
        raise ValueError(f"image must be (H, W), (H, W, 3) or (H, W, 4), got {img.shape}")
    img = img[..., :3]
    if np.issubdtype(img.dtype, np.integer):
        return img.astype(np.float32) / float(np.iinfo(img.dtype).max)
    return img.astype(np.float32)


def resize_rows(img: np.ndarray, rows: int = ROWS) -> np.ndarray:
    """Resize to ``rows`` rows, width in proportion (area averaging when shrinking)."""
    h, w = img.shape[:2]
    width = max(int(round(w * rows / h)), 2)
    interp = cv2.INTER_AREA if rows < h else cv2.INTER_LINEAR
    out = cv2.resize(img, (width, rows), interpolation=interp)
    return out[..., None] if out.ndim == 2 else out


def seam_ratio(img: np.ndarray, eps: float = 1e-6) -> float:
    """rho_seam of a float (H, W, C) image."""
    adjacent = np.abs(np.diff(img, axis=1)).mean(axis=(0, 2))
    seam = np.abs(img[:, -1] - img[:, 0]).mean()
    return float(seam / max(np.percentile(adjacent, 90), eps))


def pole_ratio(img: np.ndarray, eps: float = 1e-6) -> float:
    """rho_pole of a float (H, W, C) image."""
    h = img.shape[0]
    band = max(h // 16, 1)
    mid = max(h // 8, 1)
    sigma = img.std(axis=1).mean(axis=-1)  # (H,) horizontal std per row, mean over channels
    top, bottom = sigma[:band].mean(), sigma[h - band:].mean()
    start = (h - mid) // 2
    middle = sigma[start: start + mid].mean()
    return float(0.5 * (top + bottom) / max(middle, eps))


def edge_guard(img: np.ndarray, strip_fraction: float = 0.01, black_level: float = 0.04) -> float:
    """eta of a float (H, W, C) image."""
    h, w = img.shape[:2]
    sw = max(int(round(strip_fraction * w)), 1)
    rows = img[h // 4: h - h // 4]
    lit = rows.max(axis=-1) > black_level  # (rows, W)
    left = lit[:, :sw].mean(axis=1) > 0.5
    right = lit[:, w - sw:].mean(axis=1) > 0.5
    return float((left & right).mean())


def detect_panorama(img: np.ndarray) -> PanoDetection:
    """Appendix C on one image (H, W[, C]); uint8/uint16 or float display colours."""
    small = resize_rows(_to_float(img))
    rs, rp, eta = seam_ratio(small), pole_ratio(small), edge_guard(small)
    return PanoDetection(is_pano=bool(eta >= ETA_MIN and rs < SEAM_MAX and rp < POLE_MAX),
                         rho_seam=rs, rho_pole=rp, eta=eta)
