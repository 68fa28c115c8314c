"""The abstract camera model, the shared pixel-grid helpers and the model registry.

Frames and pixels follow docs/conventions.md: OpenCV camera frame (x right, y down, z forward),
the centre of pixel (0, 0) at (0.0, 0.0), pixel (u, v) covering [u - 0.5, u + 0.5] x [v - 0.5, v + 0.5].
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from ._xp import as_float, is_torch, like_template, ns, safe_sqrt
from .model_id import KernelParams

_REGISTRY: dict[str, type["CameraModel"]] = {}


def camera_from_dict(d: dict[str, Any]) -> "CameraModel":
    """Rebuild any camera from its ``to_dict()`` record (dispatch on ``d["model"]``)."""
    if not isinstance(d, dict) or "model" not in d:
        raise ValueError("camera record must be a dict with a 'model' key")
    name = d["model"]
    if name not in _REGISTRY:
        raise ValueError(f"model: unknown camera model {name!r}; known: {sorted(_REGISTRY)}")
    return _REGISTRY[name].from_dict(d)


def _check_size(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")


def _check_finite(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    if not math.isfinite(float(value)):
        raise ValueError(f"{name} must be finite, got {value!r}")


def _check_fov(cls_name: str, fov_deg: float, lo: float, hi: float, hi_inclusive: bool = False) -> None:
    _check_finite("fov_deg", fov_deg)
    ok = lo < fov_deg <= hi if hi_inclusive else lo < fov_deg < hi
    if not ok:
        bracket = "]" if hi_inclusive else ")"
        raise ValueError(f"fov_deg={fov_deg} is outside {cls_name}'s range ({lo}, {hi}{bracket}")


def spherical_triangle_area(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Signed solid angle (sr) of the geodesic triangle of unit vectors a, b, c [..., 3]
    (Van Oosterom and Strackee 1983); positive when a, b, c run anticlockwise seen from outside."""
    num = np.einsum("...i,...i->...", a, np.cross(b, c))
    den = 1.0 + np.einsum("...i,...i->...", a, b) + np.einsum("...i,...i->...", b, c) + np.einsum("...i,...i->...", c, a)
    return 2.0 * np.arctan2(num, den)


