"""The CPU resampler: numpy + OpenCV lookups of a prepared panorama through any camera model."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from lenscope.train.engine import weights_kernels
from lenscope.train.engine.resample.exact_map import camera_params
from lenscope.train.engine.resample.labels import nearest_index, take_packed, unpack_nearest
from lenscope.train.engine.resample.lattice import REFINE_SAFETY, supersampled_maps, view_maps
from lenscope.train.engine.resample.lattice_pass import lattice_modes
from lenscope.train.engine.resample.panorama import Panorama
from lenscope.train.engine.resample.view_pass import fused_view


def downsample_depth2(depth: np.ndarray, rel_tol: float = 0.05) -> np.ndarray:
    """Valid-aware 2x2 reduction of a depth map (0 = invalid), never blending across an edge.

    A pixel is valid when at least two of its four samples are; its depth is their mean when they
    agree within ``rel_tol``, else their lower median (one of the samples).
    """
    a, b, c, d = (np.where(x > 0, x, np.float32(np.inf)) for x in
                  (depth[0::2, 0::2], depth[0::2, 1::2], depth[1::2, 0::2], depth[1::2, 1::2]))
    lo1, hi1 = np.minimum(a, b), np.maximum(a, b)
    lo2, hi2 = np.minimum(c, d), np.maximum(c, d)
    first = np.minimum(lo1, lo2)
    second = np.minimum(np.maximum(lo1, lo2), np.minimum(hi1, hi2))
    fin = [np.isfinite(x) for x in (a, b, c, d)]
    cnt = fin[0].astype(np.int8) + fin[1] + fin[2] + fin[3]
    total = sum(np.where(f, x, np.float32(0.0)) for f, x in zip(fin, (a, b, c, d)))
    last = np.maximum(np.maximum(np.where(fin[0], a, 0), np.where(fin[1], b, 0)),
                      np.maximum(np.where(fin[2], c, 0), np.where(fin[3], d, 0)))
    agree = last <= first * np.float32(1.0 + rel_tol)
    med = np.where(cnt >= 3, second, first)
    out = np.where(agree, total / np.maximum(cnt, 1).astype(np.float32), med)
    return np.where(cnt >= 2, out, np.float32(0.0)).astype(np.float32)


def resample(pano: Panorama, camera: Any, R: np.ndarray, supersample: int = 1, step: int = 4,
             exact: bool = False, with_rays: bool = False, depth_mode: str = "centre",
             pack_labels: bool = False) -> dict:
    """Render ``camera`` (rotated by ``R`` into the panorama frame) from ``pano``.

    Returns ``{"rgb": (h, w, 3) float32 or None, "depth": (h, w) float32 (0 invalid) or None,
    "mask": (h, w) bool or None, "valid": (h, w) bool (the camera's valid area), "rays": (h, w, 3)
    float32 camera-frame unit rays or None}`` at the camera's resolution. ``supersample`` (1 or 2)
    applies to RGB; depth and mask are looked up at the pixel centres (``depth_mode="centre"``:
    the exact ground truth of each pixel's centre ray, consistent with ``rays``) or rendered at 2x
    and reduced valid-aware (``depth_mode="supersample"``, :func:`downsample_depth2`). ``step``:
    coarse-lattice step in pixels of the camera's own grid (the 2x maps come from the same lattice).

    The panorama's ``labels`` (:mod:`.labels`) come along under their names: ``normal`` (h, w, 3)
    float32 (still world frame), ``semantic``/``instance`` (h, w) uint16 at the pixel the depth
    comes from (the centre ray's nearest; with ``depth_mode="supersample"`` the centre's nearest
    all the same), ``albedo`` (h, w, 3) float32 bilinear at each pixel's centre (the same map). ``pack_labels``
    hands out the three nearest ones still packed, as "packed" (h, w, 4) uint32 (:func:`.labels.pack_nearest`).
    """
    if supersample not in (1, 2):
        raise ValueError(f"supersample must be 1 or 2, got {supersample}")
    if depth_mode not in ("centre", "supersample"):
        raise ValueError(f"depth_mode must be 'centre' or 'supersample', got {depth_mode!r}")
    W, H = pano.width, pano.height
    w, h = int(camera.width), int(camera.height)
    labels = pano.labels
    need2 = supersample == 2 and (pano.rgb is not None or (pano.depth is not None and depth_mode == "supersample"))
    # the centre maps serve nearest-pixel depth/mask lookups unless they also carry the RGB
    tol1 = 0.1 if (supersample == 1 and pano.rgb is not None) else 0.25
    tol2 = 0.1 if pano.rgb is not None else 0.25
    muv2 = valid2 = None
    fusable = not labels or (pano.depth is not None and pano.rgb is not None and depth_mode == "centre")
    if need2 and not exact and fusable:
        out = _fused_resample(pano, camera, R, step, tol1, tol2, with_rays, depth_mode == "supersample")
        if out is not None:
            if not pack_labels and "packed" in out:
                out.update(unpack_nearest(out.pop("packed"), pano.nearest))
            return out
    if need2:
        muv1, valid, rays, muv2, valid2 = supersampled_maps(camera, R, W, H, step=step, tol1_px=tol1, tol2_px=tol2,
                                                            want_rays=with_rays, map_offset=1.0, exact=exact)
    else:
        muv1, valid, rays = view_maps(camera, R, W, H, step=step, tol_px=tol1, exact=exact,
                                      want_rays=with_rays, map_offset=1.0)
    rgb = depth = None
    if pano.rgb is not None:
        rgb = _lookup_rgb(pano.rgb, muv1, muv2, valid, valid2, (w, h))
    out = {}
    if pano.packed is not None:
        idx = nearest_index(muv1, valid, pano.packed.shape[0], pano.packed.shape[1])
        packed = take_packed(pano.packed, idx)
        out.update({"packed": packed} if pack_labels else unpack_nearest(packed, pano.nearest))
    if pano.albedo is not None:
        out["albedo"] = _lookup_rgb(pano.albedo, muv1, None, valid, None, (w, h))
    if pano.depth is not None:
        if supersample == 2 and depth_mode == "supersample":
            big = cv2.remap(pano.depth, muv2, None, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
            weights_kernels.zero_outside(big, valid2)
            depth = downsample_depth2(big)
        else:
            depth = cv2.remap(pano.depth, muv1, None, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        if not valid.all():
            weights_kernels.zero_outside(depth, valid)
    mask = depth > 0 if depth is not None else None
    return {"rgb": rgb, "depth": depth, "mask": mask, "valid": valid, "rays": rays, **out}


def _lookup_rgb(img: np.ndarray, muv1: np.ndarray, muv2: np.ndarray | None, valid: np.ndarray,
                valid2: np.ndarray | None, size: tuple[int, int]) -> np.ndarray:
    """A padded (H+2, W+2, 3) float32 image through the 1x map (bilinear; ``muv2`` None) or the 2x
    map (bilinear, 2x2 box mean to ``size`` (w, h)), 0 outside the valid areas (RGB; albedo at 1x)."""
    if muv2 is None:
        out = cv2.remap(img, muv1, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    else:
        # fixed-point maps (1/32 px, OpenCV's interpolation table): ~15 % faster lookups
        m1, m2 = cv2.convertMaps(muv2, None, cv2.CV_16SC2)
        big = cv2.remap(img, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if not valid2.all():
            weights_kernels.zero_outside(big, valid2)
        out = cv2.resize(big, size, interpolation=cv2.INTER_AREA)
    if not valid.all():
        weights_kernels.zero_outside(out, valid)
    return out


def _fused_resample(pano: Panorama, camera: Any, R: np.ndarray, step: int, tol1: float, tol2: float,
                    with_rays: bool, depth_ss: bool) -> dict | None:
    """:func:`resample` at ``supersample=2`` in one compiled pass (``view_pass.fused_view``) from the same
    lattice and tolerances as :func:`supersampled_maps`; None where that kernel does not apply
    (no numba, a model it does not know, an odd step, a view too small for a lattice)."""
    w, h = int(camera.width), int(camera.height)
    if step % 2 or (-(-w // step) + 2) * (-(-h // step) + 2) * 4 >= w * h \
            or camera_params(camera) is None:
        return None
    R = np.asarray(R, dtype=np.float64)
    nodes_u, nodes_v, node_rays, m1, m2, _ = lattice_modes(camera, R, pano.width, pano.height, step, tol1, tol2,
                                                        with_rays, refine_safety=REFINE_SAFETY)
    out = fused_view(camera, R, pano.width, pano.height, step, nodes_u, nodes_v, node_rays, m1, m2,
                     pano.rgb, pano.depth, depth_ss, packed=pano.packed, albedo=pano.albedo)
    depth = out["depth"]
    res = {"rgb": out["rgb"], "depth": depth, "mask": depth > 0 if depth is not None else None,
           "valid": out["valid"], "rays": out["rays"] if with_rays else None}
    if pano.packed is not None:
        res["packed"] = out["packed"]
    if pano.albedo is not None:
        res["albedo"] = out["albedo"]
    return res
