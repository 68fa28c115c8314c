"""The camera manifold: random cameras as in the paper's Table 7 and Appendix B.

``sample_camera(rng)`` draws a model, its FoV, distortion (checked invertible over the whole image),
principal point, roll, tilt, resolution and, for full panoramas, an SO(3) content rotation, and returns
a ``CameraDraw`` with a JSON-safe record. ``repair_step`` moves a draw toward the repair target of the
covisibility check (paper Algorithm 1, lines 9-11). Parameters are documented in docs/camera_models.md.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .base import CameraModel, FisheyeModel, centred
from .equirectangular import Equirectangular
from .eucm import EUCM
from .fisheye624 import Fisheye624
from .mei import Mei
from .opencv import OpenCV
from .pinhole import Pinhole
from .rotations import random_rotation, roll_tilt_matrix
from .spherical_crop import SphericalCrop

RECTILINEAR = ("opencv", "pinhole")
FISHEYE = ("fisheye624", "eucm", "mei")
#: camera families by the models they hold (what a user names: ``lenscope eval-scene --cameras``, ``lenscope stats``)
FAMILIES: dict[str, tuple[str, ...]] = {"pinhole": RECTILINEAR, "fisheye": FISHEYE, "crop": ("spherical_crop",),
                                        "panorama": ("equirectangular",)}


def camera_family(model: str) -> str:
    """The family (:data:`FAMILIES`) of a camera model name; ValueError for an unknown model."""
    for family, models in FAMILIES.items():
        if model in models:
            return family
    raise ValueError(f"camera model: unknown {model!r}")


def _d(**kw):
    return dataclasses.field(default_factory=lambda: dict(kw))


@dataclasses.dataclass(frozen=True)
class ManifoldConfig:
    """Weights, ranges and priors of the camera manifold (angles in degrees, offsets as image fractions)."""

    weights: dict = _d(opencv=0.40, pinhole=0.15, fisheye624=0.13, eucm=0.07, mei=0.05, spherical_crop=0.05, equirectangular=0.15)  # model shares
    fov_ranges_deg: dict = _d(opencv=(48.0, 120.0), pinhole=(48.0, 95.0), fisheye624=(120.0, 210.0), eucm=(90.0, 180.0), mei=(140.0, 200.0), spherical_crop=(110.0, 300.0), equirectangular=(360.0, 360.0))  # FoV parameter range per model
    rectilinear_fov_median_deg: float = 80.0  # log-normal centre of the rectilinear diagonal FoV
    rectilinear_fov_log_sd: float = 0.32  # log-space standard deviation of the rectilinear FoV
    aimed_min_fov_deg: float = 90.0  # aimed tuples raise every lower FoV bound to this (capped at the model max)
    pp_gauss_share: float = 0.90  # share of Gaussian principal-point offsets (rest uniform)
    pp_gauss_sd: float = 0.012  # sd of the Gaussian offset, fraction of the image size
    pp_gauss_clip: float = 0.05  # clip of the Gaussian offset
    pp_uniform_max: float = 0.22  # half-width of the uniform offset
    roll_cauchy_share: float = 0.90  # share of Cauchy-mixture rolls (rest uniform 0-360)
    roll_cauchy_scales_deg: tuple = (0.06, 5.7)  # scales of the two Cauchy components
    roll_cauchy_weights: tuple = (1.0 / 3.0, 2.0 / 3.0)  # weights of the two Cauchy components
    roll_clip_deg: float = 30.0  # clip of the Cauchy-mixture roll
    tilt_rayleigh_share: float = 0.90  # share of Rayleigh tilts (rest uniform 0-tilt_max)
    tilt_rayleigh_sigma_deg: float = 4.0  # Rayleigh scale of the tilt
    tilt_max_deg: float = 12.0  # clip of the Rayleigh tilt and upper end of the uniform tilt
    rectilinear_aspects: tuple = (4.0 / 3.0, 3.0 / 2.0, 16.0 / 9.0)  # landscape aspects of rectilinear views (equal shares)
    portrait_share: float = 0.25  # share of portrait rectilinear views (aspect inverted)
    crop_aspects: tuple = (4.0 / 3.0, 3.0 / 2.0, 16.0 / 9.0, 2.0)  # angular aspect (hfov/vfov) of spherical crops, vfov <= 180
    opencv_corner_k: tuple = ((-0.30, 0.10), (-0.05, 0.10), (-0.03, 0.03))  # k1 r^2, k2 r^4, k3 r^6 at the corner's undistorted radius r
    opencv_tangential_sd: float = 1e-3  # sd of p1, p2 (clipped at 3 sd)
    fisheye624_theta_k: tuple = ((-0.15, 0.15), (-0.05, 0.05), (-0.02, 0.02), (-0.01, 0.01), (-0.005, 0.005), (-0.002, 0.002))  # k_i theta_max^(2i+2)
    fisheye624_tangential_sd: float = 3e-4  # sd of p0, p1 (clipped at 3 sd)
    fisheye624_prism_sd: float = 2e-4  # sd of s0..s3 (clipped at 3 sd)
    eucm_alpha: tuple = (0.45, 0.75)  # uniform range of EUCM alpha
    eucm_beta: tuple = (0.8, 1.3)  # uniform range of EUCM beta
    mei_xi: tuple = (0.8, 2.0)  # uniform range of Mei xi
    mei_k: tuple = ((-0.10, 0.10), (-0.03, 0.03))  # uniform ranges of Mei k1, k2
    mei_tangential_sd: float = 3e-4  # sd of Mei p1, p2 (clipped at 3 sd)
    max_redraws: int = 8  # distortion redraws (each halving the coefficients) before falling back to none
    check_grid: int = 33  # the invertibility check unprojects a check_grid^2 lattice spanning the image edges


@dataclasses.dataclass(frozen=True)
class CameraDraw:
    """One draw of the manifold.

    ``camera`` is the native camera (its own frame OpenCV). For rectilinear, fisheye and crop views
    the engine's camera-to-world rotation is ``R_gaze @ camera_rotation(draw)``; for a full panorama
    ``content_rotation`` (uniform SO(3)) replaces the gaze rotation as its camera-to-world rotation.
    """

    camera: CameraModel
    roll_deg: float
    tilt_deg: float
    tilt_azimuth_deg: float
    content_rotation: np.ndarray | None
    record: dict


# -------------------------------------------------------------------- invertibility
def is_invertible(camera: CameraModel, grid: int = 33, tol_px: float = 1e-3) -> bool:
    """True when ``camera`` is invertible over its whole image.

    Rectilinear: every pixel of a ``grid x grid`` lattice spanning the image edges unprojects and
    re-projects to itself within ``tol_px``. Fisheye: the nominal cone (max_fov/2) lies inside the
    model's invertible range, the centre pixel is valid, and every valid lattice pixel round-trips.
    Spherical models are always invertible.
    """
    if isinstance(camera, (SphericalCrop, Equirectangular)):
        return True
    us = np.linspace(-0.5, camera.width - 0.5, grid)
    vs = np.linspace(-0.5, camera.height - 0.5, grid)
    px = np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 2)
    rays, valid = camera.unproject(px)
    if isinstance(camera, FisheyeModel):
        if math.radians(camera.max_fov_deg) / 2 > camera.theta_limit + 1e-9:
            return False
        _, cv = camera.unproject(np.array([camera.cx, camera.cy]))
        if not bool(cv):
            return False
    elif not valid.all():
        return False
    back, bvalid = camera.project(rays[valid])
    if not bvalid.all():
        return False
    return bool(np.abs(back - px[valid]).max(initial=0.0) <= tol_px)


# -------------------------------------------------------------------- priors
def _clip_normal(rng: np.random.Generator, sd: float, n: int = 1) -> np.ndarray:
    return np.clip(rng.normal(0.0, sd, n), -3 * sd, 3 * sd)


def draw_model(rng: np.random.Generator, config: ManifoldConfig) -> str:
    """A model name drawn with the configured weights."""
    names = list(config.weights)
    w = np.array([config.weights[n] for n in names], dtype=np.float64)
    if (w < 0).any() or w.sum() <= 0:
        raise ValueError(f"weights must be non-negative with a positive sum, got {config.weights}")
    return names[int(rng.choice(len(names), p=w / w.sum()))]


def draw_fov(rng: np.random.Generator, model: str, aimed: bool, config: ManifoldConfig) -> float:
    """The FoV parameter (deg): log-normal clipped for rectilinear models, log-uniform otherwise."""
    lo, hi = config.fov_ranges_deg[model]
    if aimed:
        lo = min(max(lo, config.aimed_min_fov_deg), hi)
    if lo == hi:
        return float(lo)
    if model in RECTILINEAR:
        f = math.exp(rng.normal(math.log(config.rectilinear_fov_median_deg), config.rectilinear_fov_log_sd))
        return float(min(max(f, lo), hi))
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def draw_pp_offset(rng: np.random.Generator, config: ManifoldConfig) -> tuple[float, float]:
    """Principal-point offset (fractions of width and height)."""
    if rng.random() < config.pp_gauss_share:
        off = np.clip(rng.normal(0.0, config.pp_gauss_sd, 2), -config.pp_gauss_clip, config.pp_gauss_clip)
    else:
        off = rng.uniform(-config.pp_uniform_max, config.pp_uniform_max, 2)
    return float(off[0]), float(off[1])


def draw_roll(rng: np.random.Generator, config: ManifoldConfig) -> float:
    """Roll (deg) in [-180, 180): a clipped zero-centred Cauchy mixture or uniform."""
    if rng.random() < config.roll_cauchy_share:
        scale = config.roll_cauchy_scales_deg[0] if rng.random() < config.roll_cauchy_weights[0] else config.roll_cauchy_scales_deg[1]
        return float(np.clip(scale * rng.standard_cauchy(), -config.roll_clip_deg, config.roll_clip_deg))
    r = rng.uniform(0.0, 360.0)
    return float(r - 360.0 if r >= 180.0 else r)


def draw_tilt(rng: np.random.Generator, config: ManifoldConfig) -> tuple[float, float]:
    """(tilt_deg, tilt_azimuth_deg): Rayleigh clipped or uniform magnitude, uniform direction."""
    if rng.random() < config.tilt_rayleigh_share:
        t = min(float(rng.rayleigh(config.tilt_rayleigh_sigma_deg)), config.tilt_max_deg)
    else:
        t = float(rng.uniform(0.0, config.tilt_max_deg))
    return t, float(rng.uniform(-180.0, 180.0))


def draw_aspect(rng: np.random.Generator, model: str, fov_deg: float, config: ManifoldConfig) -> float:
    """Width/height of the image: real-camera ratios (rectilinear, portrait too), 1 for fisheye,
    2 for panoramas, the angular ratio hfov/vfov for spherical crops (vfov at most 180)."""
    if model in RECTILINEAR:
        a = float(config.rectilinear_aspects[rng.integers(len(config.rectilinear_aspects))])
        return 1.0 / a if rng.random() < config.portrait_share else a
    if model in FISHEYE:
        return 1.0
    if model == "equirectangular":
        return 2.0
    a = float(config.crop_aspects[rng.integers(len(config.crop_aspects))])
    return max(a, fov_deg / 180.0)


def draw_shape(rng: np.random.Generator, model: str, config: ManifoldConfig) -> dict[str, float]:
    """Distortion coefficients in FoV-normalised form (see ``_build``)."""
    u = lambda r: float(rng.uniform(*r))  # noqa: E731
    if model == "opencv":
        c = [u(r) for r in config.opencv_corner_k]
        p = _clip_normal(rng, config.opencv_tangential_sd, 2)
        return {"c1": c[0], "c2": c[1], "c3": c[2], "p1": float(p[0]), "p2": float(p[1])}
    if model == "fisheye624":
        out = {f"c{i}": u(r) for i, r in enumerate(config.fisheye624_theta_k)}
        p = _clip_normal(rng, config.fisheye624_tangential_sd, 2)
        s = _clip_normal(rng, config.fisheye624_prism_sd, 4)
        out.update(p0=float(p[0]), p1=float(p[1]), **{f"s{i}": float(s[i]) for i in range(4)})
        return out
    if model == "eucm":
        return {"alpha": u(config.eucm_alpha), "beta": u(config.eucm_beta)}
    if model == "mei":
        p = _clip_normal(rng, config.mei_tangential_sd, 2)
        return {"xi": u(config.mei_xi), "k1": u(config.mei_k[0]), "k2": u(config.mei_k[1]), "p1": float(p[0]), "p2": float(p[1])}
    return {}


def _shrunk(model: str, shape: dict[str, float], factor: float) -> dict[str, float]:
    """Distortion scaled toward none by ``factor`` (EUCM/Mei shape parameters toward 0.6/1 and 1)."""
    out = {}
    for k, v in shape.items():
        if (model, k) == ("eucm", "alpha"):
            out[k] = 0.6 + (v - 0.6) * factor
        elif k in ("beta", "xi"):
            out[k] = 1.0 + (v - 1.0) * factor
        else:
            out[k] = v * factor
    return out


def size_for(aspect: float, long_side: int) -> tuple[int, int]:
    """(width, height) with the given width/height ratio and long side."""
    if long_side < 1:
        raise ValueError(f"long_side must be positive, got {long_side}")
    if aspect >= 1.0:
        return long_side, max(1, int(round(long_side / aspect)))
    return max(1, int(round(long_side * aspect))), long_side


def _build(model: str, fov: float, width: int, height: int, pp: tuple[float, float], shape: dict[str, float]) -> CameraModel:
    """The camera of a draw. FoV-normalised coefficients: OpenCV ``k_i = c_i / r^(2i)`` with
    r = tan(fov/2) the corner's undistorted radius; Fisheye624 ``k_i = c_i / theta_max^(2i+2)``."""
    cx0, cy0 = centred(width, height)
    cx, cy = cx0 + pp[0] * width, cy0 + pp[1] * height
    if model == "pinhole":
        return Pinhole.from_fov(fov, width, height, cx=cx, cy=cy)
    if model == "opencv":
        r2 = math.tan(math.radians(fov) / 2) ** 2
        k = {"k1": shape["c1"] / r2, "k2": shape["c2"] / r2**2, "k3": shape["c3"] / r2**3}
        return OpenCV.from_fov(fov, width, height, cx=cx, cy=cy, p1=shape["p1"], p2=shape["p2"], **k)
    if model == "fisheye624":
        tm = math.radians(fov) / 2
        k = {f"k{i}": shape[f"c{i}"] / tm ** (2 * i + 2) for i in range(6)}
        rest = {n: shape[n] for n in ("p0", "p1", "s0", "s1", "s2", "s3")}
        return Fisheye624.from_fov(fov, width, height, cx=cx, cy=cy, **k, **rest)
    if model == "eucm":
        return EUCM.from_fov(fov, width, height, cx=cx, cy=cy, **shape)
    if model == "mei":
        return Mei.from_fov(fov, width, height, cx=cx, cy=cy, **shape)
    if model == "spherical_crop":
        dlon = math.radians(fov)
        dlat = min(dlon * height / width, math.pi)
        lon_c = pp[0] * dlon
        lat_c = float(np.clip(-pp[1] * dlat, -(math.pi / 2 - dlat / 2), math.pi / 2 - dlat / 2))
        return SphericalCrop(width=width, height=height, lon_min=lon_c - dlon / 2, lon_max=lon_c + dlon / 2, lat_min=max(lat_c - dlat / 2, -math.pi / 2), lat_max=min(lat_c + dlat / 2, math.pi / 2))
    if model == "equirectangular":
        return Equirectangular(width=width, height=height)
    raise ValueError(f"model: unknown manifold model {model!r}")


