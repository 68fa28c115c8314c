"""``lenscope export``: each format read back by its own tool's code, against the scene's exact ground truth.

The scene is a synthetic generation-1 scene folder (tests/fixtures/synthetic_scenes.py: ray-cast
panoramas and direct views, two pinholes and an equidistant 180-degree fisheye per pose). The exact
ground truth of a direct view or a panorama is its rendered ``rays.exr``/``depth.exr``/``mask.png`` and
its camera-to-world; that of a manifold view is the tuple engine's draw (same seed) rendered by the
resampler (its camera model's rays, the depth of each pixel's centre ray).

- WAI: MapAnything's loading path as its code has it (``mapanything/utils/wai``: scene_meta with its
  ``frame_names``, ``load_frame``'s per-frame camera model and K from ``fl_x fl_y cx cy``, the
  ``frame_modalities`` lookup, depth through ``cv2.imread(IMREAD_UNCHANGED)``, masks as PIL mode "1"),
  and the unprojection of ``get_absolute_pointmaps_and_rays_info`` (``u = arange(W)``).
- COLMAP: pycolmap's reader and its camera model's ``cam_ray_from_img``.
- nerfstudio: its ``NerfstudioDataParser``, ``Cameras.generate_rays`` and ``get_depth_image_from_path``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lenscope.camera_models import camera_from_dict
from lenscope.errors import UserError
from lenscope.shards import write_shard
from lenscope.shards.exr import read_exr
from lenscope.train.export.cameras import HOLDS, exported_camera
from lenscope.train.export.cli import export
from lenscope.train.export.source import SceneFrames, open_source

from synthetic_scenes import make_scene_dir

# as MapAnything's scripts do before they use OpenCV (which reads it at its first EXR)
os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")

N_DRAWS = 8
LONG_SIDE = 64
SEED = 3
MAX_DEG = 0.05
MAX_M = 0.002
#: nerfstudio 1.1.5 indexes tensors with lists, which torch 2.13 warns about
pytestmark = pytest.mark.filterwarnings("ignore:Using a non-tuple sequence:UserWarning")


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (deg) between vectors (..., 3), by atan2 (well conditioned near 0)."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1)))


@pytest.fixture(scope="module")
def synthetic_dir(tmp_path_factory) -> Path:
    return make_scene_dir(tmp_path_factory.mktemp("export-scene"), "scene-x", width=512, height=256, n_poses=6,
                          seed=2, views=True)


def fisheye_cameras() -> list[tuple[str, str, object]]:
    """Direct views of other fisheyes: an equisolid 200-degree one (OPENCV_FISHEYE), a 150-degree
    Fisheye624 with tangential and thin-prism terms (nerfstudio's FISHEYE624 only) and a pinhole."""
    from lenscope.camera_models import Fisheye624, Pinhole

    return [("pinhole0", "pinhole", Pinhole.from_fov(75.0, 40, 30)),
            ("fisheye0", "fisheye", Fisheye624.equisolid(200.0, 36, 36)),
            ("fisheye1", "fisheye", Fisheye624.from_fov(150.0, 40, 40, k0=-0.02, k1=0.003, p0=2e-3, p1=-1e-3,
                                                        s0=1e-3, s1=-2e-4, s2=-1e-3, s3=3e-4))]


@pytest.fixture(scope="module", params=["synthetic", "fisheyes",
                                        pytest.param("generation1", marks=[pytest.mark.blender, pytest.mark.cycles, pytest.mark.slow])])
def scene_dir(request, tmp_path_factory) -> Path:
    """A synthetic generation-1 scene folder (the fixture's views, or :func:`fisheye_cameras`), or a real
    one (`lenscope scene --generation 1`, test preset: Cycles renders, pinhole, equidistant and equisolid
    fisheye views)."""
    if request.param == "synthetic":
        return request.getfixturevalue("synthetic_dir")
    if request.param == "fisheyes":
        return make_scene_dir(tmp_path_factory.mktemp("export-fisheyes"), "scene-f", width=512, height=256,
                              n_poses=4, seed=5, views=True, cameras=fisheye_cameras())
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.pipeline import make_job, run_scene

    job = make_job(4, density="sparse", preset="test", out=tmp_path_factory.mktemp("export-gen1"), device="CPU",
                   config=SceneConfig(rooms=(1, 1)), generation=1)
    run_scene(job, show=False)
    return Path(job.scene_dir)


def _views(scene_dir: Path, fmt: str | None = None) -> list[dict]:
    """The scene's direct views (those format ``fmt`` holds)."""
    views = json.loads((scene_dir / "views.json").read_text())["views"]
    return [v for v in views if fmt is None or HOLDS[fmt](camera_from_dict(v["camera"])) is not None]


def _exported(scene_dir: Path, tmp_path_factory, fmt: str) -> Path:
    out = tmp_path_factory.mktemp(f"export-{fmt}") / "out"
    written = export(scene_dir, fmt, out, manifold_views=N_DRAWS, seed=SEED, long_side=LONG_SIDE, progress=False)
    assert list(written) == [scene_dir.name] and written[scene_dir.name] > 0
    return out / scene_dir.name


@pytest.fixture(scope="module")
def truth(scene_dir) -> dict[str, dict]:
    """Frame name -> exact ground truth: ``c2w`` (4, 4), unit camera ``rays`` (H, W, 3), radial
    ``depth`` (H, W) metres, ``mask`` (H, W), ``has_ray`` (H, W); manifold draws per format."""
    out: dict[str, dict] = {}
    poses = json.loads((scene_dir / "poses.json").read_text())["poses"]
    for p in poses:
        d = scene_dir / "renders" / f"{p['index']:04d}"
        out[f"pano_{p['index']:04d}"] = _files(d, np.array(p["c2w"]))
    for v in json.loads((scene_dir / "views.json").read_text())["views"]:
        d = scene_dir / "renders" / f"{v['pose']:04d}" / "views" / v["name"]
        out[f"view_{v['pose']:04d}_{v['name']}"] = _files(d, np.array(v["c2w"]))
    with open_source(scene_dir) as reader:
        frames = SceneFrames(reader, scene_dir.name)
        draws = frames.manifold_draws(N_DRAWS, SEED, LONG_SIDE)
        for fmt in ("wai", "nerfstudio", "colmap"):
            for f in frames.manifold_views(draws, lambda c: exported_camera(c, fmt)):
                rays, has_ray = f.camera.ray_grid()
                out[f"{fmt}:{f.name}"] = {"c2w": f.c2w, "rays": rays, "depth": f.depth, "mask": f.mask,
                                          "has_ray": has_ray, "camera": f.camera}
    return out


def _files(d: Path, c2w: np.ndarray) -> dict:
    r = read_exr(d / "rays.exr")
    rays = np.stack([r["X"], r["Y"], r["Z"]], -1).astype(np.float64)
    return {"c2w": c2w, "rays": rays, "depth": read_exr(d / "depth.exr")["Z"].astype(np.float64),
            "mask": np.array(Image.open(d / "mask.png")) > 0, "has_ray": np.linalg.norm(rays, axis=-1) > 0.5}


def _exact(truth: dict, fmt: str, name: str) -> dict:
    return truth[f"{fmt}:{name}"] if name.startswith("draw_") else truth[name]


def first_hits(scene_dir: Path, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Distance (metres) to the first hit of ``mesh.npz`` along world ``dirs`` (N, 3) from ``origin``
    (Embree, float32 BVH; NaN on a miss)."""
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    m = np.load(scene_dir / "mesh.npz")
    origin = np.asarray(origin, np.float64)
    mesh = trimesh.Trimesh(m["vertices"] - origin, m["faces"], process=False)  # float32 precision near the camera
    d = np.asarray(dirs, np.float64)
    loc, idx, _ = RayMeshIntersector(mesh).intersects_location(np.zeros_like(d), d, multiple_hits=False)
    out = np.full(len(d), np.nan)
    out[idx] = np.linalg.norm(loc, axis=-1)
    return out


def _world_points(t: dict) -> np.ndarray:
    return (t["rays"] * t["depth"][..., None]) @ t["c2w"][:3, :3].T + t["c2w"][:3, 3]


# ----------------------------------------------------------------------------------------- WAI
@pytest.fixture(scope="module")
def wai_dir(scene_dir, tmp_path_factory) -> Path:
    return _exported(scene_dir, tmp_path_factory, "wai")


def wai_scene_meta(root: Path) -> dict:
    """MapAnything's scene_meta loading: the JSON plus its ``frame_names`` (frame name -> index)."""
    meta = json.loads((root / "scene_meta.json").read_text())
    meta["frame_names"] = {f["frame_name"]: i for i, f in enumerate(meta["frames"])}
    return meta


def wai_load_frame(root: Path, meta: dict, name: str) -> dict:
    """MapAnything's ``load_frame(root, name, modalities=["image", "depth", "mask"], fmt="np")``."""
    import cv2

    frame = meta["frames"][meta["frame_names"][name]]
    out = {"extrinsics": np.array(frame["transform_matrix"]).reshape(4, 4)}
    model = frame.get("camera_model", meta.get("camera_model"))
    out["camera_model"] = model
    if model == "PINHOLE":
        assert all(frame.get(k, 0) == 0 and meta.get(k, 0) == 0 for k in ("k1", "k2", "k3", "k4", "p1", "p2"))
        c = {k: frame.get(k, meta.get(k)) for k in ("fl_x", "fl_y", "cx", "cy")}
        out["intrinsics"] = np.array([[c["fl_x"], 0.0, c["cx"]], [0.0, c["fl_y"], c["cy"]], [0.0, 0.0, 1.0]])
    else:
        assert model in ("OPENCV", "OPENCV_FISHEYE")
        for k in ("fl_x", "fl_y", "cx", "cy", "h", "w", "k1", "k2", "k3", "k4", "p1", "p2"):
            if k in frame:
                out[k] = float(frame[k])
            elif k in meta:
                out[k] = float(meta[k])
    out["w"], out["h"] = frame.get("w", meta.get("w")), frame.get("h", meta.get("h"))
    for modality, spec in meta["frame_modalities"].items():
        fname = root / frame[[v for k, v in spec.items() if k != "format"][0]]
        if spec["format"] == "image":
            im = Image.open(fname)
            im.load()
            assert im.mode in ("RGB", "RGBA")
            out[modality] = np.array(im, dtype=np.float32) / 255.0
        elif spec["format"] == "depth":
            data = cv2.imread(str(fname), cv2.IMREAD_UNCHANGED)
            assert data is not None, f"OpenCV cannot read {fname}"
            assert data.ndim == 2
            out[modality] = np.array(data, dtype=np.float32)
        elif spec["format"] == "binary":
            im = Image.open(fname)
            im.load()
            assert im.mode == "L"
            out[modality] = np.array(im.convert("1"), copy=True)
    return out


def mapanything_pointmap(depthmap: np.ndarray, K: np.ndarray, c2w: np.ndarray):
    """MapAnything's ``get_absolute_pointmaps_and_rays_info``: world points, valid mask, world ray
    directions and depth along the ray, from planar depth and K with ``u = arange(W)``."""
    K = np.float32(K)
    H, W = depthmap.shape
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    plane = np.stack(((u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones((H, W))), -1).astype(np.float32)
    pts_cam = depthmap[..., None] * plane
    along = np.linalg.norm(pts_cam, axis=-1, keepdims=True)
    dirs_cam = plane / np.linalg.norm(plane, axis=-1, keepdims=True)
    dirs_world = np.einsum("ik,vuk->vui", c2w[:3, :3], dirs_cam)
    return c2w[:3, 3] + dirs_world * along, depthmap > 0.0, dirs_world, along[..., 0]


def test_wai_frames_load_and_unproject_onto_the_surfaces(wai_dir, truth, scene_dir):
    meta = wai_scene_meta(wai_dir)
    pano_width = json.loads((scene_dir / "poses.json").read_text())["camera"]["width"]
    assert meta["camera_convention"] == "opencv" and meta["scale_type"] == "metric"
    names = list(meta["frame_names"])
    assert sum(n.startswith("draw_") for n in names) == N_DRAWS
    assert sum(n.startswith("view_") for n in names) == len(_views(scene_dir, "wai"))  # pinholes and fisheyes
    models = set()
    for name in names:
        fr = wai_load_frame(wai_dir, meta, name)
        models.add(fr["camera_model"])
        t = _exact(truth, "wai", name)
        assert fr["image"].shape == (fr["h"], fr["w"], 3) == (*t["depth"].shape, 3)
        exact_world_dirs = t["rays"] @ t["c2w"][:3, :3].T
        if fr["camera_model"] == "PINHOLE":
            pts, valid, dirs, along = mapanything_pointmap(fr["depth"], fr["intrinsics"], fr["extrinsics"])
            np.testing.assert_array_equal(valid, t["mask"])
            np.testing.assert_array_equal(fr["mask"], t["mask"])
            assert angle_deg(dirs, exact_world_dirs).max() < MAX_DEG
            assert np.abs(along - t["depth"])[valid].max() < MAX_M
            assert np.linalg.norm(pts - _world_points(t), axis=-1)[valid].max() < MAX_M
        else:  # OPENCV_FISHEYE: its unprojection by OpenCV's own fisheye model, up to 80 degrees off axis
            import cv2

            assert fr["camera_model"] == "OPENCV_FISHEYE"
            K = np.array([[fr["fl_x"], 0, fr["cx"]], [0, fr["fl_y"], fr["cy"]], [0, 0, 1.0]])
            D = np.array([fr["k1"], fr["k2"], fr["k3"], fr["k4"]])
            near = t["mask"] & (t["rays"][..., 2] > np.cos(np.radians(80.0)))
            v, u = np.nonzero(near)
            xy = cv2.fisheye.undistortPoints(np.stack([u, v], -1).astype(np.float64)[:, None], K, D)[:, 0]
            plane = np.concatenate([xy, np.ones((len(xy), 1))], -1)
            assert angle_deg(plane, t["rays"][v, u]).max() < MAX_DEG
            pts_cam = fr["depth"][v, u, None] * plane
            assert np.abs(np.linalg.norm(pts_cam, axis=-1) - t["depth"][v, u]).max() < MAX_M
            assert np.all(fr["mask"][v, u])
        if name.startswith("draw_") and fr["camera_model"] == "PINHOLE" and pano_width >= 512:
            # resampled from the panorama: its points against the mesh (bilinear depth: the error
            # grows as the square of the panorama's pixel angle, so only for panoramas of 512 px or more)
            assert valid.mean() > 0.2, name
            hit = first_hits(scene_dir, fr["extrinsics"][:3, 3], dirs[valid])
            err = np.abs(hit - along[valid])
            assert np.mean(err < MAX_M) > 0.999 and np.nanmax(err) < 0.02, (name, np.nanmax(err))
    assert models == {"PINHOLE", "OPENCV_FISHEYE"}
    cov_files = list((wai_dir / "covisibility" / "v0").glob("*.npy"))
    assert [p.name for p in cov_files] == [f"pairwise_covisibility--{len(names)}x{len(names)}.npy"]
    cov = np.load(cov_files[0], mmap_mode="r")
    assert np.allclose(np.diag(cov), 1.0) and 0.0 <= cov.min() and cov.max() <= 1.0
    assert (cov[~np.eye(len(names), dtype=bool)] > 0.05).mean() > 0.1  # frames of one room see each other


# -------------------------------------------------------------------------------------- COLMAP
@pytest.fixture(scope="module")
def colmap_dir(scene_dir, tmp_path_factory) -> Path:
    return _exported(scene_dir, tmp_path_factory, "colmap")


def test_pycolmap_reads_the_model_with_exact_poses_and_rays(colmap_dir, truth, scene_dir):
    import pycolmap

    rec = pycolmap.Reconstruction(str(colmap_dir / "sparse" / "0"))
    names = {im.name: im for im in rec.images.values()}
    pinholes = [v for v in _views(scene_dir) if v["camera"]["model"] == "pinhole"]
    assert len(names) == len(pinholes) + N_DRAWS
    # direct pinholes of the same intrinsics share a camera; each draw's intrinsics are its own or shared
    shared = len({json.dumps(v["camera"], sort_keys=True) for v in pinholes})
    distinct = {(c.model.name, c.width, c.height, tuple(np.round(c.params, 9))) for c in rec.cameras.values()}
    assert len(distinct) == rec.num_cameras() and shared < rec.num_cameras() <= shared + N_DRAWS
    assert rec.num_points3D() > 0
    for name, im in names.items():
        t = _exact(truth, "colmap", name[:-4])
        assert (colmap_dir / "images" / name).is_file()
        assert np.linalg.norm(im.projection_center() - t["c2w"][:3, 3]) < 1e-9
        cam = rec.cameras[im.camera_id]
        assert (cam.width, cam.height) == t["depth"].shape[::-1]
        h, w = t["depth"].shape
        v, u = np.nonzero(t["has_ray"])
        rays = np.asarray(cam.cam_ray_from_img(np.stack([u + 0.5, v + 0.5], -1).astype(np.float64)))
        world = rays @ im.cam_from_world().rotation.matrix()  # camera -> world: R^T r
        assert angle_deg(world, t["rays"][v, u] @ t["c2w"][:3, :3].T).max() < MAX_DEG
        # each of its points lies at the exact depth of the pixel it is observed at
        for p2 in im.points2D[:: max(1, len(im.points2D) // 20)]:
            uu, vv = (np.asarray(p2.xy) - 0.5).round().astype(int)
            xyz = rec.points3D[p2.point3D_id].xyz
            assert abs(np.linalg.norm(xyz - t["c2w"][:3, 3]) - t["depth"][vv, uu]) < MAX_M
            assert np.linalg.norm(np.asarray(cam.img_from_cam(im.cam_from_world() * xyz)) - p2.xy) < 1e-3  # px; the rays are float32


# ---------------------------------------------------------------------------------- nerfstudio
@pytest.fixture(scope="module")
def nerfstudio_dir(scene_dir, tmp_path_factory) -> Path:
    return _exported(scene_dir, tmp_path_factory, "nerfstudio")


@pytest.mark.slow
def test_nerfstudio_dataparser_rays_and_depth_are_exact(nerfstudio_dir, truth, scene_dir):
    from nerfstudio.data.dataparsers.nerfstudio_dataparser import NerfstudioDataParserConfig
    from nerfstudio.data.utils.data_utils import get_depth_image_from_path

    folders = sorted(p.name for p in nerfstudio_dir.iterdir())
    assert {"equirectangular", "opencv_fisheye", "pinhole"} <= set(folders)
    if any(v["camera"].get("p0", 0) != 0 for v in _views(scene_dir)):  # the distorted direct fisheye
        assert "fisheye624" in folders
    assert set(folders) <= {"equirectangular", "opencv", "opencv_fisheye", "fisheye624", "pinhole"}
    seen = 0
    for folder in folders:
        config = NerfstudioDataParserConfig(data=nerfstudio_dir / folder, orientation_method="none",
                                            center_method="none", auto_scale_poses=False, eval_mode="all",
                                            downscale_factor=1)
        outputs = config.setup().get_dataparser_outputs(split="train")
        assert outputs.dataparser_scale == 1.0
        depth_files = outputs.metadata["depth_filenames"]
        for i, fname in enumerate(outputs.image_filenames):
            t = _exact(truth, "nerfstudio", Path(fname).stem)
            cams = outputs.cameras
            h, w = int(cams.height[i]), int(cams.width[i])
            assert (h, w) == t["depth"].shape
            rb = cams.generate_rays(camera_indices=i, keep_shape=True)
            assert np.abs(rb.origins.numpy() - t["c2w"][:3, 3]).max() < 1e-5
            dirs = rb.directions.numpy().astype(np.float64)
            ok = t["has_ray"]
            assert angle_deg(dirs, t["rays"] @ t["c2w"][:3, :3].T)[ok].max() < MAX_DEG
            scale = outputs.metadata["depth_unit_scale_factor"] * outputs.dataparser_scale
            depth = get_depth_image_from_path(Path(depth_files[i]), h, w, scale).numpy()[..., 0]
            along = depth * rb.metadata["directions_norm"].numpy()[..., 0]
            assert np.abs(along - t["depth"])[t["mask"]].max() < MAX_M
            assert np.all(depth[~t["mask"]] == 0)
            seen += 1
    n_poses = len(json.loads((scene_dir / "poses.json").read_text())["poses"])
    assert seen == n_poses + len(_views(scene_dir, "nerfstudio")) + N_DRAWS  # panoramas, direct views, draws


# ------------------------------------------------------------------------------ the command
def test_export_is_deterministic_and_leaves_nothing_behind(synthetic_dir, tmp_path):
    """Twice from the folder, once from its shard (``--scene``): the same bytes; no temporary folder left."""
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    shard = tmp_path / "in" / "s.tar"
    write_shard([synthetic_dir], shard)
    for out in (a, b):
        export(synthetic_dir, "colmap", out, manifold_views=2, seed=SEED, long_side=32, progress=False)
    export(shard, "colmap", c, manifold_views=2, seed=SEED, long_side=32, scene=synthetic_dir.name, progress=False)
    files_a = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert len(files_a) > 3
    for other in (b, c):
        assert files_a == sorted(p.relative_to(other) for p in other.rglob("*") if p.is_file())
        assert all((a / p).read_bytes() == (other / p).read_bytes() for p in files_a)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "c", "in"]


def test_a_second_generation_scene_exports_its_draws(tmp_path):
    """Panoramas only: WAI and COLMAP get the manifold draws alone, as pinholes MapAnything loads."""
    scene = make_scene_dir(tmp_path, "g2", width=128, height=64, n_poses=4, seed=7)
    export(scene, "wai", tmp_path / "wai", manifold_views=3, seed=1, long_side=32, progress=False)
    root = tmp_path / "wai" / "g2"
    meta = wai_scene_meta(root)
    assert [f["frame_name"] for f in meta["frames"]] == ["draw_0000", "draw_0001", "draw_0002"]
    for name in meta["frame_names"]:
        fr = wai_load_frame(root, meta, name)
        assert fr["depth"].shape == fr["mask"].shape == (fr["h"], fr["w"]) and fr["mask"].any()
        assert np.all((fr["depth"] > 0) == fr["mask"])


def test_a_corrupt_member_met_while_writing_leaves_nothing_behind(synthetic_dir, tmp_path):
    shard = tmp_path / "s.tar"
    write_shard([synthetic_dir], shard)
    from lenscope.shards import ShardReader

    with ShardReader(shard) as reader:
        last = [e for e in reader.members(synthetic_dir.name) if e.get("view") and e["kind"] == "rgb"][-1]
    data = bytearray(shard.read_bytes())
    data[last["offset"] + last["length"] // 2] ^= 0xFF
    shard.write_bytes(bytes(data))
    out = tmp_path / "exports" / "o"
    with pytest.raises(UserError, match=last["name"]):
        export(shard, "wai", out, manifold_views=0, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.tar", "s.tar.index.json"]  # not even exports/


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lenscope", "export", *args], capture_output=True, text=True,
                          timeout=240)


def test_bad_input_is_one_line_and_exit_2(synthetic_dir, tmp_path):
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("x")
    shard = tmp_path / "s.tar"
    write_shard([synthetic_dir], shard)
    gen2 = make_scene_dir(tmp_path, "gen2", n_poses=2)  # panoramas only: no direct views
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "poses.json").write_text(json.dumps({"camera": {"model": "equirectangular", "width": 8, "height": 4},
                                                "poses": [{"index": 0, "c2w": np.eye(4).tolist()}]}))
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "poses.json").write_text('{"camera": ')
    cases = {
        "poses.json: not readable JSON": [str(broken), "--format", "wai", "--out", str(tmp_path / "o6")],
        "unknown 'ply'": [str(synthetic_dir), "--format", "ply", "--out", str(tmp_path / "o1")],
        "no such scene folder or shard": [str(tmp_path / "missing"), "--format", "wai", "--out", str(tmp_path / "o2")],
        "is not in": [str(shard), "--scene", "nope", "--format", "wai", "--out", str(tmp_path / "o4")],
        "nothing to export": [str(gen2), "--format", "colmap", "--manifold-views", "0", "--out", str(tmp_path / "o5")],
        "has no renders": [str(bare), "--format", "wai", "--out", str(tmp_path / "o3")],
        "not empty": [str(synthetic_dir), "--format", "wai", "--out", str(full)],
    }
    for what, args in cases.items():
        r = _cli(*args)
        assert r.returncode == 2, (what, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("lenscope export: error:") and what in lines[0], r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bare", "broken", "full", "gen2", "s.tar", "s.tar.index.json"]
