"""Real test data on a local disk: Stanford 2D-3D-Semantics (2D3DS) panorama tuples.

The layout as the dataset ships it (README of github.com/alexsax/2D-3D-Semantics)::

    ROOT/area_<n>/pano/rgb/camera_<uuid>_<room>_frame_equirectangular_domain_rgb.png
    ROOT/area_<n>/pano/depth/camera_<uuid>_<room>_frame_equirectangular_domain_depth.png
    ROOT/area_<n>/pano/pose/camera_<uuid>_<room>_frame_equirectangular_domain_pose.json

(``ROOT`` may also be one ``area_<n>`` folder.) A panorama's *name* is its file name up to
``_rgb.png``; its *uuid* (unique across areas) and *room* (``office_24``, ``conferenceRoom_1``, ...)
are read from that name. Panoramas without their depth or pose file are left out.

Conversion to docs/conventions.md:

* depth: 16-bit PNG, ``value / 512`` metres, 65535 (and 0) = no depth (mask 0, depth 0). For the
  panoramas 2D3DS stores the distance from the camera centre, which is the project's radial depth;
  no conversion beyond the unit.
* rays: the equirectangular formula of docs/conventions.md on the panorama's own pixel grid,
  rotated by :data:`PANO_AXES` into the camera frame of ``camera_rt_matrix``, which is read with
  OpenCV axes (x right, y down, z forward), as 2D3DS's Blender export writes its perspective
  cameras. ``PANO_AXES`` (identity) is that reading; it is an assumption about the panoramas that
  this code cannot check without the data, and :func:`global_xyz_residual` measures it on a folder
  that has the ``global_xyz`` images.
* poses: ``camera_rt_matrix`` is world-to-camera 3x4 ``[R | t]``; the camera-to-world 4x4 is its
  inverse, in 2D3DS's world frame (Z up, metres). Its centre must equal ``camera_location`` within
  :data:`LOCATION_TOLERANCE_M` and ``R`` must be a rotation, else the pose file is refused.

Tuples come from a tuple file (JSON ``{"tuples": [{"id": "...", "views": [NAME_OR_UUID, ...]}]}``,
``id`` optional) or, without one, per room: the panoramas of one room of one area, sorted by name,
2-13 views per tuple (a room of more than 13 is cut into the fewest near-equal runs of at most 13;
a room with one panorama gives none).
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lenscope.errors import UserError

log = logging.getLogger(__name__)

DEPTH_UNIT_M = 1.0 / 512.0
DEPTH_INVALID = 65535
#: a pose file's camera centre (inverse of camera_rt_matrix) must match camera_location this closely
LOCATION_TOLERANCE_M = 0.01
#: rotation from the panorama's ray frame (the project's equirectangular formula) to the camera frame
#: of camera_rt_matrix (OpenCV axes)
PANO_AXES = np.eye(3)
MIN_VIEWS, MAX_VIEWS = 2, 13
_NAME = re.compile(r"^camera_(?P<uuid>[0-9A-Za-z]+)_+(?P<room>.+?)_+frame_(?P<frame>.+?)_+domain$")
_ID = re.compile(r"^[A-Za-z0-9_.-]+$")


@dataclass(frozen=True)
class RealView:
    """One 2D3DS panorama: its files and where it is."""

    name: str  #: file name up to ``_rgb.png``
    uuid: str
    area: str  #: ``area_<n>``
    room: str | None  #: ``<roomType>_<n>``; None when the name does not follow 2D3DS's pattern
    rgb: Path
    depth: Path
    pose: Path


@dataclass(frozen=True, eq=False)
class RealTuple:
    """Panoramas evaluated together; ``c2w`` (N, 4, 4): camera-to-world poses (OpenCV camera axes,
    2D3DS world frame, metres) read from the pose files."""

    id: str
    views: tuple[RealView, ...]
    c2w: np.ndarray


def _pano_dirs(root: Path) -> list[Path]:
    """The ``pano`` folders of ``root`` (a dataset folder of ``area_*`` or one area), sorted."""
    dirs = sorted(p.parent for p in root.glob("area_*/pano/rgb") if p.is_dir())
    if (root / "pano" / "rgb").is_dir():
        dirs.append(root / "pano")
    return dirs


def scan_2d3ds(root: str | Path) -> list[RealView]:
    """Every panorama under ``root`` with its RGB, depth and pose files, sorted by area and name."""
    root = Path(root)
    views = []
    for pano in _pano_dirs(root):
        area = pano.parent.name
        for rgb in sorted(pano.glob("rgb/*_rgb.png")):
            name = rgb.name[: -len("_rgb.png")]
            depth, pose = pano / "depth" / f"{name}_depth.png", pano / "pose" / f"{name}_pose.json"
            if not (depth.is_file() and pose.is_file()):
                log.warning("2D3DS: %s has no %s; left out", rgb, "depth" if not depth.is_file() else "pose")
                continue
            m = _NAME.match(name)
            views.append(RealView(name, m["uuid"] if m else name, area, m["room"] if m else None, rgb, depth, pose))
    return views


def read_2d3ds_pose(path: str | Path) -> np.ndarray:
    """Camera-to-world 4x4 (OpenCV camera axes, 2D3DS world, metres) of a 2D3DS pose file:
    the inverse of its ``camera_rt_matrix``, checked against its ``camera_location``."""
    from lenscope.cli_checks import read_json

    path = Path(path)
    doc = read_json(path, dict, "pose file")
    try:
        rt = np.array(doc["camera_rt_matrix"], dtype=np.float64)
    except KeyError:
        raise UserError(f"{path}: missing field 'camera_rt_matrix'") from None
    except (TypeError, ValueError):
        raise UserError(f"{path}: camera_rt_matrix: expected a 3x4 matrix of numbers") from None
    if rt.shape == (4, 4):
        rt = rt[:3]
    if rt.shape != (3, 4) or not np.all(np.isfinite(rt)):
        raise UserError(f"{path}: camera_rt_matrix: expected a finite 3x4 matrix, got shape {rt.shape}")
    r, t = rt[:, :3], rt[:, 3]
    if np.abs(r @ r.T - np.eye(3)).max() > 1e-4 or np.linalg.det(r) < 0:
        raise UserError(f"{path}: camera_rt_matrix: the 3x3 part is not a rotation")
    c2w = np.eye(4)
    c2w[:3, :3], c2w[:3, 3] = r.T, -r.T @ t
    if "camera_location" in doc:
        try:
            loc = np.array(doc["camera_location"], dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            raise UserError(f"{path}: camera_location: expected 3 numbers") from None
        if not np.linalg.norm(loc - c2w[:3, 3]) <= LOCATION_TOLERANCE_M:
            raise UserError(f"{path}: camera_location {loc.tolist()} is not the centre of camera_rt_matrix "
                            f"({c2w[:3, 3].round(4).tolist()})")
    return c2w


def read_2d3ds_depth(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Radial depth (H, W) float32 in metres and validity (H, W) of a 2D3DS 16-bit depth PNG
    (``value / 512``; 65535 and 0 invalid, depth 0 there)."""
    import cv2

    path = Path(path)
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise UserError(f"{path}: not a readable PNG")
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise UserError(f"{path}: expected a single-channel 16-bit depth PNG, got {raw.dtype} with shape {raw.shape}")
    valid = (raw != DEPTH_INVALID) & (raw != 0)
    return np.where(valid, raw.astype(np.float32) * np.float32(DEPTH_UNIT_M), np.float32(0.0)), valid


