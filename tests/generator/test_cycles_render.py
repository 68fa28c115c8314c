"""Cycles rendering (real bpy in fresh worker processes): depth pass vs exact ray casts, determinism,
the exposure rule, device reporting and worker errors."""

import json
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from lenscope.camera_models import Equirectangular
from lenscope.generator.blender_jobs import run_worker
from lenscope.generator.groundtruth import exact_groundtruth
from lenscope.generator.presets import RenderSettings
from lenscope.shards.exr import read_exr

from boxroom import box_room, look_pose, save_inputs

pytestmark = [pytest.mark.blender, pytest.mark.cycles]

W, H = 128, 64


def _build(tmp_path, name, spec, mesh, exposure=True):
    d = tmp_path / name
    spec_path, mesh_path = save_inputs(d, spec, mesh)
    res = run_worker({"kind": "build", "spec": spec_path, "mesh": mesh_path, "out": str(d / "scene.blend"),
                      "exposure": exposure}, d, timeout=300)
    return d / "scene.blend", res


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    """A box room with a furniture box, built once (no exposure probe): (blend path, mesh dict)."""
    tmp = tmp_path_factory.mktemp("room")
    spec, mesh = box_room(furniture_box=True, seed=3)
    blend, _ = _build(tmp, "room", spec, mesh, exposure=False)
    return blend, mesh


def _exact_depth(mesh, c2w, shift_u=0.0):
    """Radial depth at the conventions' pixel centres (optionally shifted by ``shift_u`` px) by trimesh."""
    tm = trimesh.Trimesh(mesh["vertices"], mesh["faces"], process=False)
    u, v = np.meshgrid(np.arange(W) + shift_u, np.arange(H))
    lon, lat = 2 * np.pi * ((u + 0.5) / W - 0.5), np.pi * (0.5 - (v + 0.5) / H)
    rays = np.stack([np.cos(lat) * np.sin(lon), -np.sin(lat), np.cos(lat) * np.cos(lon)], -1)
    dirs = (rays @ c2w[:3, :3].T).reshape(-1, 3)
    loc, idx, _ = tm.ray.intersects_location(np.repeat(c2w[None, :3, 3], len(dirs), 0), dirs, multiple_hits=False)
    depth = np.zeros(len(dirs))
    depth[idx] = np.linalg.norm(loc - c2w[:3, 3], axis=1)
    return depth.reshape(H, W)


def test_cycles_depth_matches_exact_radial_depth(tmp_path, room):
    blend, mesh = room
    c2w = look_pose([0.3, 0.2, 1.1], 200.0)  # the furniture box is in view: real depth edges
    settings = RenderSettings(width=W, height=H, samples=4, device="CPU")
    run_worker({"kind": "render", "blend": str(blend), "poses": [c2w.tolist()], "names": ["p"],
                "out_dir": str(tmp_path / "r"), "settings": settings.to_dict(), "cycles_depth": True},
               tmp_path, timeout=300)
    z = read_exr(tmp_path / "r" / "p" / "cycles_depth.exr")["Z"]
    assert z.dtype == np.float32 and z.shape == (H, W)
    exact = _exact_depth(mesh, c2w)
    assert (exact > 0).all()
    # away from depth edges: within the 5x5 support of the 1.5 px pixel filter the exact depth is
    # nearly linear (second differences under 5 cm; a depth edge gives tens of centimetres)
    pad = np.pad(exact, 2, mode="edge")
    jump = np.zeros_like(exact)
    for k in (1, 2):
        for dv, du in ((0, k), (k, 0), (k, k), (k, -k)):
            a = pad[2 + dv:2 + dv + H, 2 + du:2 + du + W]
            b = pad[2 - dv:2 - dv + H, 2 - du:2 - du + W]
            jump = np.maximum(jump, np.abs(a + b - 2 * exact))
    smooth = jump < 0.05
    assert 0.3 < smooth.mean() < 0.95  # the box makes real edges
    err = np.abs(z.astype(np.float64) - exact)
    assert err[smooth].max() < 1e-3, err[smooth].max()
    assert np.median(err) < 1e-3
    # the pipeline's own ground truth (what the shards carry) is the same depth, so Cycles' RGB and
    # the shards' depth, rays and mask share one convention
    gt_mesh = SimpleNamespace(vertices=mesh["vertices"], faces=mesh["faces"], face_solid=mesh["face_solid"])
    gt_depth, _, gt_mask = exact_groundtruth(gt_mesh, c2w, Equirectangular(W, H))
    assert gt_mask.all() and np.abs(gt_depth - exact).max() < 1e-4
    assert np.abs(z - gt_depth)[smooth].max() < 1e-3
    # the comparison is sharp enough to see a half-pixel convention slip
    shifted = np.abs(z - _exact_depth(mesh, c2w, shift_u=0.5))
    assert (shifted[smooth] > 1e-3).mean() > 0.1


