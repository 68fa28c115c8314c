"""Typed records of the scene folder's JSON files, with their one reader, validator and writer each.

- ``poses.json``: ``{"camera": <camera record>, "poses": [{"index", "room", "c2w"}, ...]}``, the
  panorama camera (:class:`CameraRecord`) and the poses (:class:`PoseRecord`);
- ``views.json`` (generation 1): ``{"format": VIEWS_FORMAT, "version": VIEWS_VERSION, "config": {...},
  "views": [...]}``, the direct views (:class:`ViewRecord`), grouped by pose, ascending;
- ``renders/<pppp>/views/<name>/camera.json``: ``{"camera": <camera record>, "c2w": 4x4}`` of one
  direct view (a :class:`CameraRecord` with its ``c2w``).

Every ``c2w`` is a camera-to-world 4x4 (OpenCV camera axes, world frame of the scene, metres;
docs/conventions.md); a camera record is ``lenscope.camera_models``' ``to_dict()``. A missing or
broken file raises UserError naming the file (and the field). The core package imports no other part
of the project, so a reader that checks camera records is handed the parser
(``lenscope.camera_models.camera_from_dict``) by its caller. The writers write the bytes the pipeline
always wrote (``lenscope.atomic.write_json``; floats in their shortest repr).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lenscope import scene_folder as sf
from lenscope.atomic import write_json
from lenscope.errors import UserError

#: views.json: format tag and version
VIEWS_FORMAT = "lenscope.views"
VIEWS_VERSION = 1
#: a direct view's kind -> the camera model it is rendered with
VIEW_MODELS = {"pinhole": "pinhole", "fisheye": "fisheye624"}
#: largest distance (m) between a direct view's optical centre and its pose's centre
VIEW_CENTRE_TOLERANCE = 1e-6
#: largest difference between the c2w of a view's camera.json and its views.json entry
VIEW_C2W_TOLERANCE = 1e-9
#: the step that writes each file (named in the error for a missing one)
WRITTEN_BY = {sf.SPEC: "spec", sf.MESH: "mesh", sf.POSES: "poses", sf.VIEWS: "views", sf.BLEND: "blend",
              sf.CAMERA: "groundtruth", sf.MANIFEST: "manifest"}

#: a camera-record parser (``camera_from_dict``): returns the model or raises on a bad record
CameraParser = Callable[[dict], Any]


@dataclass(frozen=True, eq=False)
class PoseRecord:
    """One panorama pose of ``poses.json``."""

    index: int  #: the pose's index (its folder ``renders/<iiii>``)
    room: int | None  #: id of the room holding its optical centre (-1: none; None: not recorded)
    c2w: np.ndarray  #: (4, 4) float64 camera-to-world

    def to_dict(self) -> dict:
        """The JSON entry of the pose."""
        return {"index": self.index, "room": self.room, "c2w": [[float(x) for x in row] for row in self.c2w]}


@dataclass(frozen=True, eq=False)
class CameraRecord:
    """A camera record: the panorama camera of ``poses.json`` (``c2w`` None) or a direct view's
    ``camera.json`` (with its camera-to-world ``c2w``)."""

    record: dict  #: the camera model's ``to_dict()``
    c2w: np.ndarray | None = None  #: (4, 4) float64 camera-to-world (camera.json only)

    @property
    def model(self) -> str:
        """The camera model's name (``record["model"]``)."""
        return str(self.record["model"])

    @property
    def width(self) -> int:
        """Image width, px."""
        return int(self.record["width"])

    @property
    def height(self) -> int:
        """Image height, px."""
        return int(self.record["height"])

    def to_dict(self) -> dict:
        """The ``camera.json`` document."""
        if self.c2w is None:
            raise ValueError("CameraRecord.to_dict: camera.json needs a c2w")
        return {"camera": self.record, "c2w": self.c2w.tolist()}


