"""The scene folder's typed records (lenscope.scene_records): one reader, one error text per file,
writers that give the bytes the pipeline always wrote."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lenscope import scene_folder as sf
from lenscope.atomic import dumps_json
from lenscope.camera_models import Equirectangular, Fisheye624, Pinhole, camera_from_dict
from lenscope.errors import UserError
from lenscope.scene_records import (
    CameraRecord,
    PoseRecord,
    ViewRecord,
    check_view_camera,
    pose_matrices,
    read_camera,
    read_poses,
    read_views,
    write_camera,
    write_poses,
    write_views,
)

PANORAMA = Equirectangular(width=64, height=32).to_dict()


def _pose(k: int) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
    m[:3, 3] = [0.1 + k / 3.0, 0.7, 1.3 + 1e-17 * k]
    return m


def _poses() -> list[PoseRecord]:
    return [PoseRecord(k, k % 2, _pose(k)) for k in range(3)]


def _views() -> list[ViewRecord]:
    cams = [("pinhole0", "pinhole", Pinhole.from_fov(80.0, 40, 30)), ("fisheye0", "fisheye", Fisheye624.from_fov(180.0, 32, 32))]
    out = []
    for k in range(2):
        for name, kind, cam in cams:
            out.append(ViewRecord(k, name, kind, cam.to_dict(), np.round(_pose(k), 12), px_per_deg=21.5, fov_deg=80.0,
                                  angles_deg={"yaw": 1.0, "pitch": 0.0, "roll": 0.0}))
    return out


def _edit(path: Path, edit) -> None:
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))


def test_poses_round_trip_gives_the_same_bytes(tmp_path) -> None:
    path = write_poses(tmp_path, CameraRecord(PANORAMA), _poses())
    # the bytes of the document as the pipeline has always written it
    legacy = {"camera": PANORAMA, "poses": [{"index": p.index, "room": p.room,
                                             "c2w": [[float(x) for x in row] for row in p.c2w]} for p in _poses()]}
    assert path.read_bytes() == dumps_json(legacy).encode("utf-8")
    camera, poses = read_poses(tmp_path, camera_from_dict)
    assert (camera.model, camera.width, camera.height) == ("equirectangular", 64, 32)
    assert pose_matrices(poses).tobytes() == pose_matrices(_poses()).tobytes()
    write_poses(tmp_path / "again", camera, poses)
    assert (tmp_path / "again" / sf.POSES).read_bytes() == path.read_bytes()


def test_views_and_camera_round_trip_give_the_same_bytes(tmp_path) -> None:
    write_poses(tmp_path, CameraRecord(PANORAMA), _poses())
    config = {"pinhole": 1, "fisheye": 1}
    path = write_views(tmp_path, _views(), config)
    legacy = {"format": "lenscope.views", "version": 1, "config": config, "views": [
        {"pose": v.pose, "name": v.name, "kind": v.kind, "camera": v.camera, "c2w": v.c2w.tolist(),
         "px_per_deg": v.px_per_deg, "fov_deg": v.fov_deg, "angles_deg": v.angles_deg} for v in _views()]}
    assert path.read_bytes() == dumps_json(legacy).encode("utf-8")
    views = read_views(tmp_path, read_poses(tmp_path)[1], camera_from_dict)
    write_views(tmp_path / "again", views, config)
    assert (tmp_path / "again" / sf.VIEWS).read_bytes() == path.read_bytes()
    v = views[1]
    cam = write_camera(tmp_path / v.dir, CameraRecord(v.camera, v.c2w))
    assert cam.read_bytes() == dumps_json({"camera": v.camera, "c2w": v.c2w.tolist()}).encode("utf-8")
    back = check_view_camera(tmp_path, v, camera_from_dict)
    assert back.record == v.camera and np.array_equal(back.c2w, v.c2w)


def test_a_hand_made_view_has_no_draw_notes(tmp_path) -> None:
    write_poses(tmp_path, CameraRecord(PANORAMA), _poses())
    bare = ViewRecord(0, "pinhole0", "pinhole", Pinhole.from_fov(60.0, 16, 16).to_dict(), _pose(0))
    write_views(tmp_path, [bare], {})
    entry = json.loads((tmp_path / sf.VIEWS).read_text())["views"][0]
    assert sorted(entry) == ["c2w", "camera", "kind", "name", "pose"]
    assert read_views(tmp_path, _poses(), camera_from_dict)[0].fov_deg is None


def _spoil(path, edit) -> None:
    """Break a record file: None deletes it, a string replaces its text, a callable edits its JSON."""
    if edit is None:
        path.unlink()
    elif isinstance(edit, str):
        path.write_text(edit)
    else:
        _edit(path, edit)


@pytest.mark.parametrize("edit, message", [
    (None, r"poses\.json: missing \(run the poses step first\)"),
    ("{ not json", r"poses\.json: not readable JSON"),
    ("[]", r"poses\.json: needs fields 'camera' and a non-empty 'poses' list"),
    (lambda d: d.update(poses=[]), "non-empty 'poses' list"),
    (lambda d: d["poses"][1].update(c2w=[[1, 0], [0, 1]]), r"poses\[1\]\.c2w must be a finite 4x4 matrix"),
    (lambda d: d["poses"][2]["c2w"][0].__setitem__(0, None), r"poses\[2\]\.c2w must be a finite 4x4 matrix"),
    (lambda d: d["poses"][0].update(index="zero"), r"poses\[0\]\.index must be a non-negative integer"),
    (lambda d: d["poses"].__setitem__(1, 7), r"poses\[1\]: not an object"),
    (lambda d: d.update(camera={"model": "nope", "width": 4, "height": 2}), "field 'camera': not a camera record"),
])
def test_bad_poses_json_names_the_file_and_field(tmp_path, edit, message) -> None:
    path = write_poses(tmp_path, CameraRecord(PANORAMA), _poses())
    _spoil(path, edit)
    with pytest.raises(UserError, match=message) as err:
        read_poses(tmp_path, camera_from_dict)
    assert str(tmp_path / sf.POSES) in str(err.value) and "\n" not in str(err.value)


def test_the_camera_record_is_checked_for_its_shape_without_a_parser(tmp_path) -> None:
    path = write_poses(tmp_path, CameraRecord(PANORAMA), _poses())
    _edit(path, lambda d: d["camera"].pop("width"))
    with pytest.raises(UserError, match="field 'camera': not a camera record"):
        read_poses(tmp_path)


@pytest.mark.parametrize("edit, message", [
    (None, r"views\.json: missing \(run the views step first\)"),
    ("]", r"views\.json: not readable JSON"),
    (lambda d: d.update(format="other"), r"views\.json: expected \{'format': 'lenscope.views', 'version': 1"),
    (lambda d: d.update(views=[]), r"views\.json: field 'views' must be a non-empty list"),
    (lambda d: d["views"][1].update(kind="sphere"), r"views\[1\]\.kind: 'sphere'"),
    (lambda d: d["views"][1].update(kind="pinhole"), r"views\[1\]\.camera: model 'fisheye624', a pinhole view"),
    (lambda d: d["views"][0].update(pose=9), r"views\[0\]\.pose: 9 is not a pose index of poses\.json"),
    (lambda d: d["views"][0].update(camera={"model": "pinhole"}), r"field 'views\[0\]\.camera': not a camera record"),
    (lambda d: d["views"][2]["c2w"][0].__setitem__(3, 5.0), r"views\[2\]\.c2w: optical centre"),
    (lambda d: d["views"][3].update(c2w=[1, 2]), r"views\[3\]\.c2w must be a finite 4x4 matrix"),
    (lambda d: d.update(views=d["views"][::-1]), r"views\[2\]\.pose: views must be grouped by pose ascending"),
    (lambda d: d["views"][1].update(name="pinhole0", kind="pinhole", camera=d["views"][0]["camera"]),
     r"views\[1\]\.name: 'pinhole0' appears twice"),
])
def test_bad_views_json_names_the_file_and_field(tmp_path, edit, message) -> None:
    write_poses(tmp_path, CameraRecord(PANORAMA), _poses())
    path = write_views(tmp_path, _views(), {})
    _spoil(path, edit)
    with pytest.raises(UserError, match=message) as err:
        read_views(tmp_path, _poses(), camera_from_dict)
    assert str(tmp_path / sf.VIEWS) in str(err.value)


@pytest.mark.parametrize("edit, message", [
    (None, r"camera\.json: missing \(run the groundtruth step first\)"),
    ("{", r"camera\.json: not readable JSON"),
    (lambda d: d.pop("c2w"), r"camera\.json: needs fields 'camera' and 'c2w'"),
    (lambda d: d.update(c2w=[[0.0] * 4] * 3), r"camera\.json: field 'c2w' must be a finite 4x4 matrix"),
    (lambda d: d["camera"].update(fx=d["camera"]["fx"] + 1.0), r"camera\.json: field 'camera' differs from views\.json"),
    (lambda d: d["c2w"][0].__setitem__(0, 0.5), r"camera\.json: field 'c2w' differs from views\.json"),
])
def test_bad_camera_json_names_the_file_and_field(tmp_path, edit, message) -> None:
    view = _views()[0]
    path = write_camera(tmp_path / view.dir, CameraRecord(view.camera, view.c2w))
    _spoil(path, edit)
    with pytest.raises(UserError, match=message) as err:
        check_view_camera(tmp_path, view, camera_from_dict)
    assert str(path) in str(err.value)
    if edit is None:
        with pytest.raises(UserError, match="missing"):
            read_camera(tmp_path / view.dir, camera_from_dict)
