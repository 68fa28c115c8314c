"""One training tuple end to end: the paper's Algorithm 1 on one scene of a shard.

``make_tuple(reader, scene, rng, config, K=4, bucket=(h, w))`` plans a connected walk (aimed or
native), draws a camera per pose from the manifold, renders the views at 96 px from the
low-resolution levels (2x supersampled), checks the online covisibility graph (Eq. 1) and repairs
disconnected views (0.5, 0.8 and 1.0 of the remaining way, i.e. 0.5, 0.9 and 1.0 of the whole way,
the paper's appendix), redraws once when that fails and falls back to unaugmented full panoramas
after that; then renders the kept views at the target resolution with 2x supersampling, applies
the optics layer and resizes everything into the bucket. Everything random comes from ``rng``.

The per-view output contract (docs/tuples.md): ``img`` (3, h, w) normalised,
``aspect``, ``is_pano``, ``rays`` (h, w, 3), ``depth`` (h, w), ``mask`` (h, w), ``weights``
(h, w), ``cam_R`` (3, 3), ``cam_quat`` (4,), ``cam_t`` (3,) in the first view's frame, ``world_c2w``
(4, 4) in the scene's world frame, ``camera`` (the native camera record); the tuple's ``scale`` and sampling-log ``record`` come with them.
With ``TupleConfig.labels`` each view also holds those labels (:mod:`.resample.labels`): ``normal``
(h, w, 3) float32 in the view's OpenCV camera frame, ``semantic`` and ``instance`` (h, w) uint16
(nearest everywhere, the bucket resize included) and ``albedo`` (3, h, w) float32 scene-linear
(filtered like RGB, no optics).

Over 500 lines on purpose: Algorithm 1 end to end in one place (plan, resample, check, repair,
finish), so its order of random draws reads top to bottom.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lenscope.camera_models import Equirectangular
from lenscope.camera_models.manifold import (
    RECTILINEAR,
    CameraDraw,
    ManifoldConfig,
    at_resolution_floor,
    camera_rotation,
    sample_camera,
    with_resolution,
)
from lenscope.camera_models.rotations import look_at, matrix_to_quaternion
from lenscope.train.engine import _kernels
from lenscope.train.engine import buckets as bk
from lenscope.train.engine import weights_kernels as wk
from lenscope.train.engine.covis_online import CheckView
from lenscope.train.engine.optics import OpticsConfig, apply_optics
from lenscope.train.engine.pack_sources import resample_from_view, sharpest_cover
from lenscope.train.engine.repair import repair
from lenscope.train.engine.resample import Panorama, prepare_panorama, resample
from lenscope.train.engine.resample.labels import NEAREST, check_labels, pack_nearest, unpack_nearest
from lenscope.train.engine.tuple_plan import (
    TAU_FALLBACK,
    Plan,
    aim,
    connected_walk,
    gaze_direction,
    pick_surface_point,
    plan_tuple,
)

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)


@dataclass(frozen=True)
class TupleConfig:
    """Parameters of one tuple (defaults: the paper's Appendix B)."""

    long_side: int = 518  #: long side (px) of the final native views
    check_long_side: int = 96  #: long side (px) of the covisibility-check views
    check_level: int = 1  #: shard level the check renders from (1 = 1/4 resolution)
    final_level: int = 0  #: shard level the final views render from
    supersample: int = 2  #: supersampling factor of check and final renders (1 or 2)
    p_aimed: float = 0.55  #: probability of the aimed plan mode
    p_converge: float = 0.90  #: aimed: probability of converging on the common point
    edge: float = 0.25  #: online covisibility edge threshold of the connectivity test
    repair_fractions: tuple[float, ...] = (0.5, 0.8, 1.0)  #: repair steps, of the remaining way
    redraws: int = 1  #: full redraws of a rejected tuple before the fallback
    fallback_tau: float = TAU_FALLBACK  #: walk threshold of the unaugmented fallback
    step: int = 4  #: coarse-map lattice step (px of the native view; 8 px of its 2x grid) of the final views
    check_step: int = 4  #: coarse-map lattice step (px) of the 96 px check views
    resolution_floor: bool = True  #: no view finer (px/deg at the principal point) than its source
    #: first generation: a rectilinear manifold view inside a direct pinhole render of its pose is
    #: resampled from the sharpest such render (its px/deg the floor), else from the panorama
    pack_sources: bool = True
    direct_tuples: float = 0.0  #: probability that a tuple is made of direct views (first generation; Stage 1)
    direct_views: float = 0.0  #: probability that a resampled view's slot takes one of its pose's direct views
    direct_panoramas: float = 0.125  #: in a direct tuple, probability that a slot shows its pose's whole panorama
    #: target shares of a direct tuple's views by kind of render ({"pinhole": 5, "fisheye": 2}; normalised);
    #: None: the scene's own mix of direct views (a pack's five pinholes and two fisheyes)
    direct_mix: dict | None = None
    manifold: ManifoldConfig = field(default_factory=ManifoldConfig)  #: the camera manifold
    optics: OpticsConfig = field(default_factory=OpticsConfig)  #: the optics layer
    weight_clip: tuple[float, float] = (0.05, 20.0)  #: clip of the solid-angle weights
    #: (metres, fraction): a native view's pixel whose depth's second difference across it exceeds
    #: a + b * its depth is mixed (a silhouette, :func:`mixed_depth`) and leaves the mask; None keeps all
    mixed_depth: tuple[float, float] | None = (0.03, 0.04)
    #: per-pixel labels every view carries: any of "normal", "semantic", "instance", "albedo"
    #: (the shards must have them, :func:`require_labels`); () for none
    labels: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "labels", check_labels(self.labels))
        mix = self.direct_mix
        if mix is not None and (not isinstance(mix, dict) or not mix or any(
                isinstance(w, bool) or not isinstance(w, (int, float)) or w < 0 for w in mix.values())
                or sum(mix.values()) <= 0):
            raise ValueError(f"direct_mix: expected a table of non-negative shares per kind of view "
                             f"(e.g. {{pinhole = 5, fisheye = 2}}), got {mix!r}")