@dataclass(frozen=True, eq=False)
class ViewRecord:
    """One direct view of ``views.json``; ``px_per_deg``, ``fov_deg`` and ``angles_deg`` are the
    generator's notes of its draw (absent from hand-made scenes)."""

    pose: int  #: index of its pose (shares that pose's optical centre)
    name: str  #: its name within the pose (``pinhole0``, ``fisheye1``, ...)
    kind: str  #: "pinhole" or "fisheye"
    camera: dict  #: the camera record
    c2w: np.ndarray  #: (4, 4) float64 camera-to-world
    px_per_deg: float | None = None  #: angular resolution at the principal point, px/deg
    fov_deg: float | None = None  #: field of view, degrees
    angles_deg: dict | None = None  #: yaw, pitch and roll from its pose, degrees

    @property
    def dir(self) -> str:
        """The view's folder relative to the scene folder: ``renders/<pppp>/views/<name>``."""
        return sf.view_dir(self.pose, self.name)

    def to_dict(self) -> dict:
        """The JSON entry of the view."""
        out = {"pose": self.pose, "name": self.name, "kind": self.kind, "camera": self.camera,
               "c2w": self.c2w.tolist()}
        for key in ("px_per_deg", "fov_deg", "angles_deg"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        return out


# ------------------------------------------------------------------------------------- helpers
def missing_text(path: str | os.PathLike) -> str:
    """The one error text of a missing scene-folder file: ``<path>: missing (run the <step> step first)``."""
    step = WRITTEN_BY.get(Path(path).name)
    return f"{path}: missing (run the {step} step first)" if step else f"{path}: missing (run the earlier steps first)"


def _load(path: Path) -> Any:
    if not path.is_file():
        raise UserError(missing_text(path))
    try:
        return json.loads(path.read_text("utf-8"))
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: not readable JSON ({exc})") from None


def _matrix(value: Any, where: str) -> np.ndarray:
    try:
        m = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        m = np.zeros(0)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise UserError(f"{where} must be a finite 4x4 matrix")
    return m


def _camera(record: Any, where: Path, field: str, parse: CameraParser | None) -> None:
    """Check a camera record: with ``parse``, that it builds a camera model; without, its shape (a
    model name and a positive integer width and height)."""
    try:
        if parse is not None:
            parse(record)
        elif not (isinstance(record, dict) and isinstance(record.get("model"), str)
                  and all(_is_int(record.get(k)) and record[k] > 0 for k in ("width", "height"))):
            raise ValueError("needs a 'model' name and positive integer 'width' and 'height'")
    except Exception as exc:  # noqa: BLE001 - any malformed record is a user error here
        raise UserError(f"{where}: field {field!r}: not a camera record ({exc})") from None


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


# ------------------------------------------------------------------------------------- poses.json
def read_poses(folder: str | os.PathLike, parse_camera: CameraParser | None = None
               ) -> tuple[CameraRecord, list[PoseRecord]]:
    """The panorama camera and the poses of ``<folder>/poses.json``, checked; ``parse_camera`` also
    checks the camera record's intrinsics."""
    where = Path(folder) / sf.POSES
    doc = _load(where)
    if not isinstance(doc, dict) or not isinstance(doc.get("poses"), list) or not doc["poses"] or "camera" not in doc:
        raise UserError(f"{where}: needs fields 'camera' and a non-empty 'poses' list")
    _camera(doc["camera"], where, "camera", parse_camera)
    poses = []
    for i, p in enumerate(doc["poses"]):
        if not isinstance(p, dict):
            raise UserError(f"{where}: poses[{i}]: not an object")
        index, room = p.get("index", i), p.get("room")
        if not _is_int(index) or index < 0:
            raise UserError(f"{where}: poses[{i}].index must be a non-negative integer, got {index!r}")
        if room is not None and not _is_int(room):
            raise UserError(f"{where}: poses[{i}].room must be an integer, got {room!r}")
        poses.append(PoseRecord(index, room, _matrix(p.get("c2w"), f"{where}: poses[{i}].c2w")))
    return CameraRecord(doc["camera"]), poses


def pose_matrices(poses: Sequence[PoseRecord]) -> np.ndarray:
    """(K, 4, 4) float64 camera-to-world matrices of ``poses``, in order."""
    return np.array([p.c2w for p in poses], dtype=np.float64).reshape(-1, 4, 4)


def write_poses(folder: str | os.PathLike, camera: CameraRecord, poses: Sequence[PoseRecord]) -> Path:
    """Write ``<folder>/poses.json`` atomically; returns its path."""
    path = Path(folder) / sf.POSES
    write_json(path, {"camera": camera.record, "poses": [p.to_dict() for p in poses]})
    return path


# ------------------------------------------------------------------------------------- views.json
def read_views(folder: str | os.PathLike, poses: Sequence[PoseRecord], parse_camera: CameraParser
               ) -> list[ViewRecord]:
    """The direct views of ``<folder>/views.json``, each checked: its pose (an index of ``poses``),
    kind, camera record (of the kind's model), c2w (centred at its pose's centre), views grouped by
    pose ascending and no name twice in a pose."""
    where = Path(folder) / sf.VIEWS
    doc = _load(where)
    if not isinstance(doc, dict) or doc.get("format") != VIEWS_FORMAT or doc.get("version") != VIEWS_VERSION \
            or not isinstance(doc.get("views"), list):
        raise UserError(f"{where}: expected {{'format': {VIEWS_FORMAT!r}, 'version': {VIEWS_VERSION}, 'views': [...]}}")
    if not doc["views"]:
        raise UserError(f"{where}: field 'views' must be a non-empty list")
    position = {p.index: i for i, p in enumerate(poses)}
    views: list[ViewRecord] = []
    for i, v in enumerate(doc["views"]):
        at = f"{where}: views[{i}]"
        if not isinstance(v, dict):
            raise UserError(f"{at}: not an object")
        pose, name, kind = v.get("pose"), v.get("name"), v.get("kind")
        if not _is_int(pose) or pose not in position:
            raise UserError(f"{at}.pose: {pose!r} is not a pose index of {sf.POSES}")
        if not isinstance(name, str) or not name or "/" in name:
            raise UserError(f"{at}.name: {name!r} must be a non-empty folder name")
        if kind not in VIEW_MODELS:
            raise UserError(f"{at}.kind: {kind!r}, expected one of {sorted(VIEW_MODELS)}")
        _camera(v.get("camera"), where, f"views[{i}].camera", parse_camera)
        model = v["camera"]["model"]
        if model != VIEW_MODELS[kind]:
            raise UserError(f"{at}.camera: model {model!r}, a {kind} view needs {VIEW_MODELS[kind]!r}")
        c2w = _matrix(v.get("c2w"), f"{at}.c2w")
        centre = poses[position[pose]].c2w[:3, 3]
        if np.abs(c2w[:3, 3] - centre).max() > VIEW_CENTRE_TOLERANCE:
            raise UserError(f"{at}.c2w: optical centre {c2w[:3, 3].tolist()} is not its pose's centre {centre.tolist()}")
        if views and position[pose] < position[views[-1].pose]:
            raise UserError(f"{at}.pose: views must be grouped by pose ascending ({pose} after a later pose)")
        if any(w.pose == pose and w.name == name for w in views):
            raise UserError(f"{at}.name: {name!r} appears twice for pose {pose}")
        views.append(ViewRecord(pose, name, kind, v["camera"], c2w, v.get("px_per_deg"), v.get("fov_deg"),
                                v.get("angles_deg")))
    return views


def write_views(folder: str | os.PathLike, views: Sequence[ViewRecord], config: dict) -> Path:
    """Write ``<folder>/views.json`` atomically (``config``: the ViewConfig record); returns its path."""
    path = Path(folder) / sf.VIEWS
    write_json(path, {"format": VIEWS_FORMAT, "version": VIEWS_VERSION, "config": config,
                      "views": [v.to_dict() for v in views]})
    return path


# ------------------------------------------------------------------------------------- camera.json
def read_camera(view_folder: str | os.PathLike, parse_camera: CameraParser) -> CameraRecord:
    """The camera record and c2w of ``<view_folder>/camera.json``, checked."""
    where = Path(view_folder) / sf.CAMERA
    doc = _load(where)
    if not isinstance(doc, dict) or "camera" not in doc or "c2w" not in doc:
        raise UserError(f"{where}: needs fields 'camera' and 'c2w'")
    _camera(doc["camera"], where, "camera", parse_camera)
    return CameraRecord(doc["camera"], _matrix(doc["c2w"], f"{where}: field 'c2w'"))


def check_view_camera(folder: str | os.PathLike, view: ViewRecord, parse_camera: CameraParser) -> CameraRecord:
    """The ``camera.json`` of ``view`` (in scene folder ``folder``), which must hold the camera and the
    c2w of its views.json entry."""
    record = read_camera(Path(folder) / view.dir, parse_camera)
    where = Path(folder) / view.dir / sf.CAMERA
    if parse_camera(record.record) != parse_camera(view.camera):
        raise UserError(f"{where}: field 'camera' differs from {sf.VIEWS} (view {view.name} of pose {view.pose})")
    assert record.c2w is not None
    if np.abs(record.c2w - view.c2w).max() > VIEW_C2W_TOLERANCE:
        raise UserError(f"{where}: field 'c2w' differs from {sf.VIEWS} (view {view.name} of pose {view.pose})")
    return record


def write_camera(view_folder: str | os.PathLike, camera: CameraRecord) -> Path:
    """Write ``<view_folder>/camera.json`` atomically; returns its path."""
    path = Path(view_folder) / sf.CAMERA
    write_json(path, camera.to_dict())
    return path
