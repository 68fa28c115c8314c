"""Format version 3: the direct views of generation-1 scenes (members, metadata, rays, covisibility,
reader, verify) and the reading of version-2 shards."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
from old_shards import rewrite_as_version

from lenscope.atomic import write_json
from lenscope.camera_models import Fisheye624, Pinhole, camera_from_dict
from lenscope.cli import main
from lenscope.errors import IntegrityError, UserError
from lenscope.shards import format as fmt
from lenscope.shards.covisibility import points_seen_by_view, sample_view_points, view_covisibility
from lenscope.shards.exr import read_exr, write_exr
from lenscope.shards.inspect import summary
from lenscope.shards.reader import ShardReader
from lenscope.shards.verify import check_covisibility, verify_shard
from lenscope.shards.writer import write_shard

from synthetic_scenes import make_scene_dir, render_view, rooms_mesh, yaw_pose

SCENE = "scene-v"
N_POSES = 2
N_VIEWS = 3 * N_POSES  # two pinholes and a fisheye per pose (synthetic_scenes.view_cameras)


def _mask(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im) > 127


def _view_dir(scene_dir: Path, view: dict) -> Path:
    return scene_dir / "renders" / f"{view['pose']:04d}" / "views" / view["name"]


@pytest.fixture(scope="module")
def g1(tmp_path_factory) -> tuple[Path, Path]:
    """A generation-1 scene directory (zstd sources: copied as they are) and its shard."""
    root = tmp_path_factory.mktemp("g1")
    d = make_scene_dir(root, SCENE, width=64, height=32, n_poses=N_POSES, seed=7, views=True, exr_compression="zstd")
    info = write_shard([d], root / "v.tar")
    assert (info.copied, info.encoded) == (2 * N_POSES + 2 * N_VIEWS, 0)  # rgb and depth; every ray is analytic
    return d, info.path


def test_layout_index_and_metadata(g1) -> None:
    d, shard = g1
    index = json.loads(Path(str(shard) + fmt.SIDECAR_SUFFIX).read_text())
    assert index["version"] == fmt.VERSION == 4
    names = [e["name"] for e in index["members"]]
    assert names[:3] == [f"{SCENE}.meta.json", f"{SCENE}.covisibility.npy", f"{SCENE}.view_covisibility.npy"]
    first_view = next(i for i, e in enumerate(index["members"]) if e["view"] is not None)
    assert all(e["view"] is None for e in index["members"][:first_view])
    assert all(e["view"] is not None and e["level"] == 0 for e in index["members"][first_view:])
    assert names[first_view - 1] == f"{SCENE}.{N_POSES - 1:04d}.mask.png"  # after the panoramas' level 0
    assert f"{SCENE}.0001.fisheye0.depth.exr" in names and not any(n.endswith("rays.exr") for n in names)
    doc = json.loads((d / "views.json").read_text())
    r = ShardReader(shard)
    meta = r.metadata(SCENE)
    assert meta["generation"] == r.generation(SCENE) == 1
    views = r.views(SCENE)
    assert [(v["index"], v["pose"], v["name"], v["kind"]) for v in views] == \
        [(i, v["pose"], v["name"], v["kind"]) for i, v in enumerate(doc["views"])]
    for v, src in zip(views, doc["views"]):
        assert v["camera"] == src["camera"] and v["c2w"] == src["c2w"] and v["rays_analytic"]
        cam = camera_from_dict(v["camera"])
        assert (v["width"], v["height"]) == (cam.width, cam.height)
    assert {(v["width"], v["height"]) for v in views} == {(40, 30), (36, 27), (32, 32)}
    views[0]["name"] = "changed"  # a copy: the reader's metadata is unaffected
    assert r.views(SCENE)[0]["name"] == "pinhole0"


def test_round_trip_is_exact(g1) -> None:
    d, shard = g1
    r = ShardReader(shard)
    views = r.views(SCENE)
    out = r.read_views(SCENE, list(range(N_VIEWS))[::-1], ("rgb", "depth", "mask", "rays"))
    for j, v in enumerate(views[::-1]):
        vd = _view_dir(d, v)
        rgb, rays = read_exr(vd / "rgb.exr"), read_exr(vd / "rays.exr")
        h, w = v["height"], v["width"]
        assert out["rgb"][j].shape == (h, w, 3) and out["rgb"][j].dtype == np.float32
        np.testing.assert_array_equal(out["rgb"][j], np.stack([rgb[c] for c in "RGB"], -1).astype(np.float32))
        np.testing.assert_array_equal(out["depth"][j], read_exr(vd / "depth.exr")["Z"])
        assert out["mask"][j].dtype == bool
        np.testing.assert_array_equal(out["mask"][j], _mask(vd / "mask.png"))
        grid, valid = camera_from_dict(v["camera"]).ray_grid()
        np.testing.assert_array_equal(out["rays"][j], grid.astype(np.float32))  # analytic: from the model
        stored = np.stack([rays[c] for c in "XYZ"], -1)
        assert np.abs(out["rays"][j][valid] - stored[valid]).max() <= 1e-6
        # a conforming source is the member's bytes
        e = r._entry(SCENE, "depth", v["pose"], 0, v["name"])
        assert bytes(r.fetch_bytes([e])[0]) == (vd / "depth.exr").read_bytes()
    fisheye = next(j for j, v in enumerate(views) if v["kind"] == "fisheye")
    valid = camera_from_dict(views[fisheye]["camera"]).ray_grid()[1]
    m = r.read_views(SCENE, [fisheye], ("mask", "depth"))
    assert not valid.all() and not m["mask"][0][~valid].any() and not m["depth"][0][~valid].any()


def test_reads_are_cached_and_checked(g1, tmp_path) -> None:
    _, shard = g1
    r = ShardReader(shard)
    first = r.read_views(SCENE, [1, 4], ("depth", "rgb"))
    reads = r.range_reads
    again = r.read_views(SCENE, [1, 4], ("depth", "rgb"))
    assert r.range_reads == reads  # from the cache
    again["depth"][0][:] = -1  # the caller's copy
    np.testing.assert_array_equal(r.read_views(SCENE, [1], ("depth",))["depth"][0], first["depth"][0])
    with pytest.raises(ValueError, match="indices"):
        r.read_views(SCENE, [N_VIEWS])
    with pytest.raises(ValueError, match="modalities"):
        r.read_views(SCENE, [0], ("normals",))
    # a flipped byte in a view member: the read names the member, verify reports it
    bad = tmp_path / "bad.tar"
    shutil.copyfile(shard, bad)
    shutil.copyfile(str(shard) + fmt.SIDECAR_SUFFIX, str(bad) + fmt.SIDECAR_SUFFIX)
    name = f"{SCENE}.0001.fisheye0.depth.exr"
    e = next(e for e in r.members(SCENE) if e["name"] == name)
    with open(bad, "r+b") as f:
        f.seek(e["offset"] + e["length"] // 2)
        b = f.read(1)
        f.seek(e["offset"] + e["length"] // 2)
        f.write(bytes([b[0] ^ 0x10]))
    with pytest.raises(IntegrityError, match=name.replace(".", r"\.") + ".*xxh3_128"):
        ShardReader(bad).read_views(SCENE, [5], ("depth",))
    ShardReader(bad).read_views(SCENE, [4], ("depth",))  # the other views read
    problems = verify_shard(bad)
    assert problems and all(name in str(p) for p in problems)
    assert verify_shard(shard) == []


def test_stored_rays_only_where_not_analytic(g1, tmp_path) -> None:
    d = shutil.copytree(g1[0], tmp_path / SCENE)
    views = json.loads((d / "views.json").read_text())["views"]
    # pinhole1 of pose 1: rays turned by 1 degree about the camera y axis -> not analytic, stored
    turned = _view_dir(d, views[4])
    ch = read_exr(turned / "rays.exr")
    a = np.deg2rad(1.0)
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    rays = np.stack([ch[c] for c in "XYZ"], -1).astype(np.float64) @ rot.T
    write_exr(turned / "rays.exr", {c: rays[..., i].astype(np.float32) for i, c in enumerate("XYZ")})
    # fisheye0 of pose 0: garbage outside the image circle only -> still analytic
    fish = _view_dir(d, views[2])
    valid = camera_from_dict(views[2]["camera"]).ray_grid()[1]
    ch = read_exr(fish / "rays.exr")
    write_exr(fish / "rays.exr", {c: np.where(valid, ch[c], np.float32(7.0)) for c in "XYZ"})
    info = write_shard([d], tmp_path / "x.tar")
    r = ShardReader(info.path)
    meta_views = r.views(SCENE)
    assert [v["rays_analytic"] for v in meta_views] == [True, True, True, True, False, True]
    assert meta_views[4]["rays_max_abs_error"] is None and meta_views[2]["rays_max_abs_error"] <= 1e-6
    rays_members = [e["name"] for e in r.members(SCENE) if e["kind"] == "rays"]
    assert rays_members == [f"{SCENE}.0001.pinhole1.rays.exr"]
    got = r.read_views(SCENE, [4, 2], ("rays",))["rays"]
    np.testing.assert_array_equal(got[0], rays.astype(np.float32))
    np.testing.assert_array_equal(got[1], camera_from_dict(views[2]["camera"]).ray_grid()[0].astype(np.float32))
    assert verify_shard(info.path) == []


def test_zip_sources_give_the_same_shard(g1, tmp_path) -> None:
    d = make_scene_dir(tmp_path / "zip", SCENE, width=64, height=32, n_poses=N_POSES, seed=7, views=True,
                       exr_compression="zip")
    info = write_shard([d], tmp_path / "zip.tar")
    assert (info.copied, info.encoded) == (0, 2 * N_POSES + 2 * N_VIEWS)
    assert info.path.read_bytes() == g1[1].read_bytes()


def test_same_inputs_same_bytes(g1, tmp_path) -> None:
    d, shard = g1
    again = write_shard([d], tmp_path / "again.tar")
    assert again.path.read_bytes() == shard.read_bytes()
    assert Path(str(again.path) + fmt.SIDECAR_SUFFIX).read_bytes() == Path(str(shard) + fmt.SIDECAR_SUFFIX).read_bytes()


def test_writer_covisibility_is_the_function_of_the_read_arrays(g1) -> None:
    r = ShardReader(g1[1])
    views = r.views(SCENE)
    got = r.read_views(SCENE, range(N_VIEWS), ("depth", "mask", "rays"))
    cov = view_covisibility(got["depth"], got["mask"], got["rays"], [np.array(v["c2w"]) for v in views],
                            [v["camera"] for v in views], seed=7)
    stored = r.view_covisibility(SCENE)
    np.testing.assert_array_equal(stored, cov)
    assert stored.dtype == np.float32 and check_covisibility(stored, N_VIEWS) is None
    assert stored[~np.eye(N_VIEWS, dtype=bool)].max() > 0.05  # views of one pose overlap
    reads = r.range_reads
    r.view_covisibility(SCENE)
    assert r.range_reads == reads  # cached


def _brute_force(depths, masks, rays, c2ws, cameras, samples, seed, tolerance=0.05, relative=0.03) -> np.ndarray:
    """The view covisibility of docs/shard_format.md, one point and one view at a time."""
    v_count = len(depths)
    directed = np.zeros((v_count, v_count))
    for a in range(v_count):
        valid = np.flatnonzero(masks[a] & (depths[a] > 0))
        if valid.size > samples:
            rng = np.random.default_rng(np.random.SeedSequence([seed, 0x76696577, a]))
            valid = valid[np.sort(rng.choice(valid.size, samples, replace=False))]
        for flat in valid:
            j, i = divmod(int(flat), depths[a].shape[1])
            p = c2ws[a][:3, :3] @ (float(depths[a][j, i]) * rays[a][j, i].astype(np.float64)) + c2ws[a][:3, 3]
            for b in range(v_count):
                local = c2ws[b][:3, :3].T @ (p - c2ws[b][:3, 3])
                pix, ok = cameras[b].project(local)
                u, v = int(np.floor(pix[0] + 0.5)), int(np.floor(pix[1] + 0.5))
                if not ok or not (0 <= u < cameras[b].width and 0 <= v < cameras[b].height) or not masks[b][v, u]:
                    continue
                s = float(np.linalg.norm(local))
                if abs(s - float(depths[b][v, u])) <= max(tolerance, relative * s):
                    directed[a, b] += 1.0 / valid.size
    cov = np.minimum(directed, directed.T)
    np.fill_diagonal(cov, 1.0)
    return cov


def test_view_covisibility_against_a_brute_force_loop(g1) -> None:
    r = ShardReader(g1[1])
    views = r.views(SCENE)
    got = r.read_views(SCENE, range(N_VIEWS), ("depth", "mask", "rays"))
    c2ws = [np.array(v["c2w"]) for v in views]
    cameras = [camera_from_dict(v["camera"]) for v in views]
    fast = view_covisibility(got["depth"], got["mask"], got["rays"], c2ws, cameras, samples=48, seed=3)
    slow = _brute_force(got["depth"], got["mask"], got["rays"], c2ws, cameras, samples=48, seed=3)
    assert np.abs(fast - slow).max() <= 1.0 / 48 + 1e-6  # at most a point on a rounding edge
    assert np.abs(fast - slow).mean() < 1e-3 and (fast == fast.T).all() and (np.diag(fast) == 1).all()
    again = view_covisibility(got["depth"], got["mask"], got["rays"], c2ws, cameras, samples=48, seed=3)
    np.testing.assert_array_equal(again, fast)  # deterministic


def test_a_view_sees_itself_and_not_its_back() -> None:
    vertices, faces, face_solid = rooms_mesh(6.0, 4.0, 2.6, furniture=True)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    rng = np.random.default_rng(0)
    albedo = np.full((len(faces), 3), 0.5)
    light = np.array([3.0, 2.0, 2.4])
    front = yaw_pose([3.0, 2.0, 1.4], 20.0)
    back = yaw_pose([3.0, 2.0, 1.4], 200.0)
    pin = Pinhole.from_fov(90.0, 40, 30)
    fish = Fisheye624.from_fov(180.0, 32, 32)
    arrays = {}
    for key, c2w, cam in (("front", front, pin), ("back", back, pin), ("fish", front, fish)):
        rgb, depth, mask, rays = render_view(mesh, face_solid, c2w, cam, rng, albedo, light)
        arrays[key] = (depth, mask, rays, c2w, cam)
    order = ["front", "front", "back", "fish"]
    cols = list(zip(*(arrays[k] for k in order)))
    cov = view_covisibility(*cols, samples=256)
    assert cov[0, 1] == 1.0  # the same view twice: every point is seen
    assert cov[0, 2] == 0.0 and cov[1, 2] == 0.0  # opposite directions: nothing in common
    assert 0.1 < cov[0, 3] < 1.0  # the front view inside the fisheye's half sphere, which sees more
    depth, mask, rays, c2w, cam = arrays["front"]
    pts = sample_view_points(depth, mask, rays, c2w, 0, samples=100)
    assert pts.shape == (100, 3) and points_seen_by_view(pts, depth, mask, c2w, cam).all()
    # no valid pixel: cov 0 both ways, diagonal still 1
    empty = view_covisibility([depth, np.zeros_like(depth)], [mask, np.zeros_like(mask)], [rays, rays], [c2w, c2w],
                              [cam, cam])
    np.testing.assert_array_equal(empty, [[1, 0], [0, 1]])


def _as_version_2(src: Path, dst: Path, monkeypatch) -> None:
    """Rewrite a version-3 shard without views as the version-2 writer wrote it: the same members, with
    version 2 in the metadata and the index, no metadata 'views'/'generation', no index 'view' fields."""
    def _member(e: dict) -> None:
        assert e.pop("view") is None

    def _meta(m: dict) -> dict:
        assert m.pop("generation") == 2 and m.pop("views") == []
        return m

    rewrite_as_version(src, dst, 2, monkeypatch, member=_member, meta=_meta)


def test_version_2_shards_are_still_read(shard_path, tmp_path, monkeypatch) -> None:
    old = tmp_path / "v2.tar"
    _as_version_2(shard_path, old, monkeypatch)
    assert fmt.VERSION == 4
    ref, r = ShardReader(shard_path), ShardReader(old)
    assert r.index["version"] == 2 and r.scenes() == ref.scenes()
    for scene in r.scenes():
        assert r.views(scene) == [] and r.generation(scene) == 2
        assert r.view_covisibility(scene).shape == (0, 0)
        np.testing.assert_array_equal(r.covisibility(scene), ref.covisibility(scene))
        for level in (0, 2):
            got = r.read(scene, [0, 1], ("rgb", "depth", "mask", "rays"), level=level)
            want = ref.read(scene, [0, 1], ("rgb", "depth", "mask", "rays"), level=level)
            for k in want:
                np.testing.assert_array_equal(got[k], want[k])
    assert verify_shard(old) == []
    Path(str(old) + fmt.SIDECAR_SUFFIX).unlink()  # the tail index says version 2 too
    assert ShardReader(old).index["version"] == 2
    # versions 1 and 5 are refused
    for version in (1, 5):
        index = json.loads(Path(str(shard_path) + fmt.SIDECAR_SUFFIX).read_text())
        index["version"] = version
        del index[fmt.INDEX_CHECKSUM]
        bad = tmp_path / f"v{version}.tar"
        shutil.copyfile(shard_path, bad)
        Path(str(bad) + fmt.SIDECAR_SUFFIX).write_bytes(fmt.encode_index(index))
        with pytest.raises(IntegrityError, match=f"version {version}"):
            ShardReader(bad)


def test_generation_2_scenes_have_no_views(shard_path) -> None:
    r = ShardReader(shard_path)
    assert r.generation("scene-a") == 2 and r.views("scene-a") == [] and r.metadata("scene-a")["views"] == []
    assert all(e["view"] is None for e in r.members())
    assert not any(e["kind"] == "view_covisibility" for e in r.members())


def _edit_json(path: Path, edit) -> None:
    doc = json.loads(path.read_text())
    edit(doc)
    write_json(path, doc)


def test_bad_view_inputs_are_user_errors_naming_the_file(g1, tmp_path) -> None:
    src = g1[0]
    views = json.loads((src / "views.json").read_text())["views"]

    def fails(edit, match: str) -> None:
        d = tmp_path / SCENE
        if d.exists():
            shutil.rmtree(d)
        shutil.copytree(src, d)
        edit(d)
        with pytest.raises(UserError, match=match):
            write_shard([d], tmp_path / "out" / "x.tar")
        assert not (tmp_path / "out").exists() or list((tmp_path / "out").iterdir()) == []

    cam_json = f"0001/views/{views[3]['name']}/camera.json"

    def other_fx(d):
        _edit_json(d / "renders" / "0001" / "views" / views[3]["name"] / "camera.json",
                   lambda doc: doc["camera"].update(fx=doc["camera"]["fx"] * 1.01))

    def other_c2w(d):
        def edit(doc):
            doc["c2w"][0][1] += 1e-3
        _edit_json(d / "renders" / "0001" / "views" / views[3]["name"] / "camera.json", edit)

    fails(other_fx, f"{cam_json}: field 'camera' differs from views.json")
    fails(other_c2w, f"{cam_json}: field 'c2w' differs from views.json")
    fails(lambda d: (d / "renders" / "0001" / "views" / views[3]["name"] / "camera.json").unlink(), f"{cam_json}: missing")
    fails(lambda d: _edit_json(d / "renders" / "0001" / "views" / views[3]["name"] / "camera.json",
                               lambda doc: doc.pop("c2w")), f"{cam_json}: needs fields")
    fails(lambda d: write_exr(d / "renders" / "0000" / "views" / "pinhole1" / "depth.exr",
                              {"Z": np.ones((27, 35), np.float32)}), "0000/views/pinhole1/depth.exr: channel Z has shape")
    fails(lambda d: (d / "renders" / "0000" / "views" / "fisheye0" / "rgb.exr").unlink(), "fisheye0/rgb.exr: missing")
    fails(lambda d: _edit_json(d / "views.json", lambda doc: doc["views"][0].update(name="l1")), r"views.json: views\[0\].name")
    fails(lambda d: _edit_json(d / "views.json", lambda doc: doc["views"][2].update(kind="pinhole")),
          r"views.json: views\[2\].camera: model 'fisheye624'")
    fails(lambda d: _edit_json(d / "views.json", lambda doc: doc.update(views=doc["views"][::-1])),
          r"views.json: views\[3\].pose: views must be grouped by pose ascending")
    fails(lambda d: _edit_json(d / "views.json", lambda doc: doc["views"][1].update(pose=7)), r"views\[1\].pose: 7")

    def moved(doc):
        doc["views"][0]["c2w"][0][3] += 0.1
    fails(lambda d: _edit_json(d / "views.json", moved), r"views\[0\].c2w: optical centre")
    fails(lambda d: _edit_json(d / "views.json", lambda doc: doc.update(format="other")), "views.json: expected")


def test_verify_checks_the_view_geometry(g1, tmp_path) -> None:
    d = shutil.copytree(g1[0], tmp_path / SCENE)
    # a rotation that is not orthonormal, consistently in views.json and camera.json (the writer takes it)
    def skew(doc):
        doc["views"][1]["c2w"][0][0] *= 1.1
    _edit_json(d / "views.json", skew)
    c2w = json.loads((d / "views.json").read_text())["views"][1]["c2w"]
    _edit_json(d / "renders" / "0000" / "views" / "pinhole1" / "camera.json", lambda doc: doc.update(c2w=c2w))
    # a fisheye mask (and depth) set outside the image circle
    fish = d / "renders" / "0001" / "views" / "fisheye0"
    from synthetic_scenes import write_mask_png

    write_mask_png(fish / "mask.png", np.ones((32, 32), bool))
    write_exr(fish / "depth.exr", {"Z": np.full((32, 32), 2.0, np.float32)}, "zstd")
    write_shard([d], tmp_path / "x.tar")
    text = "\n".join(str(p) for p in verify_shard(tmp_path / "x.tar"))
    assert "views[1] (pinhole1 of pose 0): rotation not orthonormal" in text
    assert f"{SCENE}.0001.fisheye0.depth.exr: mask set where the camera has no ray" in text


def test_ls_and_inspect_show_generation_and_views(g1, shard_path, capsys) -> None:
    assert main(["shard", "ls", str(g1[1]), str(shard_path)]) == 0
    text = capsys.readouterr().out
    assert f"{SCENE}  {N_POSES} poses  {N_VIEWS} views  generation 1" in text
    assert "scene-a  3 poses  0 views  generation 2" in text
    rows = summary(ShardReader(g1[1]))
    assert (rows[0]["generation"], rows[0]["poses"], rows[0]["views"]) == (1, N_POSES, N_VIEWS)
    assert summary(ShardReader(shard_path))[0]["views"] == 0