class PanoramaCache:
    """A byte-bounded LRU of prepared (padded) panoramas keyed by (reader, scene, pose, level, kinds)."""

    def __init__(self, capacity_bytes: int = 1 << 30):
        self.capacity = int(capacity_bytes)
        self.size = 0
        self._items: OrderedDict[tuple, Panorama] = OrderedDict()
        self._lock = threading.Lock()

    @staticmethod
    def _nbytes(p: Panorama) -> int:
        return sum(a.nbytes for a in (p.rgb, p.depth, p.packed, p.albedo) if a is not None)

    def get(self, reader: Any, scene: str, poses: list[int], level: int, rgb: bool,
            labels: tuple[str, ...] = ()) -> list[Panorama]:
        """Prepared panoramas of ``poses`` (RGB only when ``rgb``; depth and mask always; the
        ``labels`` named)."""
        rid = getattr(reader, "url", None) or getattr(reader, "name", None) or id(reader)
        labels = tuple(labels)
        keys = [(rid, scene, int(p), int(level), bool(rgb), *labels) for p in poses]
        out: dict[int, Panorama] = {}
        with self._lock:
            for i, k in enumerate(keys):
                if k in self._items:
                    self._items.move_to_end(k)
                    out[i] = self._items[k]
        missing = [i for i in range(len(keys)) if i not in out]
        if missing:
            mods = (("rgb", "depth", "mask") if rgb else ("depth", "mask")) + labels
            arr = reader.read(scene, [poses[i] for i in dict.fromkeys(missing)], mods, level=level)
            for j, i in enumerate(dict.fromkeys(missing)):
                p = prepare_panorama(arr["rgb"][j] if rgb else None, arr["depth"][j], arr["mask"][j],
                                     {n: arr[n][j] for n in labels})
                out[i] = p
                self._put(keys[i], p)
        return [out[i] for i in range(len(keys))]

    def _put(self, key: tuple, p: Panorama) -> None:
        n = self._nbytes(p)
        if n > self.capacity:
            return
        with self._lock:
            if key in self._items:
                return
            self._items[key] = p
            self.size += n
            while self.size > self.capacity:
                _, old = self._items.popitem(last=False)
                self.size -= self._nbytes(old)


class TupleRejected(Exception):
    """No connected tuple could be planned or repaired (the caller redraws or falls back)."""


class LabelsMissing(ValueError):
    """A scene lacks labels the tuple config asks for (its message names them and the scene)."""


def require_labels(reader: Any, scene: str, labels: tuple[str, ...]) -> None:
    """LabelsMissing unless ``reader``'s ``scene`` has every label in ``labels``
    (``reader.label_modalities``; a reader without it has none)."""
    if not labels:
        return
    fn = getattr(reader, "label_modalities", None)
    have = tuple(fn(scene)) if fn is not None else ()
    missing = [n for n in labels if n not in have]
    if missing:
        where = getattr(reader, "url", None) or getattr(reader, "name", None) or "the shard"
        raise LabelsMissing(f"scene {scene!r} of {where} has no {', '.join(missing)} labels "
                            f"(it has {', '.join(have) if have else 'none'})")


# -------------------------------------------------------------------------------- geometry helpers
def view_rotation(draw: CameraDraw, plan: Plan, pose_c2w: np.ndarray) -> np.ndarray:
    """Camera-to-world rotation of a drawn view: content rotation (full panoramas), the gaze rotation
    (aimed) or the panorama pose's orientation (native), times the draw's tilt and roll."""
    if draw.content_rotation is not None:
        return np.asarray(draw.content_rotation, dtype=np.float64)
    if plan.mode == "aimed":
        base = look_at(gaze_direction(plan, pose_c2w[:3, 3]))
    else:
        base = pose_c2w[:3, :3]
    return base @ camera_rotation(draw)


