"""First-generation sources: a manifold view resampled from the sharpest direct pinhole render of its pose.

Paper, Section 3.2: first-generation narrow rectilinear views are re-rendered "from the sharpest
pinhole pack (18-40 px/deg) that covers the target and from the panorama otherwise". A view covers
the target when every ray of the target's 2x supersampling grid (the RGB lookups), turned into the
direct view's camera frame (the two share the pose's optical centre), projects in front of it and
inside its image with the bilinear neighbours (``[0, W-1] x [0, H-1]``). Among the pose's pinhole
renders that cover it, the one with the most pixels per degree at its principal point is the source.

Resampling from a pinhole render follows the panorama's rules (``resample``): RGB bilinear on the
2x grid, reduced by the 2x2 box mean; depth and mask at the nearest source pixel of each pixel's
centre ray (radial depth does not change under a rotation about the optical centre); rays are the
target camera's own. Frames: OpenCV camera frames; rotations camera-to-world, world frame.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np


def _source_pixels(target: Any, R_ts: np.ndarray, source: Any, factor: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel positions (h*f, w*f, 2) in ``source`` of the rays of ``target`` on its ``factor``-times
    grid (``R_ts``: target camera frame -> source camera frame) and where they are the target's valid
    rays in front of the source."""
    cam = target if factor == 1 else target.resized(target.width * factor, target.height * factor)
    rays, valid = cam.ray_grid()
    rays = np.asarray(rays, dtype=np.float64) @ np.asarray(R_ts, dtype=np.float64).T
    front = rays[..., 2] > 1e-9
    pix, ok = source.project(np.where(front[..., None], rays, np.array([0.0, 0.0, 1.0])))
    return np.asarray(pix, dtype=np.float64), np.asarray(valid, dtype=bool) & front & np.asarray(ok, dtype=bool)


def _inside(pix: np.ndarray, source: Any) -> bool:
    return bool(np.all((pix[..., 0] >= 0.0) & (pix[..., 0] <= source.width - 1.0)
                       & (pix[..., 1] >= 0.0) & (pix[..., 1] <= source.height - 1.0)))


def covers(target: Any, R_ts: np.ndarray, source: Any, supersample: int = 2) -> bool:
    """Whether every valid ray of ``target`` (on its ``supersample`` grid) projects in front of the
    pinhole ``source`` and inside its image with the bilinear neighbours (``R_ts``: target camera
    frame -> source camera frame).

    A target whose border pixels all have rays (a rectilinear camera: its valid area is a disc
    about the principal point in the distortion's radius, so a valid border means a valid grid) is
    tested on its grid's border: a pinhole maps the rays in front of it continuously onto its image
    plane, so the grid's image lies inside the image of its border. Any other target is tested ray
    by ray."""
    cam = target if supersample == 1 else target.resized(target.width * supersample, target.height * supersample)
    W, H = cam.width, cam.height
    u, v = np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64)
    border = np.concatenate([np.stack([u, np.zeros(W)], -1), np.stack([u, np.full(W, H - 1.0)], -1),
                             np.stack([np.zeros(H), v], -1), np.stack([np.full(H, W - 1.0), v], -1)])
    rays, valid = cam.unproject(border)
    if np.all(valid):
        r = np.asarray(rays, dtype=np.float64) @ np.asarray(R_ts, dtype=np.float64).T
        if np.any(r[:, 2] <= 1e-9):
            return False
        pix, ok = source.project(r)
        return bool(np.all(ok) and _inside(np.asarray(pix), source))
    grid_valid = np.asarray(cam.ray_grid()[1], dtype=bool)
    pix, ok = _source_pixels(target, R_ts, source, supersample)
    return bool(np.array_equal(ok, grid_valid) and _inside(pix[grid_valid], source))


def pack_px_per_deg(view: dict) -> float:
    """Pixels per degree at the principal point of a direct view record (its ``camera``)."""
    from lenscope.camera_models import camera_from_dict
    from lenscope.camera_models.manifold import angular_resolution

    return float(angular_resolution(camera_from_dict(view["camera"])))


