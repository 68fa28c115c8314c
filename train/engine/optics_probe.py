"""The optics probe: how much a view's sharpness tells about its field of view, in bits.

A network could read the FoV off the sharpness of a view resampled from a panorama (a narrow view
magnifies the source, so it is blurrier). The optics layer's modulation-transfer randomisation is
meant to break that shortcut; the paper reports the mutual information between FoV and sharpness
falling from 0.557 to 0.251 bits. :func:`probe` measures it on Lenscope's own stream: the same
tuples drawn with the optics layer off and on, sharpness measured on the views as fed (bucket-sized
display sRGB), MI estimated between sharpness and the logged FoV parameter.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from lenscope.train.engine.tuples import IMAGENET_MEAN, IMAGENET_STD, TupleConfig, make_tuple


def sharpness(img: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Contrast-free sharpness of a display image (H, W, 3) in [0, 1]: the variance of the Laplacian
    of its grey image over the valid interior pixels, over the grey variance there (0 for a flat
    image)."""
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"img must be (H, W, 3), got {img.shape}")
    grey = np.ascontiguousarray(img, dtype=np.float32) @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    lap = cv2.Laplacian(grey, cv2.CV_32F, ksize=1)
    valid = np.ones(grey.shape, bool) if mask is None else mask.astype(bool)
    # a pixel counts when its 3 x 3 neighbourhood is valid: no Laplacian across the image circle's rim
    valid = cv2.erode(valid.astype(np.uint8), np.ones((3, 3), np.uint8), borderValue=0).astype(bool)
    if valid.sum() < 16:
        return 0.0
    var = float(grey[valid].var())
    return float(lap[valid].var() / var) if var > 1e-12 else 0.0


def equal_frequency_bins(x: np.ndarray, bins: int) -> np.ndarray:
    """Bin index (N,) of each value: ``bins`` bins with (nearly) equal counts, ties kept together."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or len(x) == 0:
        raise ValueError(f"x must be a non-empty vector, got shape {x.shape}")
    edges = np.quantile(x, np.linspace(0, 1, bins + 1)[1:-1])
    return np.searchsorted(edges, x, side="right")


def mutual_information_bits(x: np.ndarray, y: np.ndarray, bins: int = 8) -> float:
    """Mutual information (bits) of two samples (N,), each cut into ``bins`` equal-frequency bins:
    the plug-in estimate less the Miller-Madow bias ``(B_xy - B_x - B_y + 1) / (2 N ln 2)`` (B: the
    numbers of occupied cells), which is of the order of the whole signal at a few hundred views."""
    x, y = np.asarray(x), np.asarray(y)
    if x.shape != y.shape:
        raise ValueError(f"x and y must have the same shape, got {x.shape} and {y.shape}")
    bx, by = equal_frequency_bins(x, bins), equal_frequency_bins(y, bins)
    joint = np.zeros((bins, bins))
    np.add.at(joint, (bx, by), 1.0)
    p = joint / joint.sum()
    px, py = p.sum(1, keepdims=True), p.sum(0, keepdims=True)
    nz = p > 0
    plug_in = float((p[nz] * np.log2(p[nz] / (px @ py)[nz])).sum())
    bias = (nz.sum() - (px > 0).sum() - (py > 0).sum() + 1) / (2.0 * len(x) * np.log(2.0))
    return plug_in - float(bias)


@dataclass(frozen=True)
class ProbeResult:
    """The probe's numbers."""

    views: int  #: views measured (per setting: not fallback, not full panoramas)
    mi_off_bits: float  #: MI(FoV; sharpness) with the optics layer off
    mi_on_bits: float  #: the same with it on
    bins: int  #: equal-frequency bins per variable

    def to_dict(self) -> dict:
        return {"views": self.views, "mi_off_bits": self.mi_off_bits, "mi_on_bits": self.mi_on_bits,
                "bins": self.bins}


def _views(data, n_tuples: int, seed: int, config: TupleConfig, k: int, bucket) -> tuple[list, list]:
    from lenscope.train.engine.rng import counter_rng

    fovs, sharp = [], []
    for t in range(n_tuples):
        ri, scene = data.scenes[t % len(data.scenes)]
        rng = counter_rng(data.fingerprint, seed, 0, "optics-probe", t)
        views, rec = make_tuple(data.readers[ri], scene, rng, config, K=k, bucket=bucket)
        for v, vr in zip(views, rec["views"]):
            if rec["fallback"] or vr["model"] == "equirectangular":
                continue
            img = np.clip(v["img"].transpose(1, 2, 0) * IMAGENET_STD + IMAGENET_MEAN, 0, 1)
            fovs.append(vr["fov_deg"])
            sharp.append(sharpness(img, v["mask"]))
    return fovs, sharp


def probe(data, n_tuples: int = 200, seed: int = 0, config: TupleConfig = TupleConfig(), k: int = 2,
          bucket: tuple[int, int] | None = None, bins: int = 8) -> ProbeResult:
    """MI between FoV and sharpness over ``n_tuples`` tuples of ``data`` (a
    :class:`lenscope.shards.dataset.ResolvedData`), drawn twice with the same generators: optics off,
    then on. ``bucket`` (h, w) is the as-fed size (default: each view's native size)."""
    if n_tuples < 1:
        raise ValueError(f"n_tuples must be >= 1, got {n_tuples}")
    off = replace(config, optics=replace(config.optics, enabled=False))
    on = replace(config, optics=replace(config.optics, enabled=True))
    f0, s0 = _views(data, n_tuples, seed, off, k, bucket)
    f1, s1 = _views(data, n_tuples, seed, on, k, bucket)
    n = min(len(f0), len(f1))
    if n < 2 * bins:
        raise ValueError(f"only {n} augmented views: draw more tuples (at least {2 * bins} views)")
    return ProbeResult(views=n, mi_off_bits=mutual_information_bits(f0, s0, bins),
                       mi_on_bits=mutual_information_bits(f1, s1, bins), bins=bins)