DETERMINISM = r"""
import hashlib, json, sys
import numpy as np
from lenscope.generator.blender.render import open_blend, apply_settings, select_device, render_equirect
from lenscope.generator.presets import RenderSettings
scene = open_blend(sys.argv[1])
apply_settings(scene, RenderSettings(width=64, height=32, samples=4, device="CPU", threads=int(sys.argv[2])))
select_device(scene, "CPU")
c2w = np.asarray(json.loads(sys.argv[3]))
a, _ = render_equirect(scene, c2w)
b, _ = render_equirect(scene, c2w)
assert a.dtype == np.float32 and a.shape == (32, 64, 3)
print("RESULT", json.dumps({"same": bool(np.array_equal(a, b)), "sha": hashlib.sha256(a.tobytes()).hexdigest(),
                            "mean": float(a.mean())}))
"""


def test_cpu_render_is_bit_reproducible(room):
    blend, _ = room
    c2w = json.dumps(look_pose([0.5, 0.5, 1.4], 10.0).tolist())
    out = []
    for threads in (1, 2):
        p = subprocess.run([sys.executable, "-c", DETERMINISM, str(blend), str(threads), c2w], capture_output=True,
                           text=True, timeout=300)
        assert p.returncode == 0, p.stderr[-2000:]
        out.append(json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")][-1][7:]))
    assert out[0]["same"] and out[1]["same"]  # twice in one process (persistent data)
    assert out[0]["sha"] == out[1]["sha"]  # across processes and thread counts
    assert out[0]["mean"] > 0.0


EXPOSURE = r"""
import json, sys
import numpy as np
from lenscope.generator.blender.build import build_blend
from lenscope.generator.blender.render import render_preview
from lenscope.generator.spec import SceneSpec
jobs = json.loads(sys.argv[1])
out = []
for job in jobs:
    res = build_blend(SceneSpec.load(job["spec"]), job["mesh"], job["blend"])
    render_preview(job["blend"], np.asarray(job["c2w"]), job["png"], 64, 32, 4)
    out.append({"exposure": res["exposure"], "probe_median": res["probe_median"]})
print("RESULT " + json.dumps(out))
"""


def test_exposure_rule_normalises_light_levels(tmp_path):
    """The same room lit 100x brighter previews at nearly the same level; neither black nor blown out."""
    from PIL import Image

    spec, mesh = box_room(furniture_box=True, seed=1)
    bright = json.loads(json.dumps(spec))
    for light in bright["lights"]:
        light["power_w"] *= 100.0
    pose = look_pose([1.5, 1.2, 1.3], 135.0)  # not the probe pose
    jobs = []
    for name, s in (("dim", spec), ("bright", bright)):
        spec_path, mesh_path = save_inputs(tmp_path / name, s, mesh)
        jobs.append({"spec": spec_path, "mesh": mesh_path, "blend": str(tmp_path / name / "scene.blend"),
                     "png": str(tmp_path / name / "preview.png"), "c2w": pose.tolist()})
    p = subprocess.run([sys.executable, "-c", EXPOSURE, json.dumps(jobs)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    res = json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")][-1][7:])
    assert res[0]["exposure"] == pytest.approx(100.0 * res[1]["exposure"], rel=0.05)
    meds = []
    for job in jobs:
        srgb = np.asarray(Image.open(job["png"]).convert("RGB"), dtype=np.float64) / 255.0
        lin = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
        lum = lin @ np.array([0.2126, 0.7152, 0.0722])
        meds.append(float(np.median(lum)))
        assert 0.04 < meds[-1] < 0.6, meds
        assert (lum > 0.99).mean() < 0.1
    assert abs(np.log(meds[0] / meds[1])) < np.log(1.5)


def test_device_report_and_bad_jobs_fail_with_one_line(tmp_path, room):
    blend, _ = room
    settings = RenderSettings(width=16, height=8, samples=1, device="auto")
    info = run_worker({"kind": "render", "blend": str(blend), "poses": [np.eye(4).tolist()],
                "out_dir": str(tmp_path / "r"), "settings": settings.to_dict()}, tmp_path, timeout=300)
    assert info["device"] in ("CPU", "OPTIX", "CUDA", "HIP", "METAL", "ONEAPI")
    assert info["blender_version"].startswith("5.")
    with pytest.raises(RuntimeError, match="no such .blend file"):
        run_worker({"kind": "render", "blend": str(tmp_path / "missing.blend"), "poses": [np.eye(4).tolist()],
             "out_dir": str(tmp_path / "r2"), "settings": settings.to_dict()}, tmp_path / "bad", timeout=300)
    with pytest.raises(RuntimeError, match="unknown 'paint'"):
        run_worker({"kind": "paint"}, tmp_path / "bad2", timeout=300)
    assert not (tmp_path / "r2").exists()
    # a job past its time limit is killed, and the error says so; its log names every line it printed
    slow = RenderSettings(width=512, height=256, samples=100000, device="CPU")
    with pytest.raises(RuntimeError, match="killed after 4 s"):
        run_worker({"kind": "render", "blend": str(blend), "poses": [np.eye(4).tolist()],
             "out_dir": str(tmp_path / "r3"), "settings": slow.to_dict()}, tmp_path / "slow", timeout=4)
    assert (tmp_path / "slow" / ".logs" / "render.log").exists() and not (tmp_path / "r3" / "pose_0000").exists()


SAMPLING = r"""
import json
import bpy
from lenscope.generator.blender.render import apply_settings
from lenscope.generator.presets import RenderSettings, preset
keys = ("samples", "use_adaptive_sampling", "adaptive_threshold", "adaptive_min_samples", "use_denoising",
        "denoiser", "denoising_input_passes", "denoising_prefilter", "denoising_quality", "use_light_tree")
out = {}
scene = bpy.context.scene
for name, s in (("final", preset("final")), ("final-plain", preset("final-plain")),
                ("other", RenderSettings(width=64, height=32, samples=32, adaptive=True, adaptive_threshold=0.05,
                                         adaptive_min_samples=8, denoise=True, denoise_passes="RGB",
                                         denoise_prefilter="NONE", denoise_quality="FAST", light_tree=False))):
    apply_settings(scene, s)
    c = scene.cycles
    out[name] = {k: getattr(c, k) for k in keys}
print("RESULT " + json.dumps(out))
"""


def test_apply_settings_sets_sampling_and_denoiser():
    """apply_settings maps the sampling and OpenImageDenoise fields to Cycles (no render)."""
    p = subprocess.run([sys.executable, "-c", SAMPLING], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    out = json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")][-1][7:])
    f = out["final"]
    assert f["samples"] == 16 and f["use_adaptive_sampling"] and f["adaptive_min_samples"] == 0
    assert f["use_denoising"] and f["denoiser"] == "OPENIMAGEDENOISE"
    assert (f["denoising_input_passes"], f["denoising_prefilter"], f["denoising_quality"]) == (
        "RGB_ALBEDO_NORMAL", "ACCURATE", "HIGH")
    assert f["use_light_tree"]
    assert out["final-plain"]["samples"] == 128
    assert not out["final-plain"]["use_adaptive_sampling"] and not out["final-plain"]["use_denoising"]
    o = out["other"]
    assert o["adaptive_threshold"] == pytest.approx(0.05) and o["adaptive_min_samples"] == 8
    assert (o["denoising_input_passes"], o["denoising_prefilter"], o["denoising_quality"]) == ("RGB", "NONE", "FAST")
    assert not o["use_light_tree"]
