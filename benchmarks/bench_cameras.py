"""Benchmark: ms for ray_grid and project over a 1036x784 grid for each camera model, one CPU core.

Run with ``make bench-cameras``; writes the "cameras" section of docs/performance.md.
"""

from __future__ import annotations

import os

# one core: numpy's BLAS pools and torch's intra-op pool (set before numpy/torch import)
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import time  # noqa: E402

import torch  # noqa: E402

from lenscope.camera_models import EUCM, Equirectangular, Fisheye624, Mei, OpenCV, Pinhole, SphericalCrop  # noqa: E402

from _perf import machine, table, write_section  # noqa: E402

W, H = 1036, 784


def cameras():
    return {
        "Pinhole": Pinhole.from_fov(80, W, H),
        "OpenCV": OpenCV.from_fov(90, W, H, k1=-0.12, k2=0.03, p1=5e-4, p2=-3e-4, k3=-0.004),
        "Fisheye624": Fisheye624.from_fov(190, W, H, k0=0.02, k1=-0.003, k2=2e-4, p0=3e-4, p1=-2e-4, s0=1e-4, s2=-1e-4),
        "EUCM": EUCM.from_fov(170, W, H, alpha=0.6, beta=1.1),
        "Mei": Mei.from_fov(185, W, H, xi=1.3, k1=0.03, k2=-0.004, p1=2e-4, p2=-1e-4),
        "SphericalCrop": SphericalCrop.from_fov(200, W, H),
        "Equirectangular": Equirectangular(W, H),
    }


def best_ms(fn, repeats: int = 3) -> float:
    fn()  # warm-up
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best * 1e3


def main() -> None:
    torch.set_num_threads(1)
    rows = []
    for name, cam in cameras().items():
        rays64, valid = cam.ray_grid()
        pts64 = rays64[valid] * 2.0
        pts32 = torch.as_tensor(pts64, dtype=torch.float32)
        like = torch.zeros(1, dtype=torch.float32)
        rows.append([
            name,
            f"{valid.mean():.2f}",
            f"{best_ms(lambda: cam.ray_grid()):.1f}",
            f"{best_ms(lambda: cam.project(pts64)):.1f}",
            f"{best_ms(lambda: cam.ray_grid(like)):.1f}",
            f"{best_ms(lambda: cam.project(pts32)):.1f}",
        ])
        print(" | ".join(rows[-1]), flush=True)
    body = (
        f"Machine: {machine()}; load average {os.getloadavg()[0]:.1f} when it ran (shared machine: "
        "numbers are upper bounds).\n\n"
        f"One CPU core (torch.set_num_threads(1); OMP/OpenBLAS/MKL_NUM_THREADS=1 for numpy), grid {W}x{H} "
        f"({W * H} pixels), best of 3 after a warm-up. `ray_grid` unprojects every pixel centre (Newton for "
        "OpenCV, Fisheye624, Mei); `project` maps the valid rays (scaled by 2) back to pixels. numpy runs in "
        "float64, torch in float32.\n\n"
        + table(["model", "valid share", "ray_grid numpy f64 (ms)", "project numpy f64 (ms)", "ray_grid torch f32 (ms)", "project torch f32 (ms)"], rows)
    )
    write_section("cameras", "Camera models (ray_grid, project)", body)


if __name__ == "__main__":
    main()
