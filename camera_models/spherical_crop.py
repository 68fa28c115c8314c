"""SphericalCrop: a longitude/latitude sub-window of the equirectangular sphere."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .base import CameraModel, _check_fov, _check_size, _convert, safe_sqrt
from .model_id import KernelParams, ModelId


@dataclasses.dataclass(frozen=True)
class SphericalModel(CameraModel):
    """Shared equirectangular mapping over a lon/lat window (docs/conventions.md):

    ``lon = lon_min + (u + 0.5) / W (lon_max - lon_min)``, ``lat = lat_max - (v + 0.5) / H (lat_max - lat_min)``,
    ``ray = (cos lat sin lon, -sin lat, cos lat cos lon)``; inverse ``lon = atan2(x, z)``,
    ``lat = atan2(-y, sqrt(x^2 + z^2))``. Closed form both ways.
    """

    def _window(self) -> tuple[float, float, float, float]:
        """(lon_min, lon_max, lat_min, lat_max) in radians."""
        raise NotImplementedError

    def _project(self, xp, x, y, z):
        lon_min, lon_max, lat_min, lat_max = self._window()
        dlon, dlat = lon_max - lon_min, lat_max - lat_min
        centre = 0.5 * (lon_min + lon_max)
        lon = xp.atan2(x, z)
        lat = xp.atan2(-y, safe_sqrt(xp, x * x + z * z))
        if centre != 0.0:  # longitude relative to the window centre, wrapped to (-pi, pi]
            d = lon - centre
            lon = xp.atan2(xp.sin(d), xp.cos(d)) + centre
        u = (lon - lon_min) / dlon * self.width - 0.5
        v = (lat_max - lat) / dlat * self.height - 0.5
        n2 = x * x + y * y + z * z
        tol = 16.0 * xp.eps(lon) * math.pi
        valid = xp.logical_and(n2 > 0, xp.logical_and(xp.abs(lon - centre) <= dlon / 2 + tol, xp.logical_and(lat >= lat_min - tol, lat <= lat_max + tol)))
        return u, v, valid

    def _unproject(self, xp, u, v):
        lon_min, lon_max, lat_min, lat_max = self._window()
        lon = lon_min + (u + 0.5) / self.width * (lon_max - lon_min)
        lat = lat_max - (v + 0.5) / self.height * (lat_max - lat_min)
        cl = xp.cos(lat)
        valid = xp.logical_and(lat >= -math.pi / 2 - 1e-12, lat <= math.pi / 2 + 1e-12)
        return cl * xp.sin(lon), -xp.sin(lat), cl * xp.cos(lon), valid

    def kernel_params(self) -> KernelParams | None:
        """``(SPHERICAL, [W, H, lon_min, lon_max, lat_min, lat_max], longitude table, latitude table)``
        (px, radians): the tables are the (sin, cos) of each column's longitude and each row's
        latitude at quarter pixels (:func:`.compiled.spherical_tables`); None without numba, which
        computes them."""
        from . import compiled

        if not compiled.AVAILABLE:
            return None
        lon_min, lon_max, lat_min, lat_max = self._window()
        p = np.array([float(self.width), float(self.height), lon_min, lon_max, lat_min, lat_max])
        return ModelId.SPHERICAL, p, *compiled.spherical_tables(p, self.width, self.height)

    def pixel_solid_angle(self, like=None):
        """Exact solid angle of each lon/lat cell: ``dlon (sin lat_top - sin lat_bottom)`` (sr)."""
        lon_min, lon_max, lat_min, lat_max = self._window()
        edges = lat_max - np.arange(self.height + 1) / self.height * (lat_max - lat_min)
        rows = (lon_max - lon_min) / self.width * (np.sin(edges[:-1]) - np.sin(edges[1:]))
        return _convert(np.repeat(rows[:, None], self.width, axis=1), like)

    @property
    def solid_angle(self) -> float:
        """Solid angle (sr) covered by the whole image."""
        lon_min, lon_max, lat_min, lat_max = self._window()
        return (lon_max - lon_min) * (math.sin(lat_max) - math.sin(lat_min))

    @property
    def fov_deg(self) -> float:
        """Horizontal FoV (longitude span) in degrees."""
        lon_min, lon_max, _, _ = self._window()
        return math.degrees(lon_max - lon_min)

    @property
    def vfov_deg(self) -> float:
        """Vertical FoV (latitude span) in degrees."""
        _, _, lat_min, lat_max = self._window()
        return math.degrees(lat_max - lat_min)

    def resized(self, width: int, height: int):
        _check_size("width", width)
        _check_size("height", height)
        return dataclasses.replace(self, width=width, height=height)


@dataclasses.dataclass(frozen=True)
class SphericalCrop(SphericalModel):
    """An equirectangular window: longitudes [lon_min, lon_max], latitudes [lat_min, lat_max] (radians).

    Longitude 0 is the optical axis +z, positive towards +x; latitude positive upwards (-y). Valid for
    directions inside the window.
    """

    lon_min: float = -math.pi / 2
    lon_max: float = math.pi / 2
    lat_min: float = -math.pi / 4
    lat_max: float = math.pi / 4

    model_name = "spherical_crop"

    def _validate(self) -> None:
        if not self.lon_max > self.lon_min:
            raise ValueError(f"lon_max ({self.lon_max}) must exceed lon_min ({self.lon_min})")
        if self.lon_max - self.lon_min > 2 * math.pi + 1e-12:
            raise ValueError(f"lon_max - lon_min must be at most 2 pi, got {self.lon_max - self.lon_min}")
        if self.lat_min < -math.pi / 2 - 1e-12:
            raise ValueError(f"lat_min must be >= -pi/2, got {self.lat_min}")
        if self.lat_max > math.pi / 2 + 1e-12:
            raise ValueError(f"lat_max must be <= pi/2, got {self.lat_max}")
        if not self.lat_max > self.lat_min:
            raise ValueError(f"lat_max ({self.lat_max}) must exceed lat_min ({self.lat_min})")

    def _window(self):
        return self.lon_min, self.lon_max, self.lat_min, self.lat_max

    @classmethod
    def from_fov(cls, fov_deg: float, width: int, height: int, lon_center_deg: float = 0.0, lat_center_deg: float = 0.0) -> "SphericalCrop":
        """Crop with horizontal FoV ``fov_deg`` and square angular pixels (vertical FoV
        ``fov_deg * height / width``) centred on (lon_center_deg, lat_center_deg)."""
        _check_fov(cls.__name__, fov_deg, 0.0, 360.0, hi_inclusive=True)
        _check_size("width", width)
        _check_size("height", height)
        dlon = math.radians(fov_deg)
        dlat = dlon * height / width
        lat_c = math.radians(lat_center_deg)
        if dlat > math.pi + 1e-12:
            raise ValueError(f"height={height}: vertical FoV {math.degrees(dlat):.1f} deg exceeds 180")
        if abs(lat_c) + dlat / 2 > math.pi / 2 + 1e-9:
            raise ValueError(f"lat_center_deg={lat_center_deg}: the window leaves the sphere's latitude range")
        lon_c = math.radians(lon_center_deg)
        return cls(
            width=width,
            height=height,
            lon_min=lon_c - dlon / 2,
            lon_max=lon_c + dlon / 2,
            lat_min=max(lat_c - dlat / 2, -math.pi / 2),
            lat_max=min(lat_c + dlat / 2, math.pi / 2),
        )
