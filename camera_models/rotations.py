"""Rotation helpers (numpy; the matrix/quaternion conversions and axis-angle also take torch).

Conventions (docs/conventions.md): world Z up; camera frame OpenCV (x right, y down, z forward);
rotations are camera-to-world (``X_w = R @ X_c``); quaternions are (w, x, y, z), Hamilton, unit norm.
"""

from __future__ import annotations

import math

import numpy as np

from ._xp import is_torch, ns

WORLD_UP = np.array([0.0, 0.0, 1.0])


def look_at(direction, up=WORLD_UP) -> np.ndarray:
    """Camera-to-world rotation (3, 3) whose +z looks along ``direction`` (world frame) and whose
    -y axis points as close to ``up`` as possible (OpenCV axes; x = z cross up, normalised).

    If ``direction`` is parallel to ``up``, x = normalise(z cross world +Y) instead (deterministic).
    """
    d = np.asarray(direction, dtype=np.float64)
    if d.shape != (3,):
        raise ValueError(f"direction must have shape (3,), got {d.shape}")
    n = np.linalg.norm(d)
    if not np.isfinite(n) or n == 0:
        raise ValueError(f"direction must be a finite non-zero vector, got {d.tolist()}")
    z = d / n
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, np.array([0.0, 1.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def axis_angle(axis, angle):
    """Rotation matrix [..., 3, 3] for a rotation by ``angle`` (radians, right-hand rule) about
    ``axis`` [..., 3] (normalised here). numpy or torch (differentiable)."""
    xp = ns(axis)
    if not is_torch(axis):
        axis = np.asarray(axis, dtype=np.float64)
        angle = np.asarray(angle, dtype=np.float64)
    n = xp.sqrt(xp.sum(axis * axis, axis=-1, keepdims=True))
    a = axis / n
    x, y, z = a[..., 0], a[..., 1], a[..., 2]
    c, s = xp.cos(angle), xp.sin(angle)
    t = 1.0 - c
    rows = [
        xp.stack([c + x * x * t, x * y * t - z * s, x * z * t + y * s], axis=-1),
        xp.stack([y * x * t + z * s, c + y * y * t, y * z * t - x * s], axis=-1),
        xp.stack([z * x * t - y * s, z * y * t + x * s, c + z * z * t], axis=-1),
    ]
    return xp.stack(rows, axis=-2)


def roll_matrix(roll_deg: float) -> np.ndarray:
    """Rotation about the camera's optical axis +z by ``roll_deg`` (camera x turns towards camera y)."""
    return axis_angle(np.array([0.0, 0.0, 1.0]), math.radians(roll_deg))


def tilt_matrix(tilt_deg: float, tilt_azimuth_deg: float) -> np.ndarray:
    """Rotation that turns the optical axis +z by ``tilt_deg`` towards the image-plane direction
    ``(cos az, sin az, 0)`` (az = 0: towards +x, right; az = -90: towards -y, up)."""
    az = math.radians(tilt_azimuth_deg)
    return axis_angle(np.array([-math.sin(az), math.cos(az), 0.0]), math.radians(tilt_deg))


def roll_tilt_matrix(roll_deg: float, tilt_deg: float, tilt_azimuth_deg: float) -> np.ndarray:
    """Tilt, then roll about the tilted optical axis: ``tilt_matrix @ roll_matrix`` (3, 3); maps
    the tilted/rolled camera frame into the untilted (gaze) camera frame."""
    return tilt_matrix(tilt_deg, tilt_azimuth_deg) @ roll_matrix(roll_deg)


def apply_roll_tilt(c2w_rotation, roll_deg: float, tilt_deg: float, tilt_azimuth_deg: float = -90.0) -> np.ndarray:
    """A camera-to-world rotation with tilt and roll applied in its own camera frame."""
    return np.asarray(c2w_rotation, dtype=np.float64) @ roll_tilt_matrix(roll_deg, tilt_deg, tilt_azimuth_deg)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A rotation (3, 3) drawn uniformly from SO(3) (Haar measure: a normalised 4-D Gaussian quaternion)."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    q = rng.standard_normal(4)
    while np.linalg.norm(q) < 1e-12:
        q = rng.standard_normal(4)
    return quaternion_to_matrix(q / np.linalg.norm(q))


def quaternion_to_matrix(q):
    """Rotation matrices [..., 3, 3] from quaternions [..., 4] (w, x, y, z; normalised here)."""
    xp = ns(q)
    if not is_torch(q):
        q = np.asarray(q, dtype=np.float64)
    q = q / xp.sqrt(xp.sum(q * q, axis=-1, keepdims=True))
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        xp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        xp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        xp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ]
    return xp.stack(rows, axis=-2)


def matrix_to_quaternion(R):
    """Unit quaternions [..., 4] (w, x, y, z) with w >= 0 from rotation matrices [..., 3, 3].

    Shepperd's method: of the four algebraically equal forms, each element uses the one with the
    largest denominator, so the result is accurate for every rotation.
    """
    xp = ns(R)
    if not is_torch(R):
        R = np.asarray(R, dtype=np.float64)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"R must have shape [..., 3, 3], got {tuple(R.shape)}")
    m00, m01, m02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    m10, m11, m12 = R[..., 1, 0], R[..., 1, 1], R[..., 1, 2]
    m20, m21, m22 = R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    keys = [tr, m00, m11, m22]
    forms = [
        [1 + tr, m21 - m12, m02 - m20, m10 - m01],
        [m21 - m12, 1 + m00 - m11 - m22, m01 + m10, m02 + m20],
        [m02 - m20, m01 + m10, 1 - m00 + m11 - m22, m12 + m21],
        [m10 - m01, m02 + m20, m12 + m21, 1 - m00 - m11 + m22],
    ]
    # form i has its largest component at index i, equal to sqrt(comps[i]) / 2
    best, best_key = None, None
    for i, (key, comps) in enumerate(zip(keys, forms)):
        q = xp.stack(comps, axis=-1) / (2.0 * xp.sqrt(xp.maximum(comps[i], 1e-12)))[..., None]
        if best is None:
            best, best_key = q, key
        else:
            take = key > best_key
            best = xp.where(take[..., None], q, best)
            best_key = xp.where(take, key, best_key)
    best = best / xp.sqrt(xp.sum(best * best, axis=-1, keepdims=True))
    return xp.where(best[..., 0:1] < 0, -best, best)


def is_rotation(R, tol: float = 1e-6) -> bool:
    """True if every ``R[..., 3, 3]`` is orthonormal with determinant +1 within ``tol``."""
    R = np.asarray(R.detach().cpu().numpy() if is_torch(R) else R, dtype=np.float64)
    if R.shape[-2:] != (3, 3):
        return False
    eye = np.eye(3)
    ortho = np.abs(np.swapaxes(R, -1, -2) @ R - eye).max() <= tol
    return bool(ortho and np.abs(np.linalg.det(R) - 1.0).max() <= tol)