def _build_checked(model, fov, width, height, pp, shape, config) -> tuple[CameraModel, dict[str, float]]:
    """Build the camera; while it is not invertible over its image, halve its distortion."""
    for attempt in range(config.max_redraws + 1):
        s = _shrunk(model, shape, 0.5**attempt) if attempt else shape
        try:
            cam = _build(model, fov, width, height, pp, s)
        except ValueError:
            continue
        if is_invertible(cam, config.check_grid):
            return cam, s
    s = _shrunk(model, shape, 0.0)
    cam = _build(model, fov, width, height, pp, s)
    if not is_invertible(cam, config.check_grid):
        raise ValueError(f"fov_deg={fov}: no invertible {model} camera at {width}x{height}")
    return cam, s


def _draw(camera, model, fov, aspect, pp, roll, tilt, az, shape, aimed, content) -> CameraDraw:
    record: dict[str, Any] = {
        "model": model,
        "fov_deg": float(fov),
        "width": int(camera.width),
        "height": int(camera.height),
        "aspect": float(aspect),
        "pp_offset": [float(pp[0]), float(pp[1])],
        "roll_deg": float(roll),
        "tilt_deg": float(tilt),
        "tilt_azimuth_deg": float(az),
        "params": camera.to_dict(),
        "shape": {k: float(v) for k, v in shape.items()},
        "aimed": bool(aimed),
        "content_rotation": None if content is None else np.asarray(content).tolist(),
    }
    return CameraDraw(camera, float(roll), float(tilt), float(az), content, record)