def check_image_header(path: Path, what: str, modes: tuple[str, ...]) -> tuple[int, int]:
    """(width, height) of a PNG whose header says it is one of ``modes`` (PIL modes); UserError else.
    Reads the header only."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            fmt, mode, size = im.format, im.mode, im.size
    except (OSError, UnidentifiedImageError):
        raise UserError(f"{path}: not a readable {what}") from None
    if fmt != "PNG" or mode not in modes:
        raise UserError(f"{path}: expected a {what}, got a {fmt} image of mode {mode}")
    return size


def nearest_indices(src: int, dst: int) -> np.ndarray:
    """For a grid of ``dst`` pixels over the extent of ``src`` pixels, the source pixel under each
    target pixel centre: ``floor((i + 0.5) src / dst)`` (pixel centres at integers)."""
    return np.minimum(((np.arange(dst) + 0.5) * src / dst).astype(np.int64), src - 1)


def panorama_points(depth: np.ndarray, valid: np.ndarray, grid: tuple[int, int] | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points (h, w, 3) (OpenCV axes, metres) and validity (h, w) of an equirectangular
    panorama's radial depth (H, W), on the grid (h, w) (default its own): each target pixel takes the
    source pixel under its centre (nearest neighbour), with that source pixel's exact ray, so every
    point is a measured one."""
    from lenscope.camera_models import Equirectangular

    big_h, big_w = depth.shape
    h, w = grid or (big_h, big_w)
    rows, cols = nearest_indices(big_h, h), nearest_indices(big_w, w)
    pix = np.stack(np.broadcast_arrays(cols[None, :], rows[:, None]), -1).astype(np.float64)
    rays, _ = Equirectangular(width=big_w, height=big_h).unproject(pix)
    d = depth[rows][:, cols].astype(np.float64)
    v = valid[rows][:, cols]
    pts = np.where(v[..., None], d[..., None] * (rays @ PANO_AXES.T), 0.0)
    return pts, v


