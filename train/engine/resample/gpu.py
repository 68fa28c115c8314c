"""The torch resampler (any device, CUDA included): exact maps on the device, ``grid_sample`` lookups;
the same result as :func:`lenscope.train.engine.resample.cpu.resample`."""

from __future__ import annotations

from typing import Any

import numpy as np

from lenscope.train.engine.resample.panorama import TWO_PI, Panorama


def panorama_to_torch(pano: Panorama, device: Any = "cpu"):
    """The padded panorama as torch tensors (1, 3, H+2, W+2) and (1, 1, H+2, W+2) on ``device``."""
    import torch

    rgb = None if pano.rgb is None else torch.from_numpy(pano.rgb).permute(2, 0, 1)[None].to(device)
    dep = None if pano.depth is None else torch.from_numpy(pano.depth)[None, None].to(device)
    return rgb, dep, pano.width, pano.height


def labels_to_torch(pano: Panorama, device: Any = "cpu") -> dict:
    """The padded panorama's labels as (1, C, H+2, W+2) float32 tensors on ``device`` (ids as float:
    exact below 2^24), by name, for :func:`resample_torch`'s ``labels_t``."""
    import torch

    from lenscope.train.engine.resample.labels import unpack_nearest

    arrays = unpack_nearest(pano.packed, pano.nearest) if pano.packed is not None else {}
    if pano.albedo is not None:
        arrays["albedo"] = pano.albedo
    out = {}
    for name, x in arrays.items():
        t = torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))
        out[name] = (t.permute(2, 0, 1) if t.ndim == 3 else t[None])[None].to(device)
    return out


def _torch_grid(camera: Any, R, W: int, H: int, dev):
    import torch

    like = torch.zeros((), dtype=torch.float32, device=dev)
    rays, valid = camera.ray_grid(like=like)
    rays = rays.to(torch.float32)
    Rt = torch.as_tensor(np.asarray(R, dtype=np.float32), device=dev)
    valid = valid & torch.isfinite(rays).all(-1)
    rays = torch.where(valid[..., None], rays, torch.tensor([0.0, 0.0, 1.0], device=dev))
    pr = rays @ Rt.T
    pr = pr / pr.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    lon = torch.atan2(pr[..., 0], pr[..., 2])
    lat = torch.asin((-pr[..., 1]).clamp(-1.0, 1.0))
    ue = W * (lon / TWO_PI + 0.5) - 0.5 + 1.0
    ve = H * (0.5 - lat / np.pi) - 0.5 + 1.0
    # grid_sample, align_corners=False: x_norm = (u + 0.5) / size * 2 - 1 on the padded image
    grid = torch.stack([(ue + 0.5) / (W + 2) * 2 - 1, (ve + 0.5) / (H + 2) * 2 - 1], -1)[None]
    return grid, valid, torch.where(valid[..., None], rays, torch.zeros_like(rays))


def resample_torch(pano_t, camera: Any, R, supersample: int = 1, depth_mode: str = "centre",
                   labels_t: dict | None = None) -> dict:
    """The torch twin of :func:`resample`: exact maps on the device, ``grid_sample`` lookups.

    ``pano_t`` is :func:`panorama_to_torch`'s tuple; ``R`` (3, 3) array or tensor. Returns torch
    tensors on the panorama's device: rgb (h, w, 3), depth (h, w), mask (h, w) bool, valid, rays;
    with ``labels_t`` (:func:`labels_to_torch`) also those labels: ``normal`` (h, w, 3) world frame,
    ``semantic``/``instance`` (h, w) int64 at the centre's nearest pixel, ``albedo`` (h, w, 3) bilinear
    at the pixel centres.
    """
    import torch
    import torch.nn.functional as F

    if supersample not in (1, 2):
        raise ValueError(f"supersample must be 1 or 2, got {supersample}")
    prgb, pdep, W, H = pano_t
    dev = (prgb if prgb is not None else pdep).device
    R = R.detach().cpu().numpy() if isinstance(R, torch.Tensor) else np.asarray(R)
    grid1, valid, rays = _torch_grid(camera, R, W, H, dev)
    out: dict = {"rgb": None, "depth": None, "valid": valid, "rays": rays}
    grid2 = valid2 = None
    if supersample == 2:
        grid2, valid2, _ = _torch_grid(camera.resized(camera.width * 2, camera.height * 2), R, W, H, dev)
    if prgb is not None:
        if supersample == 1:
            rgb = F.grid_sample(prgb, grid1, mode="bilinear", padding_mode="border", align_corners=False)[0]
        else:
            big = F.grid_sample(prgb, grid2, mode="bilinear", padding_mode="border", align_corners=False)
            rgb = F.avg_pool2d(big * valid2, 2)[0]
        out["rgb"] = (rgb * valid).permute(1, 2, 0)
    if pdep is not None:
        if supersample == 2 and depth_mode == "supersample":
            big = F.grid_sample(pdep, grid2, mode="nearest", padding_mode="border", align_corners=False)[0, 0] * valid2
            h2, w2 = big.shape
            s4 = big.reshape(h2 // 2, 2, w2 // 2, 2).permute(0, 2, 1, 3).reshape(h2 // 2, w2 // 2, 4)
            v = s4 > 0
            cnt = v.sum(-1)
            srt = torch.sort(torch.where(v, s4, torch.full_like(s4, float("inf"))), dim=-1).values
            idx = (cnt - 1).clamp_min(0)
            med = torch.gather(srt, -1, (idx // 2)[..., None])[..., 0]
            dmax = torch.gather(srt, -1, idx[..., None])[..., 0]
            mean = s4.sum(-1) / cnt.clamp_min(1)
            d = torch.where(dmax <= srt[..., 0] * 1.05, mean, med)
            out["depth"] = torch.where(cnt >= 2, d, torch.zeros_like(d)) * valid
        else:
            out["depth"] = F.grid_sample(pdep, grid1, mode="nearest", padding_mode="border", align_corners=False)[0, 0] * valid
    out["mask"] = out["depth"] > 0 if out["depth"] is not None else None
    for name, lab in (labels_t or {}).items():
        if name == "albedo":  # one bilinear lookup at each pixel's centre
            a = F.grid_sample(lab, grid1, mode="bilinear", padding_mode="border", align_corners=False)[0]
            out[name] = (a * valid).permute(1, 2, 0)
            continue
        x = F.grid_sample(lab, grid1, mode="nearest", padding_mode="border", align_corners=False)[0] * valid
        out[name] = x.permute(1, 2, 0) if name == "normal" else x[0].round().to(torch.int64)
    return out
