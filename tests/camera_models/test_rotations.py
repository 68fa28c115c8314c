"""Rotation helpers: look_at, axis-angle, roll/tilt, uniform SO(3), quaternions."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from lenscope.camera_models import rotations as rot


def test_look_at_convention_example():
    # docs/conventions.md: a level camera looking along world +X
    R = rot.look_at([1.0, 0.0, 0.0])
    np.testing.assert_allclose(R, [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], atol=1e-15)


def test_look_at_general_directions():
    rng = np.random.default_rng(0)
    for d in rng.standard_normal((200, 3)):
        R = rot.look_at(d)
        assert rot.is_rotation(R)
        np.testing.assert_allclose(R[:, 2], d / np.linalg.norm(d), atol=1e-12)
        assert abs(R[2, 0]) < 1e-12  # camera x is horizontal: no roll
        assert -R[2, 1] >= 0  # camera -y points up as far as possible
    R = rot.look_at([0.0, 0.0, -2.0])  # straight down: deterministic fallback
    assert rot.is_rotation(R) and np.allclose(R[:, 2], [0, 0, -1])
    with pytest.raises(ValueError, match="direction"):
        rot.look_at([0.0, 0.0, 0.0])


def test_axis_angle_and_torch_agree():
    R = rot.axis_angle(np.array([0.0, 0.0, 1.0]), math.pi / 2)
    np.testing.assert_allclose(R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    rng = np.random.default_rng(1)
    axes, angles = rng.standard_normal((50, 3)), rng.uniform(-3, 3, 50)
    Rn = rot.axis_angle(axes, angles)
    assert rot.is_rotation(Rn)
    at = torch.tensor(axes, requires_grad=True)
    Rt = rot.axis_angle(at, torch.tensor(angles))
    np.testing.assert_allclose(Rt.detach().numpy(), Rn, atol=1e-14)
    Rt.sum().backward()
    assert torch.isfinite(at.grad).all()


def test_tilt_and_roll_geometry():
    T = rot.tilt_matrix(10.0, -90.0)  # tilt up: the optical axis turns towards -y
    z = T @ [0.0, 0.0, 1.0]
    assert math.degrees(math.acos(z[2])) == pytest.approx(10.0)
    assert z[1] < 0 and abs(z[0]) < 1e-15
    Rr = rot.roll_matrix(30.0)
    np.testing.assert_allclose(Rr @ [0, 0, 1.0], [0, 0, 1.0], atol=1e-15)
    assert math.degrees(math.atan2((Rr @ [1.0, 0, 0])[1], 1 * (Rr @ [1.0, 0, 0])[0])) == pytest.approx(30.0)
    M = rot.roll_tilt_matrix(30.0, 10.0, -90.0)
    np.testing.assert_allclose(M, T @ Rr, atol=1e-15)
    base = rot.look_at([1.0, 2.0, 0.0])
    np.testing.assert_allclose(rot.apply_roll_tilt(base, 30.0, 10.0, -90.0), base @ M, atol=1e-15)
    up = rot.apply_roll_tilt(rot.look_at([1.0, 0.0, 0.0]), 0.0, 10.0, -90.0)
    assert math.degrees(math.asin(up[2, 2])) == pytest.approx(10.0)  # tilting up raises the gaze


def test_quaternion_round_trip_numpy_and_torch():
    rng = np.random.default_rng(2)
    Rs = np.stack([rot.random_rotation(rng) for _ in range(300)])
    # include the hard cases: identity and 180-degree turns
    Rs = np.concatenate([Rs, np.eye(3)[None], np.diag([1.0, -1, -1])[None], np.diag([-1.0, 1, -1])[None], np.diag([-1.0, -1, 1])[None]])
    q = rot.matrix_to_quaternion(Rs)
    assert (q[:, 0] >= 0).all()
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(rot.quaternion_to_matrix(q), Rs, atol=1e-12)
    qt = rot.matrix_to_quaternion(torch.tensor(Rs))
    np.testing.assert_allclose(qt.numpy(), q, atol=1e-12)
    np.testing.assert_allclose(rot.quaternion_to_matrix(torch.tensor(q)).numpy(), Rs, atol=1e-12)
    # Hamilton convention: q = (cos a/2, sin a/2 axis)
    a = 0.7
    np.testing.assert_allclose(rot.matrix_to_quaternion(rot.axis_angle(np.array([0.0, 1.0, 0.0]), a)), [math.cos(a / 2), 0, math.sin(a / 2), 0], atol=1e-15)


def test_random_rotation_is_uniform_and_deterministic():
    rng = np.random.default_rng(3)
    Rs = np.stack([rot.random_rotation(rng) for _ in range(6000)])
    assert rot.is_rotation(Rs)
    # Haar measure: E[R] = 0 and the rotation angle has density (1 - cos t) / pi
    assert np.abs(Rs.mean(axis=0)).max() < 0.03
    angle = np.arccos(np.clip((np.trace(Rs, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert abs(np.mean(angle <= math.pi / 2) - (math.pi / 2 - 1) / math.pi) < 0.02
    a = rot.random_rotation(np.random.default_rng(7))
    b = rot.random_rotation(np.random.default_rng(7))
    assert (a == b).all()
    with pytest.raises(ValueError, match="rng"):
        rot.random_rotation(7)


def test_is_rotation_rejects_non_rotations():
    assert not rot.is_rotation(np.diag([1.0, 1.0, -1.0]))
    assert not rot.is_rotation(2 * np.eye(3))
    assert rot.is_rotation(torch.eye(3, dtype=torch.float64))
