"""First-generation direct views: the seeded pinhole and fisheye cameras rendered beside each panorama.

Per panorama pose a first-generation scene renders, besides the panorama, ``pinhole`` rectilinear
views and ``fisheye`` fisheye views directly with Cycles (the paper's packs: five pinhole, two fisheye
and one panorama per pose). Every view shares its pose's optical centre; its orientation and
intrinsics are drawn here from a generator seeded by the scene seed, and recorded in ``views.json``:

- **pinhole** (``lenscope.camera_models.Pinhole``, square pixels): a diagonal FoV log-normal around
  ``fov_median_deg`` (log-space sd ``fov_log_sd``) clipped to ``pinhole_fov_deg`` (the manifold's
  Pinhole range), an angular resolution at the principal point log-uniform in ``px_per_deg``, an
  aspect from ``aspects``; the size follows from FoV and resolution, and a view whose long side would
  exceed ``max_long_side`` keeps its FoV at the resolution that fits (recorded). The principal point
  is offset by a Gaussian of ``pp_sd`` of the image size, clipped at ``pp_clip``.
- **fisheye** (``Fisheye624``: without distortion the equidistant fisheye, which Cycles renders
  exactly as ``FISHEYE_EQUIDISTANT``; with ``Fisheye624.equisolid``'s radial terms the equisolid one,
  Cycles' ``FISHEYE_EQUISOLID``, a share ``fisheye_equisolid`` of the views): a square
  ``fisheye_size`` image whose inscribed image circle spans a FoV log-uniform in ``fisheye_fov_deg``
  (the manifold's Fisheye624 range).
- orientation: the pose's gravity-aligned rotation turned by a uniform yaw about world +Z, then a
  pitch (Gaussian, ``pitch_sd_deg``, clipped) about the camera's x axis and a roll (Gaussian,
  ``roll_sd_deg``, clipped) about its optical axis.

The views are :class:`lenscope.scene_records.ViewRecord` (``views.json``, read and written by
:mod:`lenscope.scene_records`), grouped by pose, pinholes first. ``c2w`` is the view's camera-to-world
4x4 (OpenCV camera axes, world frame, metres); ``camera`` rebuilds with
``lenscope.camera_models.camera_from_dict``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from lenscope.camera_models import Fisheye624, Pinhole
from lenscope.camera_models.rotations import axis_angle
from lenscope.checks import check_probability
from lenscope.config_io import load_dataclass
from lenscope.errors import UserError
from lenscope.scene_records import ViewRecord


@dataclass(frozen=True)
class ViewConfig:
    """How many direct views each pose gets and how their cameras are drawn."""

    pinhole: int = 5  #: rectilinear views per pose
    fisheye: int = 2  #: fisheye views per pose
    pinhole_fov_deg: tuple[float, float] = (48.0, 95.0)  #: clip of the diagonal FoV of the pinhole views, degrees
    fov_median_deg: float = 80.0  #: median of the log-normal pinhole FoV, degrees
    fov_log_sd: float = 0.32  #: log-space standard deviation of the pinhole FoV
    px_per_deg: tuple[float, float] = (18.0, 40.0)  #: pinhole angular resolution at the principal point, px/deg
    aspects: tuple[float, ...] = (4 / 3, 3 / 2, 16 / 9, 1.0, 3 / 4)  #: pinhole width / height, drawn uniformly
    max_long_side: int = 2048  #: largest pinhole long side, px (a larger draw keeps its FoV at a lower resolution)
    pp_sd: float = 0.012  #: sd of the principal-point offset, fraction of the image size
    pp_clip: float = 0.05  #: clip of the principal-point offset, fraction of the image size
    fisheye_fov_deg: tuple[float, float] = (120.0, 210.0)  #: fisheye image-circle FoV range (log-uniform), degrees
    fisheye_size: int = 1024  #: fisheye image side, px (square, image circle inscribed)
    fisheye_equisolid: float = 0.5  #: share of fisheye views drawn equisolid (the others equidistant)
    pitch_sd_deg: float = 15.0  #: sd of the pitch, degrees
    pitch_clip_deg: float = 45.0  #: clip of the pitch, degrees
    roll_sd_deg: float = 3.0  #: sd of the roll, degrees
    roll_clip_deg: float = 15.0  #: clip of the roll, degrees

    def __post_init__(self) -> None:
        if self.pinhole < 0 or self.fisheye < 0 or self.pinhole + self.fisheye == 0:
            raise UserError(f"views: need non-negative counts and at least one view, got pinhole={self.pinhole} "
                            f"fisheye={self.fisheye}")
        lo, hi = self.pinhole_fov_deg
        if not 0 < lo <= hi < 180:
            raise UserError(f"views.pinhole_fov_deg: need 0 < lo <= hi < 180, got {self.pinhole_fov_deg}")
        plo, phi = self.px_per_deg
        if not 0 < plo <= phi:
            raise UserError(f"views.px_per_deg: need 0 < lo <= hi, got {self.px_per_deg}")
        flo, fhi = self.fisheye_fov_deg
        if not 0 < flo <= fhi <= 360:
            raise UserError(f"views.fisheye_fov_deg: need 0 < lo <= hi <= 360, got {self.fisheye_fov_deg}")
        check_probability("views.fisheye_equisolid", self.fisheye_equisolid, what="a share")
        if self.max_long_side < 8 or self.fisheye_size < 8:
            raise UserError("views.max_long_side and views.fisheye_size: must be at least 8 px")
        if not self.aspects or any(a <= 0 for a in self.aspects):
            raise UserError(f"views.aspects: need positive aspects, got {self.aspects}")

    def to_dict(self) -> dict:
        """JSON-safe record."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict, *, source: str = "views") -> "ViewConfig":
        """Read a ``to_dict`` record (or a table of a config file); UserError naming ``source`` and the field."""
        return load_dataclass(cls, d, origin=source)

    def names(self) -> list[tuple[str, str]]:
        """(name, kind) of each view of a pose, in order."""
        return [(f"pinhole{i}", "pinhole") for i in range(self.pinhole)] + \
               [(f"fisheye{i}", "fisheye") for i in range(self.fisheye)]


