"""Lenscope camera models as the camera models of WAI, nerfstudio and COLMAP.

Frames: every format here takes OpenCV camera frames (x right, y down, z forward) for its intrinsics;
nerfstudio's poses are OpenGL (done in :mod:`.nerfstudio`). Pixel centres: Lenscope and WAI put pixel
(0, 0)'s centre at (0, 0); COLMAP and nerfstudio at (0.5, 0.5), so their ``cx, cy`` are Lenscope's
+ 0.5 (:data:`HALF_PIXEL`). A model a format cannot hold exactly maps to ``None``; a manifold view of
such a model is rendered with :func:`stand_in` instead (its pinhole undistortion).
"""

from __future__ import annotations

import math

from lenscope.camera_models import CameraModel, Equirectangular, Fisheye624, OpenCV, Pinhole

HALF_PIXEL = 0.5  #: COLMAP's and nerfstudio's principal point minus Lenscope's (px)
STAND_IN_MAX_FOV_DEG = 120.0  #: widest diagonal FoV of a pinhole stand-in (deg)
KB_MAX_ERROR_PX = 1e-3  #: largest image error (px) of dropping Fisheye624's k4, k5 for OPENCV_FISHEYE
#: nerfstudio's FISHEYE624 unprojection solves on the z = 1 plane: cones up to this half-angle (deg)
FISHEYE624_MAX_THETA_DEG = 85.0


def kannala_brandt(cam: CameraModel) -> tuple[float, float, float, float] | None:
    """OPENCV_FISHEYE's k1..k4 of a Fisheye624 without tangential and thin-prism terms whose k4, k5
    move no pixel by more than ``KB_MAX_ERROR_PX`` inside its cone; else None."""
    if not isinstance(cam, Fisheye624):
        return None
    if any(c != 0.0 for c in (cam.p0, cam.p1, cam.s0, cam.s1, cam.s2, cam.s3)):
        return None
    th = min(cam.theta_max, math.pi)
    dropped = abs(cam.k4) * th ** 11 + abs(cam.k5) * th ** 13
    if dropped * max(cam.fx, cam.fy) > KB_MAX_ERROR_PX:
        return None
    return (cam.k0, cam.k1, cam.k2, cam.k3)


def _intrinsics(cam: CameraModel, shift: float) -> dict:
    return {"fl_x": float(cam.fx), "fl_y": float(cam.fy), "cx": float(cam.cx) + shift, "cy": float(cam.cy) + shift,
            "w": int(cam.width), "h": int(cam.height)}


def wai_camera(cam: CameraModel) -> dict | None:
    """WAI frame fields (``camera_model``, ``fl_x fl_y cx cy w h`` in Lenscope's pixel centres, the
    distortion keys) for PINHOLE, OPENCV (k3 = 0: WAI's OPENCV has k1, k2, p1, p2) or OPENCV_FISHEYE."""
    if isinstance(cam, Pinhole):
        return {"camera_model": "PINHOLE", **_intrinsics(cam, 0.0)}
    if isinstance(cam, OpenCV) and cam.k3 == 0.0:
        return {"camera_model": "OPENCV", **_intrinsics(cam, 0.0), "k1": cam.k1, "k2": cam.k2, "p1": cam.p1,
                "p2": cam.p2}
    kb = kannala_brandt(cam)
    if kb is not None:
        return {"camera_model": "OPENCV_FISHEYE", **_intrinsics(cam, 0.0), **dict(zip(("k1", "k2", "k3", "k4"), kb))}
    return None


def nerfstudio_camera(cam: CameraModel) -> dict | None:
    """nerfstudio frame fields (``camera_model``, intrinsics with the top-left pixel's centre at (0.5,
    0.5), distortion keys) for PINHOLE, OPENCV (k1, k2, k3, p1, p2), OPENCV_FISHEYE, FISHEYE624 (its 12
    coefficients in Aria's order as ``distortion_params``, cones below ``FISHEYE624_MAX_THETA_DEG``) and
    EQUIRECTANGULAR (``fl_x = w / 2``, ``fl_y = h``, the centre of the image, as its ray generator expects)."""
    if isinstance(cam, Equirectangular):
        w, h = int(cam.width), int(cam.height)
        return {"camera_model": "EQUIRECTANGULAR", "fl_x": w / 2.0, "fl_y": float(h), "cx": w / 2.0, "cy": h / 2.0,
                "w": w, "h": h}
    if isinstance(cam, Pinhole):
        return {"camera_model": "PINHOLE", **_intrinsics(cam, HALF_PIXEL)}
    if isinstance(cam, OpenCV):
        return {"camera_model": "OPENCV", **_intrinsics(cam, HALF_PIXEL), "k1": cam.k1, "k2": cam.k2, "k3": cam.k3,
                "p1": cam.p1, "p2": cam.p2}
    kb = kannala_brandt(cam)
    if kb is not None:
        return {"camera_model": "OPENCV_FISHEYE", **_intrinsics(cam, HALF_PIXEL),
                **dict(zip(("k1", "k2", "k3", "k4"), kb))}
    if isinstance(cam, Fisheye624) and cam.theta_max < math.radians(FISHEYE624_MAX_THETA_DEG):
        return {"camera_model": "FISHEYE624", **_intrinsics(cam, HALF_PIXEL), "distortion_params": [
            cam.k0, cam.k1, cam.k2, cam.k3, cam.k4, cam.k5, cam.p0, cam.p1, cam.s0, cam.s1, cam.s2, cam.s3]}
    return None


def colmap_camera(cam: CameraModel) -> tuple[str, list[float]] | None:
    """COLMAP's (model name, parameters) with the top-left pixel's centre at (0.5, 0.5): PINHOLE, OPENCV
    (k3 = 0) or FULL_OPENCV (k1 k2 p1 p2 k3 k4 k5 k6, the last three 0)."""
    if isinstance(cam, Pinhole):
        return "PINHOLE", [cam.fx, cam.fy, cam.cx + HALF_PIXEL, cam.cy + HALF_PIXEL]
    if isinstance(cam, OpenCV):
        base = [cam.fx, cam.fy, cam.cx + HALF_PIXEL, cam.cy + HALF_PIXEL, cam.k1, cam.k2, cam.p1, cam.p2]
        if cam.k3 == 0.0:
            return "OPENCV", base
        return "FULL_OPENCV", [*base, cam.k3, 0.0, 0.0, 0.0]
    return None


#: format -> the function that says whether (and how) it holds a camera model
HOLDS = {"wai": wai_camera, "nerfstudio": nerfstudio_camera, "colmap": colmap_camera}


def stand_in(cam: CameraModel) -> Pinhole:
    """The pinhole a format renders instead of a model it cannot hold: the same image size, the
    drawn diagonal FoV up to ``STAND_IN_MAX_FOV_DEG``, centred principal point, square pixels."""
    fov = cam.fov_deg
    fov = STAND_IN_MAX_FOV_DEG if not math.isfinite(fov) else min(fov, STAND_IN_MAX_FOV_DEG)
    return Pinhole.from_fov(fov, int(cam.width), int(cam.height))


def exported_camera(cam: CameraModel, fmt: str) -> CameraModel:
    """The camera a manifold draw ``cam`` is rendered with for format ``fmt``: itself where the
    format holds it, else its pinhole :func:`stand_in`."""
    return cam if HOLDS[fmt](cam) is not None else stand_in(cam)