def azimuth_span_deg(rays: np.ndarray, valid: np.ndarray) -> float:
    """Azimuth span (degrees) of the middle row of a ray grid: 360 minus the largest circular gap."""
    row = rays.shape[0] // 2
    r = rays[row][valid[row]]
    if len(r) < 2:
        return 0.0
    az = np.sort(np.degrees(np.arctan2(r[:, 0], r[:, 2])))
    gaps = np.diff(np.concatenate([az, az[:1] + 360.0]))
    return float(360.0 - gaps.max())


def solid_angle_weights(rays: np.ndarray, valid: np.ndarray, clip: tuple[float, float] = (0.05, 20.0)) -> np.ndarray:
    """Eq. 2: |d_u r x d_v r| per pixel, normalised to mean 1 over all pixels, clipped.

    Derivatives are central differences where both neighbours are valid, one-sided next to the
    valid area's edge; pixels without a valid ray (outside a fisheye circle) get the lower clip.
    """
    if _kernels.AVAILABLE and rays.ndim == 3 and min(valid.shape) >= 2:  # two compiled passes, bit-identical
        area, good, n_good = wk.solid_angle_area(rays, valid)
        return wk.normalise_weights(area, good, clip) if n_good else np.ones(valid.shape, dtype=np.float32)
    r = np.asarray(rays, dtype=np.float32)
    v = np.asarray(valid, dtype=bool)

    def deriv(axis: int) -> np.ndarray:
        d = np.diff(r, axis=axis)
        if axis == 1:
            ok = v[:, 1:] & v[:, :-1]
            lo, hi = (slice(None), slice(None, -1)), (slice(None), slice(1, None))
        else:
            ok = v[1:] & v[:-1]
            lo, hi = (slice(None, -1), slice(None)), (slice(1, None), slice(None))
        d *= ok[..., None]
        acc = np.zeros_like(r)
        n = np.zeros(v.shape, dtype=np.float32)
        acc[lo] += d
        acc[hi] += d
        n[lo] += ok
        n[hi] += ok
        return acc / np.maximum(n, np.float32(1.0))[..., None]

    if v.all():
        # every neighbour valid: central differences inside, one-sided at the border, on
        # contiguous per-component planes (3, h, w)
        p = np.ascontiguousarray(r.transpose(2, 0, 1))
        a, b = np.gradient(p, axis=2), np.gradient(p, axis=1)
    else:
        a = np.ascontiguousarray(deriv(1).transpose(2, 0, 1))
        b = np.ascontiguousarray(deriv(0).transpose(2, 0, 1))
    cx = a[1] * b[2]
    cx -= a[2] * b[1]
    cy = a[2] * b[0]
    cy -= a[0] * b[2]
    cz = a[0] * b[1]
    cz -= a[1] * b[0]
    cx *= cx
    cy *= cy
    cz *= cz
    cx += cy
    cx += cz
    area = np.sqrt(cx, out=cx)
    good = v & (area > 0)
    if not good.any():
        return np.ones(v.shape, dtype=np.float32)
    if not good.all():
        area[~good] = 0.0
    w = area
    w *= np.float32(area.size / float(area.sum(dtype=np.float64)))
    if not good.all():
        w[~good] = np.float32(clip[0])
    return np.clip(w, *clip).astype(np.float32)