def angular_resolution(camera: CameraModel) -> float:
    """Pixels per degree at the principal point: the larger of the two image axes' 1 / (angle between
    the rays half a pixel either side of it). Spherical models: pixels per degree of longitude or
    latitude (uniform over the image)."""
    if isinstance(camera, Equirectangular):
        return max(camera.width / 360.0, camera.height / 180.0)
    if isinstance(camera, SphericalCrop):
        return max(camera.width / math.degrees(camera.lon_max - camera.lon_min),
                   camera.height / math.degrees(camera.lat_max - camera.lat_min))
    c = np.array([camera.cx, camera.cy], dtype=np.float64)
    px = c + np.array([[-0.5, 0.0], [0.5, 0.0], [0.0, -0.5], [0.0, 0.5]])
    rays, valid = camera.unproject(px)
    if not np.all(valid):
        raise ValueError(f"{type(camera).__name__}: the principal point's neighbours do not unproject")
    ang = [math.degrees(math.acos(float(np.clip(rays[a] @ rays[b], -1.0, 1.0)))) for a, b in ((0, 1), (2, 3))]
    return 1.0 / max(min(ang), 1e-12)


def at_resolution_floor(draw: CameraDraw, max_px_per_deg: float) -> CameraDraw:
    """``draw`` at a lower resolution when its angular resolution at the principal point exceeds
    ``max_px_per_deg`` (the source panorama's, width / 360): the same rays through the same relative
    image positions on a grid shrunk by the ratio, so no view asks for detail its source lacks. The
    record gets ``resolution_floor``: {px_per_deg (before), long_side (before)}. Unchanged otherwise."""
    if max_px_per_deg <= 0:
        raise ValueError(f"max_px_per_deg must be positive, got {max_px_per_deg}")
    ppd = angular_resolution(draw.camera)
    if ppd <= max_px_per_deg * (1.0 + 1e-9):
        return draw
    rec = draw.record
    long_side = max(draw.camera.width, draw.camera.height)
    new = max(2, int(math.floor(long_side * max_px_per_deg / ppd)))
    cam = draw.camera.resized(*size_for(rec["aspect"], new))
    while new > 2 and angular_resolution(cam) > max_px_per_deg * (1.0 + 1e-9):  # the short side's rounding
        new -= 1
        cam = draw.camera.resized(*size_for(rec["aspect"], new))
    out = _draw(cam, rec["model"], rec["fov_deg"], rec["aspect"], rec["pp_offset"],
                draw.roll_deg, draw.tilt_deg, draw.tilt_azimuth_deg, rec["shape"], rec["aimed"], draw.content_rotation)
    out.record["resolution_floor"] = {"px_per_deg": float(ppd), "long_side": int(long_side)}
    return out