#: view configuration per render preset: the first-generation sizes for gen1 and final, small views
#: for the CPU presets (the draws are the same; only the size cap changes)
PRESET_VIEWS: dict[str, ViewConfig] = {
    "test": ViewConfig(max_long_side=48, fisheye_size=32),
    "preview": ViewConfig(max_long_side=512, fisheye_size=384),
    "final": ViewConfig(),
    "gen1": ViewConfig(),
}


def view_config_for(preset_name: str) -> ViewConfig:
    """The default view configuration of a render preset (the full-size one for unknown names)."""
    return PRESET_VIEWS.get(preset_name.removesuffix("-plain"), ViewConfig())


def _clip_normal(rng: np.random.Generator, sd: float, clip: float) -> float:
    return float(np.clip(rng.normal(0.0, sd), -clip, clip))


def view_rotation(pose_rotation: np.ndarray, yaw_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """Camera-to-world rotation (3, 3) of a view: the pose's rotation turned by ``yaw`` about world +Z,
    then ``pitch`` about the camera's x axis and ``roll`` about its optical axis (degrees)."""
    yaw = axis_angle([0.0, 0.0, 1.0], math.radians(yaw_deg))
    pitch = axis_angle([1.0, 0.0, 0.0], math.radians(pitch_deg))
    roll = axis_angle([0.0, 0.0, 1.0], math.radians(roll_deg))
    return yaw @ np.asarray(pose_rotation, dtype=np.float64) @ pitch @ roll


def draw_pinhole(rng: np.random.Generator, config: ViewConfig) -> tuple[Pinhole, float]:
    """A pinhole camera and its angular resolution at the principal point (px/deg)."""
    lo, hi = config.pinhole_fov_deg
    fov = float(np.clip(config.fov_median_deg * math.exp(rng.normal(0.0, config.fov_log_sd)), lo, hi))
    plo, phi = config.px_per_deg
    ppd = float(math.exp(rng.uniform(math.log(plo), math.log(phi))))
    aspect = float(config.aspects[int(rng.integers(len(config.aspects)))])
    focal = ppd * 180.0 / math.pi
    diag = 2.0 * focal * math.tan(math.radians(fov) / 2.0)
    width = diag * aspect / math.hypot(aspect, 1.0)
    height = width / aspect
    shrink = min(1.0, config.max_long_side / max(width, height))
    width, height = max(8, round(width * shrink)), max(8, round(height * shrink))
    offsets = [_clip_normal(rng, config.pp_sd, config.pp_clip) for _ in range(2)]
    # the FoV is kept: the focal length follows from the rounded size
    focal = (math.hypot(width, height) / 2.0) / math.tan(math.radians(fov) / 2.0)
    cam = Pinhole(width=width, height=height, fx=focal, fy=focal,
                  cx=width / 2.0 - 0.5 + offsets[0] * width, cy=height / 2.0 - 0.5 + offsets[1] * height)
    return cam, focal * math.pi / 180.0


def draw_fisheye(rng: np.random.Generator, config: ViewConfig) -> tuple[Fisheye624, float]:
    """A fisheye camera, equisolid with probability ``config.fisheye_equisolid`` and equidistant
    otherwise, and its angular resolution at the principal point (px/deg)."""
    lo, hi = config.fisheye_fov_deg
    fov = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    size = config.fisheye_size
    equisolid = rng.uniform() < config.fisheye_equisolid
    cam = Fisheye624.equisolid(fov, size, size) if equisolid else Fisheye624.from_fov(fov, size, size)
    return cam, cam.fx * math.pi / 180.0


def plan_views(c2w: np.ndarray, config: ViewConfig, rng: np.random.Generator) -> list[ViewRecord]:
    """The direct views of every pose of ``c2w`` (N, 4, 4), in ``views.json`` order."""
    c2w = np.asarray(c2w, dtype=np.float64)
    if c2w.ndim != 3 or c2w.shape[1:] != (4, 4):
        raise ValueError(f"c2w: expected (N, 4, 4), got {c2w.shape}")
    views = []
    for k, pose in enumerate(c2w):
        for name, kind in config.names():
            cam, ppd = (draw_pinhole if kind == "pinhole" else draw_fisheye)(rng, config)
            yaw = float(rng.uniform(0.0, 360.0))
            pitch = _clip_normal(rng, config.pitch_sd_deg, config.pitch_clip_deg)
            roll = _clip_normal(rng, config.roll_sd_deg, config.roll_clip_deg)
            m = np.eye(4)
            m[:3, :3] = view_rotation(pose[:3, :3], yaw, pitch, roll)
            m[:3, 3] = pose[:3, 3]
            views.append(ViewRecord(k, name, kind, cam.to_dict(), np.round(m, 12), px_per_deg=round(ppd, 6),
                                    fov_deg=round(float(cam.fov_deg), 6),
                                    angles_deg={"yaw": round(yaw, 6), "pitch": round(pitch, 6), "roll": round(roll, 6)}))
    return views