def relative_pose(R0: np.ndarray, t0: np.ndarray, R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``T_0^-1 T``: rotation and translation of a camera in the frame of camera 0."""
    return R0.T @ R, R0.T @ (t - t0)


# -------------------------------------------------------------------------------- direct views
def direct_draw(view: dict, index: int) -> CameraDraw:
    """A manifold-style draw of the scene's direct view ``index`` (its recorded camera, no tilt or roll
    of its own: its rotation is the view's); the record says ``"source": "direct"`` and names the view."""
    from lenscope.camera_models import camera_from_dict

    cam = camera_from_dict(view["camera"])
    cx0, cy0 = (cam.width / 2.0 - 0.5, cam.height / 2.0 - 0.5)
    model = view["camera"]["model"]
    shape = {} if model == "pinhole" else {**{f"c{i}": 0.0 for i in range(6)},
                                           **{n: 0.0 for n in ("p0", "p1", "s0", "s1", "s2", "s3")}}
    rec = {"model": model, "fov_deg": float(cam.fov_deg), "width": int(cam.width), "height": int(cam.height),
           "aspect": float(cam.width / cam.height),
           "pp_offset": [float((cam.cx - cx0) / cam.width), float((cam.cy - cy0) / cam.height)],
           "roll_deg": 0.0, "tilt_deg": 0.0, "tilt_azimuth_deg": 0.0, "params": cam.to_dict(), "shape": shape,
           "aimed": False, "content_rotation": None, "source": "direct", "view": view["name"],
           "view_index": int(index)}
    return CameraDraw(cam, 0.0, 0.0, 0.0, None, rec)


def read_direct(reader: Any, scene: str, view_indices: list[int], long_side: int,
                labels: tuple[str, ...] = ()) -> list[dict]:
    """Native arrays of direct views, scaled (area RGB, bilinear rays, nearest depth and mask) so that
    the long side is at most ``long_side``: ``rgb, rays, depth, mask, valid, camera`` as ``resample`` gives,
    and the ``labels`` named (world-frame normals; nearest, albedo bilinear at the pixel centres; 0 outside the valid area)."""
    from lenscope.camera_models import camera_from_dict

    meta = reader.views(scene)
    arrs = reader.read_views(scene, view_indices, ("rgb", "depth", "mask", "rays", *labels))
    out = []
    for j, vi in enumerate(view_indices):
        cam = camera_from_dict(meta[vi]["camera"])
        valid = np.asarray(cam.ray_grid()[1], dtype=bool)
        view = {"rgb": arrs["rgb"][j], "rays": arrs["rays"][j], "depth": arrs["depth"][j], "mask": arrs["mask"][j],
                "valid": valid}
        lab = {n: arrs[n][j] for n in labels}
        H, W = view["depth"].shape
        scale = long_side / max(H, W)
        if scale < 1.0:
            h, w = max(1, round(H * scale)), max(1, round(W * scale))
            view = bk.resize_view(view, h, w)
            lab = bk.resize_labels(lab, h, w)
            cam = cam.resized(w, h)
        for n, x in lab.items():
            view[n] = np.where(view["valid"][..., None] if x.ndim == 3 else view["valid"], x, 0).astype(x.dtype)
        out.append({**view, "camera": cam})
    return out


def _direct_plan(reader: Any, scene: str, rng: np.random.Generator, config: "TupleConfig", K: int) -> list[int] | None:
    """K direct views of distinct poses forming a connected walk on their offline covisibility at the
    fallback threshold, or None (no views, or no walk)."""
    views = reader.views(scene)
    if len(views) < K:
        return None
    cov = np.asarray(reader.view_covisibility(scene), dtype=np.float64)
    centres = np.array([np.asarray(v["c2w"], dtype=np.float64)[:3, 3] for v in views])
    groups, mix = direct_groups(views, config.direct_mix)
    return connected_walk(cov, centres, K, config.fallback_tau, rng, groups=groups, mix=mix)


def direct_groups(views: list[dict], direct_mix: dict | None) -> tuple[np.ndarray, np.ndarray]:
    """Each direct view's kind as a group label (kinds in sorted order) and the target share of each
    kind: ``direct_mix`` normalised, or the views' own counts (ValueError naming a kind the mix lacks
    or a share that is negative)."""
    kinds = sorted({str(v["kind"]) for v in views})
    groups = np.array([kinds.index(str(v["kind"])) for v in views], dtype=np.int64)
    if direct_mix is None:
        return groups, np.bincount(groups, minlength=len(kinds)).astype(np.float64)
    missing = [k for k in kinds if k not in direct_mix]
    if missing or any(float(w) < 0 for w in direct_mix.values()):
        raise ValueError(f"direct_mix: expected a non-negative share for each kind of view ({', '.join(kinds)}), "
                         f"got {direct_mix}")
    return groups, np.array([float(direct_mix[k]) for k in kinds])


# -------------------------------------------------------------------------------- the tuple
def panorama_draw(long_side: int, source: str | None = None) -> CameraDraw:
    """The unaugmented full panorama at ``long_side`` (the fallback's and the packs' panorama view)."""
    cam = Equirectangular(width=long_side, height=long_side // 2)
    rec = {"model": "equirectangular", "fov_deg": 360.0, "width": cam.width, "height": cam.height,
           "aspect": 2.0, "pp_offset": [0.0, 0.0], "roll_deg": 0.0, "tilt_deg": 0.0,
           "tilt_azimuth_deg": 0.0, "params": cam.to_dict(), "shape": {}, "aimed": False,
           "content_rotation": None}
    if source is not None:
        rec["source"] = source
    return CameraDraw(cam, 0.0, 0.0, 0.0, None, rec)


def check_view(pano_low: Panorama, draw: CameraDraw, R_view: np.ndarray, pose: np.ndarray,
               config: TupleConfig) -> CheckView:
    """The 96 px check render (``config.check_long_side``) of ``draw`` from the low-resolution
    panorama of the pose ``pose`` (camera-to-world 4x4, metres), the view's camera-to-world rotation
    ``R_view``."""
    d96 = with_resolution(draw, config.check_long_side)
    R = pose[:3, :3].T @ R_view
    # the paper's check: 96 px, 2x supersampled depth/mask (valid-aware reduction, no blending)
    out = resample(pano_low, d96.camera, R, supersample=config.supersample, step=config.check_step, with_rays=True,
                   depth_mode="supersample")
    return CheckView(d96.camera, out["rays"], out["depth"], out["mask"], R_view, pose[:3, 3].copy())


def _attempt(reader, scene, rng, config, K, poses, cov, cache) -> dict | None:
    centres = poses[:, :3, 3]
    plan = plan_tuple(cov, centres, K, rng, p_aimed=config.p_aimed)
    if plan is None:
        return None
    if plan.mode == "aimed":
        low = cache.get(reader, scene, [plan.poses[0]], config.check_level, rgb=False)[0]
        dep = low.depth[1:-1, 1:-1]
        cam = Equirectangular(width=low.width, height=low.height)
        target = pick_surface_point(dep, dep > 0, cam, poses[plan.poses[0]], rng)
        if target is None:
            plan.mode = "native"
        else:
            aim(plan, target, centres, rng, p_converge=config.p_converge)
    aimed = plan.mode == "aimed"
    pano_floor = reader.metadata(scene)["width"] / 360.0
    pack_views = reader.views(scene) if config.pack_sources else []
    packs = any(v["kind"] == "pinhole" for v in pack_views)
    # with pinhole packs the floor waits for the source, chosen once the draws are final
    floor = pano_floor if config.resolution_floor and not packs else None
    draws = [sample_camera(rng, aimed=aimed, long_side=config.long_side, config=config.manifold, max_px_per_deg=floor)
             for _ in range(K)]
    rots = [view_rotation(d, plan, poses[k]) for d, k in zip(draws, plan.poses)]
    if config.direct_views > 0:
        views = reader.views(scene)
        for i, k in enumerate(plan.poses):
            own = [j for j, v in enumerate(views) if v["pose"] == k]
            if own and rng.random() < config.direct_views:
                j = own[int(rng.integers(len(own)))]
                v = views[j]
                draws[i] = direct_draw(v, j)
                rots[i] = np.asarray(v["c2w"], dtype=np.float64)[:3, :3]
    lows = cache.get(reader, scene, plan.poses, config.check_level, rgb=False)
    checks = [check_view(lows[i], draws[i], rots[i], poses[k], config) for i, k in enumerate(plan.poses)]
    def rerender(i: int, draw: CameraDraw) -> CheckView:
        rots[i] = view_rotation(draw, plan, poses[plan.poses[i]])
        return check_view(lows[i], draw, rots[i], poses[plan.poses[i]], config)

    ok, c, steps, draws, checks = repair(checks, draws, rerender, config.repair_fractions, config.edge, config.manifold)
    if not ok:
        return None
    if packs:
        draws = [draw if draw.record.get("source") else
                 pack_source(pack_views, k, draw, rots[i], pano_floor, config.resolution_floor)
                 for i, (draw, k) in enumerate(zip(draws, plan.poses))]
    return {"plan": plan, "draws": draws, "rots": rots, "cov": c, "repair": steps}


def pack_source(views: list[dict], pose: int, draw: CameraDraw, R_view: np.ndarray, pano_px_per_deg: float,
                floor: bool = True) -> CameraDraw:
    """A rectilinear manifold draw of pose ``pose`` (world rotation ``R_view``) with its
    first-generation source: the sharpest direct pinhole render of the pose that covers it and is
    sharper than the panorama (``pano_px_per_deg``), the record's ``source`` "pack", ``view`` its name
    and ``view_index``; else the panorama. With ``floor`` the source's px/deg is the resolution floor."""
    j, ppd = None, pano_px_per_deg
    if draw.record["model"] in RECTILINEAR:
        own = [i for i, v in enumerate(views) if v["pose"] == pose]
        hit = sharpest_cover(draw.camera, R_view, [views[i] for i in own], pano_px_per_deg)
        if hit is not None:
            j, ppd = own[hit[0]], hit[1]
    out = at_resolution_floor(draw, ppd) if floor else draw
    if j is not None:
        out.record.update(source="pack", view=views[j]["name"], view_index=int(j))
    return out


def _fallback(reader, scene, rng, config, K, poses, cov, cache) -> dict:
    centres = poses[:, :3, 3]
    walk = connected_walk(cov, centres, K, config.fallback_tau, rng)
    how = "walk"
    if walk is None:
        # per-pose greedy: grow from a random pose by the most covisible remaining pose
        how = "greedy"
        P = len(poses)
        walk = [int(rng.integers(P))]
        while len(walk) < min(K, P):
            rest = [p for p in range(P) if p not in walk
                    and np.all(np.linalg.norm(centres[walk] - centres[p], axis=-1) > 1e-3)]
            if not rest:
                break
            score = cov[np.ix_(walk, rest)].max(0)
            walk.append(int(rest[int(np.argmax(score))]))
        while len(walk) < K:  # fewer distinct poses than K: repeat (logged)
            walk.append(walk[len(walk) % max(1, len(walk))])
    plan = Plan(poses=walk, mode="fallback", tau=config.fallback_tau, tries=[how])
    draws = [panorama_draw(config.long_side) for _ in range(K)]
    rots = [poses[k][:3, :3].copy() for k in walk]
    c = cov[np.ix_(walk, walk)].astype(np.float64)
    return {"plan": plan, "draws": draws, "rots": rots, "cov": c, "repair": [0] * K}


def mixed_depth(depth: np.ndarray, mask: np.ndarray, tol_m: float, tol_rel: float) -> np.ndarray:
    """(h, w) bool: valid pixels at a depth discontinuity (``depth`` (h, w) radial metres, ``mask``
    (h, w)): where the second difference of depth across the pixel, along x or along y over three
    valid pixels, exceeds ``tol_m + tol_rel * depth``. A step between two pixels marks both (away
    from the image border); a smooth surface (a plane seen at any angle short of grazing) marks none.

    Depth is looked up at the nearest source pixel and resized by the nearest pixel, so a pixel next
    to a silhouette may carry the other surface's depth: these are the pixels that could."""
    if depth.shape != mask.shape or depth.ndim != 2:
        raise ValueError(f"depth and mask: expected matching (h, w), got {depth.shape} and {mask.shape}")
    d = np.asarray(depth, dtype=np.float32)
    m = np.asarray(mask, dtype=bool)
    tol = np.float32(tol_m) + np.float32(tol_rel) * d
    out = np.zeros(d.shape, dtype=bool)
    # along x: pixels 1..w-2 with both neighbours valid
    ok = m[:, :-2] & m[:, 1:-1] & m[:, 2:]
    out[:, 1:-1] |= ok & (np.abs(d[:, :-2] - 2 * d[:, 1:-1] + d[:, 2:]) > tol[:, 1:-1])
    ok = m[:-2] & m[1:-1] & m[2:]
    out[1:-1] |= ok & (np.abs(d[:-2] - 2 * d[1:-1] + d[2:]) > tol[1:-1])
    return out & m


def finalise_view(native: dict, bucket: tuple[int, int] | None, rng: np.random.Generator,
                  config: TupleConfig, R_c2w: np.ndarray | None = None) -> dict:
    """Optics on the native view, then the bucket resize and the per-view contract arrays; the
    labels of ``config.labels`` (the nearest ones ``packed``, world-frame normals) turned into the
    camera frame of the view's camera-to-world rotation ``R_c2w`` (None: left in the world frame)."""
    cam = native["camera"]
    H, W = native["rgb"].shape[:2]
    span = azimuth_span_deg(native["rays"], native["valid"])
    is_pano = span > 350.0
    srgb, optics_rec = apply_optics(native["rgb"], native["rays"], native["mask"], rng, config.optics, is_pano=is_pano)
    depth, mask = native["depth"], native["mask"]
    if config.mixed_depth is not None:
        mixed = mixed_depth(depth, mask, *config.mixed_depth)
        if mixed.any():
            mask = mask & ~mixed
            depth = np.where(mask, depth, np.float32(0.0))
    view = {"rgb": srgb, "rays": native["rays"], "depth": depth, "mask": mask, "valid": native["valid"]}
    h, w = bucket if bucket is not None else (H, W)
    view = bk.resize_view(view, h, w)
    labels = {}
    nearest = [n for n in config.labels if n in NEAREST]
    if nearest:
        packed = native["packed"] if "packed" in native else pack_nearest({n: native[n] for n in nearest})
        labels = unpack_nearest(bk.resize_labels({"packed": packed}, h, w)["packed"], nearest, R_c2w)
    if "albedo" in config.labels:
        alb = native["albedo"]
        if alb.shape[:2] != (h, w):
            alb = bk.resize_rgb(alb, h, w)
        labels["albedo"] = np.ascontiguousarray(alb.transpose(2, 0, 1))  # one copy: channels first
    if _kernels.AVAILABLE:
        img = wk.normalise_chw(view["rgb"], IMAGENET_MEAN, IMAGENET_STD)
    else:
        img = np.ascontiguousarray(((view["rgb"] - IMAGENET_MEAN) / IMAGENET_STD).transpose(2, 0, 1), dtype=np.float32)
    return {
        "img": img,
        "aspect": float(math.log(2.0) if is_pano else math.log(W / H)),
        "is_pano": bool(is_pano),
        "rays": view["rays"],
        "depth": view["depth"],
        "mask": view["mask"],
        "weights": solid_angle_weights(view["rays"], view["valid"], config.weight_clip),
        "camera": cam.to_dict(),
        "optics": optics_rec,
        "azimuth_span_deg": span,
        **labels,
    }


def make_tuple(reader: Any, scene: str, rng: np.random.Generator, config: TupleConfig = TupleConfig(),
               K: int = 4, bucket: tuple[int, int] | list[tuple[int, int]] | None = None,
               cache: PanoramaCache | None = None) -> tuple[list[dict], dict]:
    """One tuple of ``K`` views of ``scene``: ``(views, record)``.

    ``views`` follow the per-view contract (module docstring) resized to ``bucket`` (h, w), or view
    ``i`` to ``bucket[i]`` when ``bucket`` is a list of K shapes (per-view buckets), or kept at native
    size when None; ``record`` is the tuple's sampling-log entry and holds ``"scale"`` (metres).
    """
    if not 2 <= K <= 8:
        raise ValueError(f"K must be in [2, 8], got {K}")
    per_view = bucket is not None and isinstance(bucket[0], (tuple, list))
    shapes = [tuple(b) for b in bucket] if per_view else [bucket] * K
    if per_view and len(shapes) != K:
        raise ValueError(f"per-view buckets: expected {K} shapes, got {len(shapes)}")
    for b in shapes:
        if b is not None and (b[0] % 14 or b[1] % 14):
            raise ValueError(f"bucket sides must be multiples of 14, got {b}")
    cache = cache if cache is not None else PanoramaCache(256 << 20)
    labels = config.labels
    require_labels(reader, scene, labels)
    meta = reader.metadata(scene)
    poses = np.array([p["c2w"] for p in meta["poses"]], dtype=np.float64)
    cov = np.asarray(reader.covisibility(scene), dtype=np.float64)
    res, attempts = None, 0
    direct = config.direct_tuples > 0 and rng.random() < config.direct_tuples
    walk = _direct_plan(reader, scene, rng, config, K) if direct else None
    if walk is not None:
        res = _direct_tuple(reader, scene, walk, poses, rng, config)
    else:
        for attempts in range(1, config.redraws + 2):
            res = _attempt(reader, scene, rng, config, K, poses, cov, cache)
            if res is not None:
                break
    fallback = res is None
    if fallback:
        res = _fallback(reader, scene, rng, config, K, poses, cov, cache)
    plan, draws, rots = res["plan"], res["draws"], res["rots"]
    sources = [d.record.get("source") or ("fallback" if fallback else "resampled") for d in draws]
    direct_ids = [d.record["view_index"] for d, src in zip(draws, sources) if src == "direct"]
    directs = iter(read_direct(reader, scene, direct_ids, config.long_side, labels) if direct_ids else [])
    resampled = [i for i, src in enumerate(sources) if src not in ("direct", "pack")]
    his = dict(zip(resampled, cache.get(reader, scene, [plan.poses[i] for i in resampled], config.final_level,
                                        rgb=True, labels=labels)))
    natives = []
    for i, k in enumerate(plan.poses):
        if sources[i] == "direct":
            natives.append(next(directs))
            continue
        if sources[i] == "pack":
            natives.append(pack_view(reader, scene, draws[i], rots[i], config))
            continue
        R = poses[k][:3, :3].T @ rots[i]
        out = resample(his[i], draws[i].camera, R, supersample=config.supersample, step=config.step, with_rays=True,
                       pack_labels=True)
        out["camera"] = draws[i].camera
        natives.append(out)
    R0, t0 = rots[0], poses[plan.poses[0]][:3, 3]
    views, rel = [], []
    for i, k in enumerate(plan.poses):
        v = finalise_view(natives[i], shapes[i], rng, config, R_c2w=rots[i])  # normals: world -> camera frame
        rel.append(relative_pose(R0, t0, rots[i], poses[k][:3, 3]))
        v.update(view_pose(*rel[-1]))
        v["world_c2w"] = np.block([[rots[i], poses[k][:3, 3:4]], [np.zeros((1, 3)), np.ones((1, 1))]])
        views.append(v)
    scale = tuple_scale(views, rel)
    record = {
        "scene": scene, "poses": [int(k) for k in plan.poses], "mode": plan.mode, "K": K,
        "tau": plan.tau, "converge": bool(plan.converge) if plan.mode == "aimed" else None,
        "attempts": attempts, "fallback": fallback, "tries": plan.tries,
        "covisibility": np.round(res["cov"], 4).tolist(), "scale": scale,
        "bucket": None if bucket is None else ([list(b) for b in shapes] if per_view else list(bucket)),
        "views": [_view_record(draws[i], res["repair"][i], views[i], sources[i]) for i in range(K)],
    }
    return views, record


def pack_view(reader: Any, scene: str, draw: CameraDraw, R_view: np.ndarray, config: TupleConfig) -> dict:
    """The native view of a draw whose source is a direct pinhole render (``pack_source``), resampled
    from that render's full-resolution arrays (world rotation ``R_view`` of the view)."""
    from lenscope.camera_models import camera_from_dict

    j = int(draw.record["view_index"])
    v = reader.views(scene)[j]
    arr = reader.read_views(scene, [j], ("rgb", "depth", "mask", *config.labels))
    R_s = np.asarray(v["c2w"], dtype=np.float64)[:3, :3]
    out = resample_from_view(arr["rgb"][0], arr["depth"][0], arr["mask"][0], camera_from_dict(v["camera"]),
                             draw.camera, R_s.T @ R_view, supersample=config.supersample,
                             labels={n: arr[n][0] for n in config.labels})
    out["camera"] = draw.camera
    return out


def view_pose(R: np.ndarray, t: np.ndarray) -> dict[str, np.ndarray]:
    """A view's pose in the tuple's frame (camera-to-world rotation ``R`` (3, 3), translation ``t`` (3,),
    metres): ``cam_R``, ``cam_quat`` (w, x, y, z with w >= 0) and ``cam_t``, float32."""
    q = np.asarray(matrix_to_quaternion(R), dtype=np.float64)
    return {"cam_R": R.astype(np.float32), "cam_quat": (q if q[0] >= 0 else -q).astype(np.float32),
            "cam_t": t.astype(np.float32)}


def tuple_scale(views: list[dict], poses: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """The tuple's metric scale: the mean distance to the origin (the first view's centre) of every
    valid world point ``R d r + t`` of its views (``poses``: float64 ``(R, t)`` of each view in the
    tuple's frame), metres; 1 when no pixel is valid."""
    pts_sum, pts_n = 0.0, 0
    for v, (R, t) in zip(views, poses):
        m = v["mask"]
        # |R d r + t| = sqrt(d^2 + 2 d <r, R^T t> + |t|^2) for unit r: no per-pixel 3-vectors
        d = v["depth"]
        a = (R.T @ t).astype(np.float32)
        r = v["rays"]
        if _kernels.AVAILABLE:  # the same float32 values in one pass, summed by numpy as below
            dist = wk.centre_distances(r, d, m, a, np.float32(t @ t))
        else:
            q = r[..., 0] * a[0] + r[..., 1] * a[1] + r[..., 2] * a[2]
            n2 = d * (d + np.float32(2.0) * q) + np.float32(t @ t)
            dist = np.sqrt(np.maximum(n2[m], np.float32(0.0)))
        pts_sum += float(dist.sum(dtype=np.float64))
        pts_n += int(dist.size)
    return pts_sum / pts_n if pts_n else 1.0


def _direct_tuple(reader: Any, scene: str, walk: list[int], poses: np.ndarray, rng: np.random.Generator,
                  config: TupleConfig) -> dict:
    """The plan of a tuple of direct views ``walk`` (indices into the scene's views); a slot shows its
    pose's whole panorama instead with probability ``config.direct_panoramas`` (the pack's eighth render)."""
    views = reader.views(scene)
    cov = np.asarray(reader.view_covisibility(scene), dtype=np.float64)
    plan = Plan(poses=[int(views[j]["pose"]) for j in walk], mode="direct", tau=config.fallback_tau, tries=["direct"])
    draws = [direct_draw(views[j], j) for j in walk]
    rots = [np.asarray(views[j]["c2w"], dtype=np.float64)[:3, :3] for j in walk]
    for i, k in enumerate(plan.poses):
        if rng.random() < config.direct_panoramas:
            draws[i], rots[i] = panorama_draw(config.long_side, "panorama"), poses[k][:3, :3].copy()
    return {"plan": plan, "draws": draws, "rots": rots, "cov": cov[np.ix_(walk, walk)], "repair": [0] * len(walk)}


def _view_record(draw: CameraDraw, repair_steps: int, view: dict, source: str) -> dict:
    r = draw.record
    return {
        "source": source, "view": r.get("view"),
        "model": r["model"], "fov_deg": float(r["fov_deg"]), "roll_deg": float(r["roll_deg"]),
        "tilt_deg": float(r["tilt_deg"]), "pp_offset": [float(x) for x in r["pp_offset"]],
        "aspect": float(r["width"] / r["height"]), "width": int(r["width"]), "height": int(r["height"]),
        "repair_steps": int(repair_steps), "is_pano": bool(view["is_pano"]),
        "resolution_floor": r.get("resolution_floor"),
        "optics": {k: (round(float(x), 6) if np.ndim(x) == 0 else [round(float(y), 6) for y in np.ravel(x)])
                   for k, x in view["optics"].items()},
    }