def sharpest_cover(target: Any, R_target: np.ndarray, views: list[dict], min_px_per_deg: float = 0.0,
                   supersample: int = 2) -> tuple[int, float] | None:
    """(index into ``views``, px/deg) of the pinhole render with the most px/deg, above
    ``min_px_per_deg``, among ``views`` (records of one pose's direct views: ``kind``, ``camera``,
    ``c2w``) that covers ``target`` at world rotation ``R_target``; None when none does."""
    from lenscope.camera_models import camera_from_dict

    ranked = sorted(((ppd, j) for j, v in enumerate(views) if v["kind"] == "pinhole"
                     for ppd in (pack_px_per_deg(v),) if ppd > min_px_per_deg), reverse=True)
    for ppd, j in ranked:
        R_s = np.asarray(views[j]["c2w"], dtype=np.float64)[:3, :3]
        if covers(target, R_s.T @ R_target, camera_from_dict(views[j]["camera"]), supersample):
            return j, ppd
    return None


def resample_from_view(rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray, source: Any, target: Any,
                       R_ts: np.ndarray, supersample: int = 2, labels: dict | None = None) -> dict:
    """Render ``target`` from a direct render (``rgb`` (H, W, 3) scene-linear, ``depth`` (H, W) radial
    metres, ``mask`` (H, W)) through its camera ``source`` (``R_ts``: target camera frame -> source
    camera frame): ``{"rgb", "depth", "mask", "valid", "rays"}`` as ``resample`` gives them, and the
    render's ``labels`` by name (normals world frame and ids at the depth's nearest source pixel,
    albedo bilinear at each pixel's centre; 0 where the target has no source pixel)."""
    from lenscope.train.engine.resample.labels import NEAREST, check_labels, label_array

    labels = {n: label_array(n, labels[n]) for n in check_labels(labels or {})}
    if supersample not in (1, 2):
        raise ValueError(f"supersample must be 1 or 2, got {supersample}")
    w, h = int(target.width), int(target.height)
    rays, valid = target.ray_grid()
    rays = np.where(np.asarray(valid)[..., None], np.asarray(rays, dtype=np.float32), np.float32(0.0))
    pix1, ok1 = _source_pixels(target, R_ts, source, 1)
    maps1 = np.where(ok1[..., None], pix1, -1.0).astype(np.float32)
    src_mask = np.ascontiguousarray(mask, dtype=np.uint8)
    m = cv2.remap(src_mask, maps1, None, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0) > 0
    d = cv2.remap(np.ascontiguousarray(depth, dtype=np.float32), maps1, None, cv2.INTER_NEAREST,
                  borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    m &= ok1 & (d > 0)
    d = np.where(m, d, np.float32(0.0)).astype(np.float32)
    out = {"rgb": None, "depth": d, "mask": m, "valid": np.asarray(valid, dtype=bool), "rays": rays}
    for name in NEAREST:
        if name in labels:
            x = cv2.remap(labels[name], maps1, None, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            x[~ok1] = 0
            out[name] = x
    pix, ok = (pix1, ok1) if supersample == 1 else _source_pixels(target, R_ts, source, supersample)
    maps = np.where(ok[..., None], pix, -1.0).astype(np.float32)

    def lookup(img: np.ndarray) -> np.ndarray:
        big = cv2.remap(np.ascontiguousarray(img, dtype=np.float32), maps, None, cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_REPLICATE)
        big[~ok] = 0.0
        res = big if supersample == 1 else cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)
        res[~out["valid"]] = 0.0
        return res

    out["rgb"] = lookup(rgb)
    if "albedo" in labels:  # one bilinear lookup at each pixel's centre
        a = cv2.remap(labels["albedo"], maps1, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        a[~(ok1 & out["valid"])] = 0.0
        out["albedo"] = a
    return out
