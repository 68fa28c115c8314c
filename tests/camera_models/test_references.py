"""Agreement with independent implementations: OpenCV (projectPoints, fisheye, omnidir) and
Project Aria's projectaria-tools; EUCM with beta = 1 against the unified (Mei) model."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from projectaria_tools.core import calibration
from projectaria_tools.core.sophus import SE3

from lenscope.camera_models import EUCM, Fisheye624, Mei, OpenCV, Pinhole

from cm_helpers import CASES, angle_between, sphere_directions


def _front_points(n: int, max_theta_deg: float, seed: int) -> np.ndarray:
    d = sphere_directions(n, seed)
    d = d[np.degrees(np.arccos(d[:, 2])) < max_theta_deg]
    return d * np.random.default_rng(seed + 1).uniform(0.5, 4.0, (len(d), 1))


def _K(cam) -> np.ndarray:
    return np.array([[cam.fx, 0.0, cam.cx], [0.0, cam.fy, cam.cy], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("name", ["pinhole", "opencv"])
def test_rectilinear_matches_cv2_project_points(name):
    cam = CASES[name]
    X = _front_points(4000, 55, 0)
    dist = np.zeros(5) if name == "pinhole" else np.array([cam.k1, cam.k2, cam.p1, cam.p2, cam.k3])
    ref, _ = cv2.projectPoints(X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), _K(cam), dist)
    ours, ok = cam.project(X)
    assert ok.all()
    np.testing.assert_allclose(ours, ref.reshape(-1, 2), atol=1e-8)


def test_opencv_unproject_matches_cv2_undistort_points():
    cam = CASES["opencv"]
    px = cam.pixel_grid().reshape(-1, 2)
    dist = np.array([cam.k1, cam.k2, cam.p1, cam.p2, cam.k3])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    ref = cv2.undistortPointsIter(px.reshape(-1, 1, 2), _K(cam), dist, None, None, crit).reshape(-1, 2)
    rays, ok = cam.unproject(px)
    assert ok.all()
    ref_rays = np.concatenate([ref, np.ones((len(ref), 1))], -1)
    ref_rays /= np.linalg.norm(ref_rays, axis=-1, keepdims=True)
    assert angle_between(rays, ref_rays).max() < 1e-8


def test_fisheye624_radial_part_matches_cv2_fisheye():
    # cv2.fisheye: theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8), z > 0
    k = [0.03, -0.01, 2e-3, -1e-4]
    cam = Fisheye624(width=400, height=400, fx=120.0, fy=125.0, cx=201.0, cy=198.0, k0=k[0], k1=k[1], k2=k[2], k3=k[3])
    X = _front_points(4000, 88, 2)
    ref, _ = cv2.fisheye.projectPoints(X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), _K(cam), np.array(k))
    ours, ok = cam.project(X)
    assert ok.all()
    np.testing.assert_allclose(ours, ref.reshape(-1, 2), atol=1e-7)


def _aria(cam: Fisheye624):
    params = np.array([cam.fx, cam.cx, cam.cy, *cam.radial, cam.p0, cam.p1, cam.s0, cam.s1, cam.s2, cam.s3])
    return calibration.CameraCalibration("cam", calibration.CameraModelType.FISHEYE624, params, SE3(), cam.width, cam.height, None, math.pi, "lenscope-test")


def test_fisheye624_matches_projectaria_tools():
    base = CASES["fisheye624"]
    cam = base.replace(fy=base.fx)  # Aria's Fisheye624 has a single focal length
    aria = _aria(cam)
    X = _front_points(3000, 85, 3)  # Aria's theta = atan(r) holds for z > 0
    ours, ok = cam.project(X)
    assert ok.all()
    ref = np.stack([aria.project_no_checks(x) for x in X])
    np.testing.assert_allclose(ours, ref, atol=1e-8)
    px = ours[:500]
    ref_rays = np.stack([aria.unproject_no_checks(p) for p in px])
    ref_rays /= np.linalg.norm(ref_rays, axis=-1, keepdims=True)
    rays, ok = cam.unproject(px)
    assert ok.all()
    assert angle_between(rays, ref_rays).max() < 1e-7


def test_fisheye624_tangential_ordering_differs_from_opencv():
    # with only p0 (Aria) the shift equals OpenCV's with p2 = p0, p1 = 0
    f = Fisheye624(width=100, height=100, fx=1.0, fy=1.0, cx=0.0, cy=0.0, p0=0.01)
    X = np.array([[0.3, -0.2, 1.0]])
    th = math.atan(math.hypot(0.3, 0.2))
    xr, yr = np.array([0.3, -0.2]) * th / math.hypot(0.3, 0.2)
    ocv, _ = cv2.projectPoints(np.array([[[xr, yr, 1.0]]]), np.zeros(3), np.zeros(3), np.eye(3), np.array([0, 0, 0, 0.01, 0]))
    ours, _ = f.project(X)
    np.testing.assert_allclose(ours, ocv.reshape(1, 2), atol=1e-12)


def test_mei_matches_cv2_omnidir():
    cam = CASES["mei"]
    X = _front_points(4000, 97, 4)
    K = _K(cam)
    D = np.array([[cam.k1, cam.k2, cam.p1, cam.p2]])
    ref, _ = cv2.omnidir.projectPoints(X.reshape(-1, 1, 3), np.zeros((1, 3)), np.zeros((1, 3)), K, cam.xi, D)
    ours, ok = cam.project(X)
    assert ok.all()
    np.testing.assert_allclose(ours, ref.reshape(-1, 2), atol=1e-7)
    # OpenCV's undistortPoints returns points on the plane of the lifted sphere point's direction
    px = np.ascontiguousarray(ours[::8])
    und = cv2.omnidir.undistortPoints(px.reshape(-1, 1, 2), K, D, np.array([cam.xi]), np.eye(3)).reshape(-1, 2)
    rays, ok = cam.unproject(px)
    front = rays[:, 2] > 0.05
    ref = np.concatenate([und, np.ones((len(und), 1))], -1)
    ref /= np.linalg.norm(ref, axis=-1, keepdims=True)
    assert ok.all() and front.sum() > 100
    assert angle_between(rays[front], ref[front]).max() < 1e-6


@pytest.mark.parametrize("alpha", [0.3, 0.5, 0.62, 0.8])
def test_eucm_with_beta_one_is_the_unified_model(alpha):
    eucm = EUCM(width=300, height=300, fx=100.0, fy=110.0, cx=150.0, cy=149.0, alpha=alpha, beta=1.0)
    xi = alpha / (1.0 - alpha)
    mei = Mei(width=300, height=300, fx=100.0 / (1 - alpha), fy=110.0 / (1 - alpha), cx=150.0, cy=149.0, xi=xi)
    X = sphere_directions(5000, 5) * 2.5
    pe, oke = eucm.project(X)
    pm, okm = mei.project(X)
    assert (oke == okm).mean() > 0.999 and oke.sum() > 1000
    both = oke & okm
    np.testing.assert_allclose(pe[both], pm[both], atol=1e-9)
    re, ve = eucm.unproject(pe[both])
    rm, vm = mei.unproject(pe[both])
    assert ve.all() and vm.all()
    assert angle_between(re, rm).max() < 1e-9


def test_pinhole_is_opencv_without_distortion():
    pin = CASES["pinhole"]
    ocv = OpenCV(width=pin.width, height=pin.height, fx=pin.fx, fy=pin.fy, cx=pin.cx, cy=pin.cy)
    g1, _ = pin.ray_grid()
    g2, _ = ocv.ray_grid()
    assert isinstance(pin, Pinhole) and np.abs(g1 - g2).max() < 1e-15