def tuple_ground_truth(t: RealTuple, grid: tuple[int, int] | None = None) -> dict[str, np.ndarray]:
    """Ground truth of a tuple in view 0's frame: ``c2w`` (N, 4, 4) metres, ``points`` (N, h, w, 3)
    float32 metres, ``valid`` (N, h, w), on ``grid`` (default each panorama's own, which must then
    agree)."""
    ref = np.linalg.inv(t.c2w[0])
    c2w = ref @ t.c2w
    points, valid = [], []
    for view, pose in zip(t.views, c2w):
        depth, ok = read_2d3ds_depth(view.depth)
        cam, v = panorama_points(depth, ok, grid)
        if points and cam.shape != points[0].shape:
            raise UserError(f"{view.depth}: {cam.shape[1]}x{cam.shape[0]} differs from the first view's grid")
        points.append((cam @ pose[:3, :3].T + pose[:3, 3]).astype(np.float32))
        valid.append(v)
    return {"c2w": c2w, "points": np.stack(points), "valid": np.stack(valid)}


def global_xyz_residual(view: RealView, c2w: np.ndarray, grid: tuple[int, int] = (128, 256)) -> float | None:
    """Median distance (metres) between the world points this module makes of a panorama (depth,
    rays, ``c2w`` world pose) and 2D3DS's own ``pano/global_xyz/<name>_global_xyz.exr`` on ``grid``
    (pixels valid in both; the EXR's (0, 0, 0) is no data). None when the folder has no such file or
    it cannot be read as three channels (X, Y, Z or R, G, B; logged). Centimetres mean the
    conventions here match the data; metres mean :data:`PANO_AXES` or the pose reading do not."""
    from lenscope.shards.exr import read_exr

    path = view.depth.parent.parent / "global_xyz" / f"{view.name}_global_xyz.exr"
    if not path.is_file():
        return None
    try:
        channels = read_exr(path)
    except Exception as exc:  # a diagnostic: an unreadable file is reported, not fatal
        log.warning("2D3DS: %s: cannot read (%s)", path, exc)
        return None
    names = [c for c in ("X", "Y", "Z") if c in channels] or [c for c in ("R", "G", "B") if c in channels]
    if len(names) != 3:
        log.warning("2D3DS: %s: expected channels X, Y, Z or R, G, B, got %s", path, sorted(channels))
        return None
    first = channels[names[0]]
    rows, cols = nearest_indices(first.shape[0], grid[0]), nearest_indices(first.shape[1], grid[1])
    ref = np.stack([channels[c][rows][:, cols] for c in names], -1).astype(np.float64)
    depth, ok = read_2d3ds_depth(view.depth)
    cam, v = panorama_points(depth, ok, grid)
    world = cam @ c2w[:3, :3].T + c2w[:3, 3]
    both = v & (np.abs(ref).sum(-1) > 0)
    if not both.any():
        return None
    return float(np.median(np.linalg.norm(world[both] - ref[both], axis=-1)))