@dataclasses.dataclass(frozen=True)
class CameraModel(ABC):
    """A central camera with an image of ``width`` x ``height`` pixels.

    Subclasses implement ``_project(xp, x, y, z) -> (u, v, valid)`` and
    ``_unproject(xp, u, v) -> (rx, ry, rz, valid)`` once, over the array namespace ``xp``.
    """

    width: int
    height: int

    model_name: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.__dict__.get("model_name"):
            _REGISTRY[cls.model_name] = cls

    def __post_init__(self) -> None:
        _check_size("width", self.width)
        _check_size("height", self.height)
        for f in dataclasses.fields(self):
            if f.name not in ("width", "height"):
                _check_finite(f.name, getattr(self, f.name))
        self._validate()

    def _validate(self) -> None:
        """Model-specific parameter checks (raise ValueError naming the parameter)."""

    # ---------------------------------------------------------------- projection API
    @abstractmethod
    def _project(self, xp, x, y, z):
        """Camera-frame point components -> (u, v, valid)."""

    @abstractmethod
    def _unproject(self, xp, u, v):
        """Pixel coordinates -> (rx, ry, rz, valid), unit rays in the camera frame."""

    def project(self, points):
        """Project camera-frame points [..., 3] (OpenCV frame, any positive scale) to pixels.

        Returns ``(pixels[..., 2], valid[...])``; numpy in -> numpy out, torch in -> torch out (same
        dtype and device). ``valid`` is False where the model cannot represent the direction
        (behind a rectilinear camera, beyond a fisheye's image circle or fold); those pixels are 0.
        Pixels may lie outside the image: check bounds separately.
        """
        points = as_float(points, 3, "points")
        xp = ns(points)
        u, v, valid = self._project(xp, points[..., 0], points[..., 1], points[..., 2])
        valid = xp.logical_and(valid, xp.logical_and(xp.isfinite(u), xp.isfinite(v)))
        u = xp.where(valid, u, 0.0)
        v = xp.where(valid, v, 0.0)
        return xp.stack([u, v], axis=-1), valid

    def unproject(self, pixels):
        """Unit rays [..., 3] in the camera frame through pixel coordinates [..., 2] (u, v).

        Returns ``(rays[..., 3], valid[...])``; invalid rays are (0, 0, 0). Same type rules as project.
        """
        pixels = as_float(pixels, 2, "pixels")
        xp = ns(pixels)
        rx, ry, rz, valid = self._unproject(xp, pixels[..., 0], pixels[..., 1])
        valid = xp.logical_and(valid, xp.logical_and(xp.isfinite(rx), xp.logical_and(xp.isfinite(ry), xp.isfinite(rz))))
        rays = xp.stack([xp.where(valid, rx, 0.0), xp.where(valid, ry, 0.0), xp.where(valid, rz, 0.0)], axis=-1)
        return rays, valid

    def kernel_params(self) -> KernelParams | None:
        """The compiled kernels' view of this camera (:mod:`lenscope.camera_models.compiled`):
        ``(ModelId, float64 parameters, table, table step)``, each model's layout in its own
        ``kernel_params``; None where the kernels do not know the model (callers take the numpy path)."""
        return None

    # ---------------------------------------------------------------- grids
    def pixel_grid(self, like=None, offset: float = 0.0, n_u: int | None = None, n_v: int | None = None):
        """Pixel coordinates [n_v, n_u, 2] at ``u = i + offset``, ``v = j + offset`` (default every centre)."""
        t = like_template(like)
        xp = ns(t)
        n_u = self.width if n_u is None else n_u
        n_v = self.height if n_v is None else n_v
        uu, vv = xp.meshgrid(xp.arange(n_u, t) + offset, xp.arange(n_v, t) + offset)
        return xp.stack([uu, vv], axis=-1)

    def ray_grid(self, like=None):
        """Unit rays through every pixel centre: ``(rays[H, W, 3], valid[H, W])``.

        ``like`` (an array or tensor) sets the type, dtype and device of the result (default numpy float64).
        """
        return self.unproject(self.pixel_grid(like))

    def pixel_solid_angle(self, like=None):
        """Solid angle (steradians) of every pixel [H, W]; 0 where the pixel centre is invalid.

        Each pixel is the geodesic quadrilateral of the rays through its four corners (exact for
        rectilinear images, whose pixel edges are great-circle arcs; adjacent pixels share edges, so
        the sum over the image is the solid angle it covers). Pixels whose centre is valid but a
        corner is not (the rim of a fisheye image circle) use the quadrilateral of the points
        +-0.25 px around the centre, scaled by 4. Computed in float64, returned like ``like``.
        """
        corners, cvalid = self.unproject(self.pixel_grid(None, -0.5, self.width + 1, self.height + 1))
        a, b = corners[:-1, :-1], corners[:-1, 1:]
        c, d = corners[1:, 1:], corners[1:, :-1]
        area = np.abs(spherical_triangle_area(a, b, c) + spherical_triangle_area(a, c, d))
        all4 = cvalid[:-1, :-1] & cvalid[:-1, 1:] & cvalid[1:, 1:] & cvalid[1:, :-1]
        _, centre_valid = self.ray_grid()
        rim = centre_valid & ~all4
        if rim.any():
            jj, ii = np.nonzero(rim)
            base = np.stack([ii, jj], axis=-1).astype(np.float64)
            offs = np.array([[-0.25, -0.25], [0.25, -0.25], [0.25, 0.25], [-0.25, 0.25]])
            q, qv = self.unproject(base[:, None, :] + offs[None])
            small = np.abs(spherical_triangle_area(q[:, 0], q[:, 1], q[:, 2]) + spherical_triangle_area(q[:, 0], q[:, 2], q[:, 3]))
            area[jj, ii] = np.where(qv.all(axis=1), 4.0 * small, 0.0)
        area = np.where(centre_valid, area, 0.0)
        return _convert(area, like)

    # ---------------------------------------------------------------- records
    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe record: ``{"model": name, "width": W, "height": H, <parameters>}``."""
        d: dict[str, Any] = {"model": self.model_name}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            d[f.name] = int(v) if f.name in ("width", "height") else float(v)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "CameraModel":
        """Inverse of ``to_dict`` (the ``model`` key must match this class)."""
        if d.get("model", cls.model_name) != cls.model_name:
            raise ValueError(f"model: record is {d.get('model')!r}, not {cls.model_name!r}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names - {"model"}
        if unknown:
            raise ValueError(f"{sorted(unknown)[0]}: unknown parameter for {cls.model_name}")
        return cls(**{k: v for k, v in d.items() if k != "model"})

    def replace(self, **changes: Any) -> "CameraModel":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @abstractmethod
    def resized(self, width: int, height: int) -> "CameraModel":
        """The same camera on a ``width`` x ``height`` grid: rays through the same relative image
        position are unchanged (anisotropic: x and y scale independently)."""

    @property
    @abstractmethod
    def fov_deg(self) -> float:
        """The model's FoV parameter in degrees (diagonal, image-circle or horizontal; see subclass)."""