def sample_camera(rng: np.random.Generator, *, aimed: bool = False, long_side: int = 518, config: ManifoldConfig = ManifoldConfig(),
                  max_px_per_deg: float | None = None) -> CameraDraw:
    """Draw one camera of the manifold with the explicit generator ``rng``.

    ``aimed`` raises the lower FoV bound to ``config.aimed_min_fov_deg`` (capped at each model's max);
    ``long_side`` is the output's long side in pixels; ``max_px_per_deg`` (the source panorama's
    angular resolution) applies :func:`at_resolution_floor` (same draws from ``rng`` either way).
    """
    p = draw_parameters(rng, aimed=aimed, long_side=long_side, config=config)
    cam, shape = _build_checked(p["model"], p["fov_deg"], p["width"], p["height"], p["pp_offset"], p["shape"], config)
    draw = _draw(cam, p["model"], p["fov_deg"], p["aspect"], p["pp_offset"], p["roll_deg"], p["tilt_deg"], p["tilt_azimuth_deg"], shape, aimed, p["content_rotation"])
    return draw if max_px_per_deg is None else at_resolution_floor(draw, max_px_per_deg)


def draw_parameters(rng: np.random.Generator, *, aimed: bool = False, long_side: int = 518, config: ManifoldConfig = ManifoldConfig()) -> dict[str, Any]:
    """The prior draws of ``sample_camera`` (same generator sequence), before the camera is built and
    checked: model, fov_deg, aspect, width, height, pp_offset, roll_deg, tilt_deg, tilt_azimuth_deg,
    shape (FoV-normalised distortion) and content_rotation."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    model = draw_model(rng, config)
    fov = draw_fov(rng, model, aimed, config)
    aspect = draw_aspect(rng, model, fov, config)
    width, height = size_for(aspect, long_side)
    panorama = model == "equirectangular"
    pp = (0.0, 0.0) if panorama else draw_pp_offset(rng, config)
    roll = 0.0 if panorama else draw_roll(rng, config)
    tilt, az = (0.0, 0.0) if panorama else draw_tilt(rng, config)
    shape = draw_shape(rng, model, config)
    content = random_rotation(rng) if panorama else None
    return {
        "model": model, "fov_deg": fov, "aspect": aspect, "width": width, "height": height, "pp_offset": pp,
        "roll_deg": roll, "tilt_deg": tilt, "tilt_azimuth_deg": az, "shape": shape, "content_rotation": content, "aimed": bool(aimed),
    }


def camera_rotation(draw: CameraDraw) -> np.ndarray:
    """Rotation (3, 3) from the draw's camera frame to the gaze (or native) camera frame: tilt, then
    roll about the tilted optical axis. Multiply on the right: ``R_c2w = R_gaze @ camera_rotation(draw)``."""
    return roll_tilt_matrix(draw.roll_deg, draw.tilt_deg, draw.tilt_azimuth_deg)


def repair_step(draw: CameraDraw, fraction: float, *, wide_fov_deg: float | None = None, config: ManifoldConfig = ManifoldConfig()) -> CameraDraw:
    """Move ``draw`` a ``fraction`` of the remaining way toward the repair target: the wide end of its
    model's FoV range (or ``wide_fov_deg``), a square aspect (log-space), zero tilt and a centred
    principal point. The model, roll and distortion shape are kept; the camera is rebuilt at the same
    long side and re-checked for invertibility (distortion halved if needed). Panoramas only lose tilt.
    """
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"fraction must be in [0, 1], got {fraction}")
    rec = draw.record
    model = rec["model"]
    lo, hi = config.fov_ranges_deg[model]
    target = hi if wide_fov_deg is None else float(wide_fov_deg)
    fov = rec["fov_deg"] + fraction * (target - rec["fov_deg"])
    if model == "equirectangular":
        aspect = rec["aspect"]
    else:
        aspect = math.exp(math.log(rec["aspect"]) * (1.0 - fraction))
        if model == "spherical_crop":
            aspect = max(aspect, fov / 180.0)
    pp = (rec["pp_offset"][0] * (1.0 - fraction), rec["pp_offset"][1] * (1.0 - fraction))
    tilt = draw.tilt_deg * (1.0 - fraction)
    long_side = max(draw.camera.width, draw.camera.height)
    width, height = size_for(aspect, long_side)
    cam, shape = _build_checked(model, fov, width, height, pp, rec["shape"], config)
    out = _draw(cam, model, fov, aspect, pp, draw.roll_deg, tilt, draw.tilt_azimuth_deg, shape, rec["aimed"], draw.content_rotation)
    if "resolution_floor" in rec:  # a repaired draw keeps its lowered resolution and says so
        out.record["resolution_floor"] = rec["resolution_floor"]
    return out


def with_resolution(draw: CameraDraw, long_side: int) -> CameraDraw:
    """The same draw at another long side (``camera.resized``: rays through the same relative image
    position unchanged)."""
    rec = draw.record
    width, height = size_for(rec["aspect"], long_side)
    cam = draw.camera.resized(width, height)
    return _draw(cam, rec["model"], rec["fov_deg"], rec["aspect"], rec["pp_offset"], draw.roll_deg, draw.tilt_deg, draw.tilt_azimuth_deg, rec["shape"], rec["aimed"], draw.content_rotation)
