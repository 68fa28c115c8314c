"""Example cameras of every model and small helpers shared by the camera-model tests."""

from __future__ import annotations

import numpy as np

from lenscope.camera_models import EUCM, Equirectangular, Fisheye624, Mei, OpenCV, Pinhole, SphericalCrop


def example_cameras() -> dict:
    """One camera per model with non-trivial parameters (small grids: 48-64 px)."""
    return {
        "pinhole": Pinhole(width=64, height=48, fx=40.0, fy=44.0, cx=30.2, cy=25.1),
        "opencv": OpenCV.from_fov(110, 64, 48, k1=-0.08, k2=0.01, p1=1e-3, p2=-8e-4, k3=-1e-3, cx=32.3, cy=22.8),
        "fisheye624": Fisheye624.from_fov(
            205, 64, 64, k0=0.02, k1=-0.004, k2=3e-4, k3=-1e-5, k4=1e-6, k5=-1e-7,
            p0=4e-4, p1=-3e-4, s0=2e-4, s1=-1e-5, s2=-2e-4, s3=1e-5, cx=31.0, cy=32.2,
        ),
        "eucm": EUCM.from_fov(175, 64, 64, alpha=0.62, beta=1.15),
        "mei": Mei.from_fov(195, 64, 64, xi=1.4, k1=0.04, k2=-0.005, p1=3e-4, p2=-2e-4),
        "spherical_crop": SphericalCrop(width=60, height=30, lon_min=-2.0, lon_max=1.5, lat_min=-0.9, lat_max=0.85),
        "equirectangular": Equirectangular(width=64, height=32),
    }


CASES = example_cameras()


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) between vectors [..., 3], accurate for tiny angles (atan2 of |a x b| and a.b)."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def sphere_directions(n: int, seed: int = 0) -> np.ndarray:
    """``n`` uniformly random unit vectors (seeded)."""
    v = np.random.default_rng(seed).standard_normal((n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)