def _convert(arr: np.ndarray, like):
    """numpy float64 ``arr`` converted to the type/dtype/device of ``like``."""
    t = like_template(like)
    if is_torch(t):
        import torch

        return torch.as_tensor(arr, dtype=t.dtype, device=t.device)
    return arr.astype(t.dtype, copy=False)


# -------------------------------------------------------------------- shared numerics
def newton2d(xp, fun, tu, tv, x0, y0, iters: int, clamp=None):
    """Solve ``fun(x, y) = (tu, tv)`` by Newton's method with the analytic 2x2 Jacobian.

    ``fun(x, y) -> (fu, fv, j11, j12, j21, j22)``. Iterates without gradients for at most ``iters``
    steps (stopping early once every residual is below a few ulps); when the targets require
    gradients it takes one more step with gradients attached, which gives the implicit-function
    derivative to first order. ``clamp(x, y)``
    may pull an iterate back into the invertible domain. Returns ``(x, y, residual)``.
    """
    tu_d, tv_d = xp.detach(tu), xp.detach(tv)
    x, y = xp.detach(x0), xp.detach(y0)
    stop = 4.0 * xp.eps(x) * (1.0 + xp.max(xp.abs(tu_d) + xp.abs(tv_d)))

    def step(x, y, tu, tv):
        fu, fv, a, b, c, d = fun(x, y)
        det = a * d - b * c
        det = xp.where(xp.abs(det) > xp.tiny(det), det, xp.tiny(det))
        ru, rv = tu - fu, tv - fv
        return x + (d * ru - b * rv) / det, y + (a * rv - c * ru) / det, ru, rv

    if (isinstance(x, np.ndarray) and not needs_grad(tu, tv) and x.size > 256
            and x.shape == y.shape == np.shape(tu_d) == np.shape(tv_d)):
        return _newton2d_active(step, clamp, x, y, tu_d, tv_d, iters, stop)
    residual = None
    for _ in range(iters):
        x, y, ru, rv = step(x, y, tu_d, tv_d)
        if clamp is not None:
            x, y = clamp(x, y)
        residual = xp.abs(ru) + xp.abs(rv)
        if xp.max(residual) <= stop:
            break
    if not needs_grad(tu, tv):
        # the residual before the last update bounds the final one (quadratic convergence)
        return x, y, residual
    x, y, _, _ = step(x, y, tu, tv)
    if clamp is not None:
        x, y = clamp(x, y)
    fu, fv, *_ = fun(xp.detach(x), xp.detach(y))
    return x, y, xp.abs(fu - tu_d) + xp.abs(fv - tv_d)


