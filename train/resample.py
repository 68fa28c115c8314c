"""Panorama -> any camera model: resample an equirectangular render through a target camera.

For a target camera and the rotation ``R`` from its camera frame to the panorama's camera frame,
the pixel (u, v) of the target sees the ray ``r = R @ unproject(u, v)``; its panorama coordinates
follow docs/conventions.md (``lon = atan2(x, z)``, ``lat = asin(-y)``,
``u_e = W (lon / 2pi + 0.5) - 0.5``, ``v_e = H (0.5 - lat / pi) - 0.5``).

Speed: the map (u, v) -> (u_e, v_e) is smooth except at the seam (lon = +-pi), around the poles
and where the camera's valid area ends. It is computed exactly on a coarse grid (every ``step``
pixels) and at the centres of the coarse cells, and bilinearly interpolated in between with
``cv2.remap``; a cell whose interpolated centre misses the exact one by more than ``tol`` px, that
straddles the seam, touches a pole region or mixes valid and invalid corners is evaluated exactly
at every pixel. The panorama is padded once (one wrapped column each side, one row above and below
taken from the same row half a turn away in longitude), so bilinear lookups wrap in longitude and
cross the poles correctly.

RGB is bilinear; depth and mask take the nearest panorama pixel (no blending across depth edges;
radial depth is invariant under rotations about the optical centre, so it stays exact). With
``supersample=2`` the view is rendered at twice the resolution and reduced 2x2: RGB by the box
mean, depth and mask valid-aware: a pixel is valid when at least two of its four samples are; its
depth is the mean of the valid samples when they agree within 5 %, else their (lower) median, one
of the samples, so depth is never blended across an edge.

There are two paths with the same result: numpy + OpenCV on the CPU (:func:`resample`) and torch
``grid_sample`` on any device, CUDA included (:func:`resample_torch`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import cv2
import numpy as np

TWO_PI = 2.0 * np.pi
#: diagnostics of the last coarse map (share of pixels evaluated exactly), for the benchmark
LAST_STATS: dict = {}


@dataclass
class Panorama:
    """An equirectangular render prepared for lookups (padded by one pixel on every side).

    ``rgb`` (H+2, W+2, 3) float32 scene-linear, ``depth`` (H+2, W+2) float32 radial metres with 0
    where invalid (the mask is ``depth > 0``); ``width``, ``height`` are the unpadded size.
    """

    rgb: np.ndarray | None
    depth: np.ndarray | None
    width: int
    height: int


def _pad_equirect(x: np.ndarray) -> np.ndarray:
    H, W = x.shape[:2]
    half = W // 2
    top = np.roll(x[:1], half, axis=1)
    bot = np.roll(x[-1:], half, axis=1)
    x = np.concatenate([top, x, bot], axis=0)
    return np.ascontiguousarray(np.concatenate([x[:, -1:], x, x[:, :1]], axis=1))


def prepare_panorama(rgb: np.ndarray | None = None, depth: np.ndarray | None = None,
                     mask: np.ndarray | None = None) -> Panorama:
    """Pad one panorama's RGB (H, W, 3) and depth (H, W) (zeroed where ``mask`` is False)."""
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
    return Panorama(prgb, pdep, W, H)