def room_tuples(views: list[RealView]) -> list[tuple[str, list[RealView]]]:
    """``(id, views)`` per room of each area: the room's panoramas sorted by name, cut into the fewest
    near-equal runs of at most :data:`MAX_VIEWS` (id ``<area>_<room>``, or ``..._part<k>`` when cut);
    rooms with fewer than :data:`MIN_VIEWS` panoramas and names without a room are left out."""
    rooms: dict[tuple[str, str], list[RealView]] = {}
    for v in views:
        if v.room is not None:
            rooms.setdefault((v.area, v.room), []).append(v)
    out = []
    for (area, room), members in sorted(rooms.items()):
        if len(members) < MIN_VIEWS:
            continue
        members = sorted(members, key=lambda v: v.name)
        parts = math.ceil(len(members) / MAX_VIEWS)
        bounds = np.linspace(0, len(members), parts + 1).round().astype(int)
        for k in range(parts):
            tid = f"{area}_{room}" if parts == 1 else f"{area}_{room}_part{k + 1}"
            out.append((tid, members[bounds[k]:bounds[k + 1]]))
    return out


def file_tuples(views: list[RealView], path: str | Path) -> list[tuple[str, list[RealView]]]:
    """``(id, views)`` of a tuple file ``{"tuples": [{"id": ..., "views": [NAME_OR_UUID, ...]}]}``
    (``id`` optional: ``tuple_<kkk>``); UserError naming the file and the entry for anything else."""
    from lenscope.cli_checks import read_json

    path = Path(path)
    doc = read_json(path, dict, "tuple file")
    entries = doc.get("tuples")
    if not isinstance(entries, list) or not entries:
        raise UserError(f"{path}: tuples: expected a non-empty list")
    by_key: dict[str, list[RealView]] = {}
    for v in views:
        for key in dict.fromkeys((v.name, v.uuid)):
            by_key.setdefault(key, []).append(v)
    out, seen = [], set()
    for k, e in enumerate(entries):
        where = f"{path}: tuples[{k}]"
        if not isinstance(e, dict) or not isinstance(e.get("views"), list) or not e["views"]:
            raise UserError(f"{where}: expected an object with a non-empty list 'views'")
        tid = e.get("id", f"tuple_{k:03d}")
        if not isinstance(tid, str) or not _ID.match(tid):
            raise UserError(f"{where}: id must be letters, digits, '_', '.' or '-', got {tid!r}")
        if tid in seen:
            raise UserError(f"{where}: id {tid!r} given twice")
        seen.add(tid)
        members = []
        for name in e["views"]:
            found = by_key.get(name) if isinstance(name, str) else None
            if not found:
                raise UserError(f"{where}: no panorama {name!r} with RGB, depth and pose files under the data folder")
            if len(found) > 1:
                raise UserError(f"{where}: {name!r} names {len(found)} panoramas")
            members.append(found[0])
        out.append((tid, members))
    return out


def load_2d3ds_tuples(root: str | Path, tuples_file: str | Path | None = None) -> list[RealTuple]:
    """The tuples of a local 2D3DS folder (module docstring: layout, conventions, tuples), poses read
    and the depth and RGB files' headers checked; UserError naming the file for bad input."""
    from lenscope.cli_checks import existing_dir

    root = existing_dir(root, "2D3DS folder")
    views = scan_2d3ds(root)
    if not views:
        raise UserError(f"{root}: no 2D3DS panoramas (expected area_<n>/pano/rgb/*_rgb.png with pano/depth and "
                        "pano/pose beside)")
    chosen = file_tuples(views, tuples_file) if tuples_file is not None else room_tuples(views)
    if not chosen:
        raise UserError(f"{root}: no room has {MIN_VIEWS} or more panoramas; name tuples with a tuple file")
    tuples = []
    for tid, members in chosen:
        for v in members:
            check_image_header(v.depth, "16-bit depth PNG", ("I;16", "I;16B", "I;16L", "I"))
            check_image_header(v.rgb, "RGB PNG", ("RGB", "RGBA", "L", "LA", "P", "I;16", "I"))
        c2w = np.stack([read_2d3ds_pose(v.pose) for v in members])
        tuples.append(RealTuple(tid, tuple(members), c2w))
    return tuples


def tuple_file_doc(tuples: list[RealTuple]) -> dict:
    """The tuple file (a JSON document) that names ``tuples`` by panorama name."""
    return {"tuples": [{"id": t.id, "views": [v.name for v in t.views]} for t in tuples]}