def _newton2d_active(step, clamp, x, y, tu, tv, iters: int, stop: float):
    """numpy Newton iterations on the still-unconverged points only (``fun`` and ``clamp`` act
    per point): a point stops once its residual is below ``stop``, where the batch loop would
    keep refining it at the ulp level (results agree to ~1e-15; same early stop per point)."""
    shape = x.shape
    x = np.array(x, dtype=np.result_type(x, tu), copy=True).reshape(-1)
    y = np.array(y, dtype=x.dtype, copy=True).reshape(-1)
    tu, tv = np.reshape(tu, -1), np.reshape(tv, -1)
    residual = np.zeros_like(x)
    act = None  # all points
    for _ in range(iters):
        if act is None:
            xa, ya, ru, rv = step(x, y, tu, tv)
        else:
            xa, ya, ru, rv = step(x[act], y[act], tu[act], tv[act])
        if clamp is not None:
            xa, ya = clamp(xa, ya)
        res = np.abs(ru) + np.abs(rv)
        if act is None:
            x, y, residual = xa, ya, res
            act = np.nonzero(~(res <= stop))[0]
        else:
            x[act], y[act], residual[act] = xa, ya, res
            act = act[~(res <= stop)]
        if act.size == 0:
            break
    return x.reshape(shape), y.reshape(shape), residual.reshape(shape)


def needs_grad(*xs) -> bool:
    """True when any argument is a torch tensor that requires gradients."""
    return any(getattr(x, "requires_grad", False) for x in xs)


def newton_tolerance(xp, x) -> float:
    """Residual (normalised image units) below which an iterative inverse counts as converged."""
    return 1e-2 * math.sqrt(xp.eps(x))


def first_failure(grid: np.ndarray, ok: np.ndarray) -> float:
    """The first grid value where ``ok`` is False (the previous grid value), or the last value."""
    bad = np.nonzero(~ok)[0]
    if bad.size == 0:
        return float(grid[-1])
    return float(grid[max(bad[0] - 1, 0)])


def normalize3(xp, x, y, z):
    """(x, y, z) / |(x, y, z)| componentwise, finite at the origin."""
    n = safe_sqrt(xp, x * x + y * y + z * z)
    return x / n, y / n, z / n


@dataclasses.dataclass(frozen=True)
class IntrinsicModel(CameraModel):
    """A model with focal lengths (px) and principal point (px) over a normalised image plane.

    Subclasses implement ``_to_plane(xp, x, y, z) -> (mx, my, valid)`` and
    ``_from_plane(xp, mx, my) -> (rx, ry, rz, valid)``; pixels are ``u = fx mx + cx``, ``v = fy my + cy``.
    """

    fx: float
    fy: float
    cx: float
    cy: float

    def _validate(self) -> None:
        if self.fx <= 0:
            raise ValueError(f"fx must be positive, got {self.fx}")
        if self.fy <= 0:
            raise ValueError(f"fy must be positive, got {self.fy}")

    @abstractmethod
    def _to_plane(self, xp, x, y, z): ...

    @abstractmethod
    def _from_plane(self, xp, mx, my): ...

    def _project(self, xp, x, y, z):
        mx, my, valid = self._to_plane(xp, x, y, z)
        return self.fx * mx + self.cx, self.fy * my + self.cy, valid

    def _unproject(self, xp, u, v):
        return self._from_plane(xp, (u - self.cx) / self.fx, (v - self.cy) / self.fy)

    def resized(self, width: int, height: int) -> "IntrinsicModel":
        _check_size("width", width)
        _check_size("height", height)
        sx, sy = width / self.width, height / self.height
        return dataclasses.replace(
            self,
            width=width,
            height=height,
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
        )

    def _corner_angle_deg(self) -> float:
        """Largest angle (deg) between the rays through opposite image corners (pixel-edge corners)."""
        w, h = self.width - 0.5, self.height - 0.5
        px = np.array([[-0.5, -0.5], [w, h], [w, -0.5], [-0.5, h]])
        r, ok = self.unproject(px)
        if not ok.all():
            return float("nan")
        d1 = np.clip(r[0] @ r[1], -1, 1)
        d2 = np.clip(r[2] @ r[3], -1, 1)
        return float(np.degrees(max(np.arccos(d1), np.arccos(d2))))