def rays_to_equirect(rays: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit rays (..., 3) in the panorama frame -> equirect pixel coordinates (u_e, v_e), float64."""
    x, y, z = rays[..., 0], rays[..., 1], rays[..., 2]
    lon = np.arctan2(x, z)
    lat = np.arcsin(np.clip(-y, -1.0, 1.0))
    return width * (lon / TWO_PI + 0.5) - 0.5, height * (0.5 - lat / np.pi) - 0.5


def _exact_map(camera: Any, R: np.ndarray, pix: np.ndarray, W: int, H: int):
    """Exact (u_e, v_e, valid, camera-frame rays) at pixel coordinates ``pix`` (..., 2)."""
    cam_rays, valid = camera.unproject(pix)
    cam_rays = np.asarray(cam_rays, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool) & np.isfinite(cam_rays).all(-1)
    cam_rays = np.where(valid[..., None], cam_rays, np.array([0.0, 0.0, 1.0]))
    rays = cam_rays @ R.T
    rays = rays / np.maximum(np.linalg.norm(rays, axis=-1, keepdims=True), 1e-12)
    ue, ve = rays_to_equirect(rays, W, H)
    return ue, ve, valid, cam_rays


def _wrap_du(a: np.ndarray, W: int) -> np.ndarray:
    d = np.abs(a)
    return np.minimum(d, W - d)


def view_maps(camera: Any, R: np.ndarray, pano_width: int, pano_height: int, step: int = 8,
              tol_px: float = 0.05, tol_ray: float = 1e-4, pole_deg: float = 80.0, exact: bool = False,
              want_rays: bool = False, want_maps: bool = True):
    """Lookup maps of a target camera into an equirect panorama, and optionally its ray grid.

    ``R`` (3, 3) rotates target-camera rays into the panorama frame. Returns ``(map_u, map_v,
    valid, rays)``: float32 (h, w) panorama pixel coordinates (unpadded), the camera's valid area
    (h, w) bool, and (when ``want_rays``) the unit rays (h, w, 3) float32 in the camera frame (else
    None). Coarse path: exact values on a lattice every ``step`` px (one extra sample beyond each
    edge), bilinear in between (``cv2.resize``, float weights), exact in every cell whose centre or
    edge midpoints miss by more than ``tol_px`` panorama px / ``tol_ray`` rad, that crosses the seam,
    reaches beyond ``pole_deg`` latitude, or mixes valid and invalid samples. ``exact=True``
    evaluates every pixel (the reference the coarse path is tested against).
    """
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3):
        raise ValueError(f"R must be (3, 3), got {R.shape}")
    w, h = int(camera.width), int(camera.height)
    W, H = int(pano_width), int(pano_height)
    nx, ny = -(-w // step), -(-h // step)
    if exact or (nx + 2) * (ny + 2) * 4 >= w * h:
        gu, gv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        ue, ve, valid, rays = _exact_map(camera, R, np.stack([gu, gv], -1), W, H)
        return ue.astype(np.float32), ve.astype(np.float32), valid, (rays.astype(np.float32) if want_rays else None)
    off = (step - 1) / 2.0
    xs = (np.arange(-1, nx + 1) * step + off).astype(np.float64)
    ys = (np.arange(-1, ny + 1) * step + off).astype(np.float64)
    mx, my = len(xs), len(ys)
    xc, yc = 0.5 * (xs[:-1] + xs[1:]), 0.5 * (ys[:-1] + ys[1:])
    lattices = [np.meshgrid(xs, ys), np.meshgrid(xc, yc), np.meshgrid(xc, ys), np.meshgrid(xs, yc)]
    pts = np.concatenate([np.stack(g, -1).reshape(-1, 2) for g in lattices])
    ue_a, ve_a, va_a, ra_a = _exact_map(camera, R, pts, W, H)
    sizes = [(my, mx), (my - 1, mx - 1), (my, mx - 1), (my - 1, mx)]
    parts, o = [], 0
    for s in sizes:
        n = s[0] * s[1]
        parts.append((ue_a[o:o + n].reshape(s), ve_a[o:o + n].reshape(s), va_a[o:o + n].reshape(s),
                      ra_a[o:o + n].reshape(*s, 3)))
        o += n
    (ue, ve, va, ra), (cu, cv, cva, cra), (hu, hv, hva, hra), (vu, vv, vva, vra) = parts
    corner_u = np.stack([ue[:-1, :-1], ue[:-1, 1:], ue[1:, :-1], ue[1:, 1:]])
    corner_v = np.stack([ve[:-1, :-1], ve[:-1, 1:], ve[1:, :-1], ve[1:, 1:]])
    corner_a = np.stack([va[:-1, :-1], va[:-1, 1:], va[1:, :-1], va[1:, 1:]])
    checks_a = np.stack([cva, hva[:-1], hva[1:], vva[:, :-1], vva[:, 1:]])
    all_valid = corner_a.all(0) & checks_a.all(0)
    none_valid = ~corner_a.any(0) & ~checks_a.any(0)
    bad = ~(all_valid | none_valid)
    if want_maps:
        bad |= corner_u.max(0) - corner_u.min(0) > W / 4.0
        pole_v = H * (0.5 - np.radians(pole_deg) / np.pi) - 0.5
        bad |= (corner_v.min(0) < pole_v) | (corner_v.max(0) > H - 1 - pole_v)

    def lerp_err(a, b, exact_u, exact_v):
        return np.hypot(_wrap_du(0.5 * (a[0] + b[0]) - exact_u, W), 0.5 * (a[1] + b[1]) - exact_v)

    if want_maps:
        err = np.hypot(_wrap_du(corner_u.mean(0) - cu, W), corner_v.mean(0) - cv)
        err = np.maximum(err, lerp_err((ue[:-1, :-1], ve[:-1, :-1]), (ue[:-1, 1:], ve[:-1, 1:]), hu[:-1], hv[:-1]))
        err = np.maximum(err, lerp_err((ue[1:, :-1], ve[1:, :-1]), (ue[1:, 1:], ve[1:, 1:]), hu[1:], hv[1:]))
        err = np.maximum(err, lerp_err((ue[:-1, :-1], ve[:-1, :-1]), (ue[1:, :-1], ve[1:, :-1]), vu[:, :-1], vv[:, :-1]))
        err = np.maximum(err, lerp_err((ue[:-1, 1:], ve[:-1, 1:]), (ue[1:, 1:], ve[1:, 1:]), vu[:, 1:], vv[:, 1:]))
        bad |= all_valid & ~(err <= tol_px)
    if want_rays:
        def ang(a, b):
            n = np.linalg.norm(a, axis=-1)
            return np.sqrt(np.maximum(0.0, 1.0 - (np.einsum("...i,...i", a, b) / np.maximum(n, 1e-12)) ** 2))
        rerr = ang(ra[:-1, :-1] + ra[:-1, 1:] + ra[1:, :-1] + ra[1:, 1:], cra)
        rerr = np.maximum(rerr, ang(ra[:-1, :-1] + ra[:-1, 1:], hra[:-1]))
        rerr = np.maximum(rerr, ang(ra[1:, :-1] + ra[1:, 1:], hra[1:]))
        rerr = np.maximum(rerr, ang(ra[:-1, :-1] + ra[1:, :-1], vra[:, :-1]))
        rerr = np.maximum(rerr, ang(ra[:-1, 1:] + ra[1:, 1:], vra[:, 1:]))
        bad |= all_valid & ~(rerr <= tol_ray)
    # Upsample: cv2.resize maps fine x to coarse (x + 0.5)/step - 0.5, i.e. lattice index i sits at
    # fine position (i - 1) step + off of the padded grid; crop the padding.
    ch = ([ue, ve] if want_maps else []) + ([ra[..., 0], ra[..., 1], ra[..., 2]] if want_rays else [])
    coarse = np.ascontiguousarray(np.stack(ch, -1).astype(np.float32))
    fine = cv2.resize(coarse, (mx * step, my * step), interpolation=cv2.INTER_LINEAR)
    fine = fine[step:step + h, step:step + w]
    if fine.ndim == 2:
        fine = fine[..., None]
    map_u = map_v = rays = None
    if want_maps:
        map_u = np.ascontiguousarray(fine[..., 0])
        map_v = np.ascontiguousarray(fine[..., 1])
    if want_rays:
        rays = fine[..., (2 if want_maps else 0):]
        rays = rays / np.maximum(np.linalg.norm(rays, axis=-1, keepdims=True), np.float32(1e-12))
    iu = ((np.arange(w) - off) // step).astype(np.int64) + 1
    iv = ((np.arange(h) - off) // step).astype(np.int64) + 1
    valid = np.ascontiguousarray(all_valid[iv][:, iu])
    fix = bad[iv][:, iu]
    LAST_STATS["exact_fraction"] = float(fix.mean())
    if fix.any():
        rows, cols = np.nonzero(fix)
        pix = np.stack([cols.astype(np.float64), rows.astype(np.float64)], -1)
        eu, ev, eva, er = _exact_map(camera, R, pix, W, H)
        if want_maps:
            map_u[rows, cols] = eu
            map_v[rows, cols] = ev
        valid[rows, cols] = eva
        if want_rays:
            rays[rows, cols] = er
    if want_rays:
        rays[~valid] = 0.0
    return map_u, map_v, valid, rays


def fast_ray_grid(camera: Any, step: int = 8, tol_ray: float = 1e-4, exact: bool = False):
    """``camera.ray_grid()`` as float32 through the coarse-lattice path: ``(rays (h, w, 3), valid)``;
    within ``tol_ray`` radians of the exact rays (cells that miss are evaluated exactly)."""
    _, _, valid, rays = view_maps(camera, np.eye(3), 2, 1, step=step, tol_ray=tol_ray, exact=exact,
                                  want_rays=True, want_maps=False)
    return rays, valid


def equirect_maps(camera: Any, R: np.ndarray, pano_width: int, pano_height: int, **kw):
    """``(map_u, map_v, valid)`` of :func:`view_maps` (no rays)."""
    mu, mv, va, _ = view_maps(camera, R, pano_width, pano_height, **kw)
    return mu, mv, va


def _downsample2(rgb, depth, rel_tol: float = 0.05):
    out_rgb = None
    if rgb is not None:
        h2, w2 = rgb.shape[:2]
        out_rgb = cv2.resize(rgb, (w2 // 2, h2 // 2), interpolation=cv2.INTER_AREA)
    out_d = None
    if depth is not None:
        h2, w2 = depth.shape
        s = depth.reshape(h2 // 2, 2, w2 // 2, 2).transpose(0, 2, 1, 3).reshape(h2 // 2, w2 // 2, 4)
        v = s > 0
        cnt = v.sum(-1)
        srt = np.sort(np.where(v, s, np.float32(np.inf)), axis=-1)
        med = np.take_along_axis(srt, np.maximum(cnt - 1, 0)[..., None] // 2, axis=-1)[..., 0]
        dmin = srt[..., 0]
        dmax = np.where(cnt > 0, np.take_along_axis(srt, np.maximum(cnt - 1, 0)[..., None], axis=-1)[..., 0], 0)
        mean = s.sum(-1) / np.maximum(cnt, 1)
        agree = dmax <= dmin * (1.0 + rel_tol)
        out_d = np.where(cnt >= 2, np.where(agree, mean, med), 0.0).astype(np.float32)
    return out_rgb, out_d


def resample(pano: Panorama, camera: Any, R: np.ndarray, supersample: int = 1, step: int = 8,
             exact: bool = False, with_rays: bool = False) -> dict:
    """Render ``camera`` (rotated by ``R`` into the panorama frame) from ``pano``.

    Returns ``{"rgb": (h, w, 3) float32 or None, "depth": (h, w) float32 (0 invalid) or None,
    "mask": (h, w) bool, "valid": (h, w) bool (the camera's valid area), "rays": (h, w, 3)
    float32 camera-frame unit rays or None}`` at the camera's resolution; ``supersample`` is 1 or 2.
    ``mask`` is the panorama's validity looked up, within the camera's valid area.
    """
    if supersample not in (1, 2):
        raise ValueError(f"supersample must be 1 or 2, got {supersample}")
    cam = camera if supersample == 1 else camera.resized(camera.width * 2, camera.height * 2)
    map_u, map_v, valid, rays = view_maps(cam, R, pano.width, pano.height, step=step, exact=exact,
                                          want_rays=with_rays and supersample == 1)
    map_u += np.float32(1.0)
    map_v += np.float32(1.0)
    rgb = depth = None
    if pano.rgb is not None:
        rgb = cv2.remap(pano.rgb, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        rgb[~valid] = 0.0
    if pano.depth is not None:
        depth = cv2.remap(pano.depth, map_u, map_v, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        depth[~valid] = 0.0
    if supersample == 2:
        rgb, depth = _downsample2(rgb, depth)
        if with_rays:
            rays, valid = fast_ray_grid(camera, step=step, exact=exact)
        else:
            valid = cv2.resize(valid.astype(np.uint8), (camera.width, camera.height),
                               interpolation=cv2.INTER_AREA) > 0
        if depth is not None:
            depth[~valid] = 0.0
        if rgb is not None:
            rgb[~valid] = 0.0
    mask = depth > 0 if depth is not None else None
    return {"rgb": rgb, "depth": depth, "mask": mask, "valid": valid, "rays": rays}


# ---------------------------------------------------------------------------------------------
# torch path (any device)


def panorama_to_torch(pano: Panorama, device: Any = "cpu"):
    """The padded panorama as torch tensors (1, 3, H+2, W+2) and (1, 1, H+2, W+2) on ``device``."""
    import torch

    rgb = None if pano.rgb is None else torch.from_numpy(pano.rgb).permute(2, 0, 1)[None].to(device)
    dep = None if pano.depth is None else torch.from_numpy(pano.depth)[None, None].to(device)
    return rgb, dep, pano.width, pano.height


def resample_torch(pano_t, camera: Any, R, supersample: int = 1) -> dict:
    """The torch twin of :func:`resample`: exact maps on the device, ``grid_sample`` lookups.

    ``pano_t`` is :func:`panorama_to_torch`'s tuple; ``R`` (3, 3) array or tensor. Returns torch
    tensors on the panorama's device: rgb (h, w, 3), depth (h, w), mask (h, w) bool.
    """
    import torch
    import torch.nn.functional as F

    prgb, pdep, W, H = pano_t
    ref = prgb if prgb is not None else pdep
    dev = ref.device
    cam = camera if supersample == 1 else camera.resized(camera.width * 2, camera.height * 2)
    like = torch.zeros((), dtype=torch.float32, device=dev)
    rays, valid = cam.ray_grid(like=like)
    Rt = torch.as_tensor(np.asarray(R, dtype=np.float32), device=dev)
    rays = rays.to(torch.float32) @ Rt.T
    rays = rays / rays.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    valid = valid & torch.isfinite(rays).all(-1)
    rays = torch.where(valid[..., None], rays, torch.tensor([0.0, 0.0, 1.0], device=dev))
    lon = torch.atan2(rays[..., 0], rays[..., 2])
    lat = torch.asin((-rays[..., 1]).clamp(-1.0, 1.0))
    ue = W * (lon / TWO_PI + 0.5) - 0.5 + 1.0
    ve = H * (0.5 - lat / np.pi) - 0.5 + 1.0
    # grid_sample, align_corners=False: x_norm = (u + 0.5) / size * 2 - 1 on the padded image.
    grid = torch.stack([(ue + 0.5) / (W + 2) * 2 - 1, (ve + 0.5) / (H + 2) * 2 - 1], -1)[None]
    out: dict = {"rgb": None, "depth": None}
    if prgb is not None:
        rgb = F.grid_sample(prgb, grid, mode="bilinear", padding_mode="border", align_corners=False)
        out["rgb"] = (rgb[0] * valid).permute(1, 2, 0)
    if pdep is not None:
        dep = F.grid_sample(pdep, grid, mode="nearest", padding_mode="border", align_corners=False)
        out["depth"] = dep[0, 0] * valid
    if supersample == 2:
        if out["rgb"] is not None:
            out["rgb"] = F.avg_pool2d(out["rgb"].permute(2, 0, 1)[None], 2)[0].permute(1, 2, 0)
        if out["depth"] is not None:
            d = out["depth"]
            h2, w2 = d.shape
            s = d.reshape(h2 // 2, 2, w2 // 2, 2).permute(0, 2, 1, 3).reshape(h2 // 2, w2 // 2, 4)
            v = s > 0
            cnt = v.sum(-1)
            srt = torch.sort(torch.where(v, s, torch.full_like(s, float("inf"))), dim=-1).values
            idx = (cnt - 1).clamp_min(0)
            med = torch.gather(srt, -1, (idx // 2)[..., None])[..., 0]
            dmax = torch.gather(srt, -1, idx[..., None])[..., 0]
            agree = dmax <= srt[..., 0] * 1.05
            mean = s.sum(-1) / cnt.clamp_min(1)
            out["depth"] = torch.where(cnt >= 2, torch.where(agree, mean, med), torch.zeros_like(mean))
    out["mask"] = out["depth"] > 0 if out["depth"] is not None else None
    return out