def centred(width: int, height: int) -> tuple[float, float]:
    """The principal point (px) at the image centre under the pixel-centre convention."""
    return width / 2.0 - 0.5, height / 2.0 - 0.5


@dataclasses.dataclass(frozen=True)
class FisheyeModel(IntrinsicModel):
    """A fisheye: an intrinsic model whose valid area is the cone theta <= theta_max around +z.

    ``theta_max = min(max_fov_deg / 2, theta_limit)`` where ``theta_limit`` is the largest angle up to
    which the model's radial map (tangential terms aside) is defined and strictly increasing, found on
    a grid of angles (0.18 deg, refined to 0.0004 deg around the first failure) on first use.
    """

    # One class-level hook: the radial map m(theta) and whether the model is defined there (numpy).
    def _radial_numpy(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    @property
    def theta_limit(self) -> float:
        """Largest invertible off-axis angle (radians) of this parameter set."""
        cached = self.__dict__.get("_theta_limit")
        if cached is None:
            cached = self._scan_limit(0.0, np.pi, 1025)
            if cached < np.pi:  # refine between the last good and the first bad coarse sample
                step = np.pi / 1024
                cached = self._scan_limit(cached, min(cached + 2 * step, np.pi), 513)
            object.__setattr__(self, "_theta_limit", cached)
        return cached

    def _scan_limit(self, lo: float, hi: float, n: int) -> float:
        """Last angle of ``linspace(lo, hi, n)`` before the radial map fails or stops increasing."""
        grid = np.linspace(lo, hi, n)
        m, ok = self._radial_numpy(grid)
        inc = np.concatenate([[True], np.diff(m) > 0])
        return first_failure(grid, ok & inc & np.isfinite(m))

    @property
    def theta_max(self) -> float:
        """Half-angle (radians) of the valid cone: the nominal image circle or the model's limit."""
        return min(math.radians(self.max_fov_deg) / 2.0, self.theta_limit)  # type: ignore[attr-defined]

    @property
    def fov_deg(self) -> float:
        """Full angle of the valid cone in degrees (the nominal FoV across the image circle)."""
        return math.degrees(2.0 * self.theta_max)

    def _validate(self) -> None:
        super()._validate()
        mf = self.max_fov_deg  # type: ignore[attr-defined]
        if not 0.0 < mf <= 360.0:
            raise ValueError(f"max_fov_deg must be in (0, 360], got {mf}")

    def _cone_valid(self, xp, rz):
        """valid where the angle of the unit ray (rz = cos theta) is within theta_max."""
        return rz >= math.cos(self.theta_max) - 1e-12

    @classmethod
    def _equidistant_focal(cls, fov_deg: float, width: int, height: int) -> float:
        """Equidistant focal length (px) whose image circle, inscribed in the short side, spans fov."""
        return (min(width, height) / 2.0) / (math.radians(fov_deg) / 2.0)

    @classmethod
    def _from_equidistant_fov(cls, fov_deg: float, width: int, height: int, focal_scale: float = 1.0, **params):
        """``from_fov`` of the fisheyes: ``fx = fy = focal_scale * f`` with the equidistant focal ``f``,
        a centred principal point unless ``params`` gives ``cx``/``cy``, ``max_fov_deg = fov``; raises
        ValueError if the FoV is out of (0, 360] or beyond the model's invertible range."""
        _check_fov(cls.__name__, fov_deg, 0.0, 360.0, hi_inclusive=True)
        f = cls._equidistant_focal(fov_deg, width, height) * focal_scale
        cx, cy = centred(width, height)
        kw = {"cx": cx, "cy": cy, "max_fov_deg": fov_deg, **params}
        cam = cls(width=width, height=height, fx=f, fy=f, **kw)
        cam._check_fov_reachable(fov_deg)
        return cam

    def _check_fov_reachable(self, fov_deg: float) -> None:
        if math.radians(fov_deg) / 2.0 > self.theta_limit + 1e-9:
            raise ValueError(
                f"fov_deg={fov_deg} exceeds {self.model_name}'s invertible range "
                f"({math.degrees(2 * self.theta_limit):.2f} deg) for these parameters"
            )
