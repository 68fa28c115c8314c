"""The rendered equirectangular RGB follows docs/conventions.md exactly.

A box room whose six faces emit six distinct colours is rendered by Cycles (real bpy, in a fresh
worker process) from poses with known yaws; every pixel's colour must be the colour of the face that
the conventions' pixel-centre ray hits (computed analytically here), except where the pixel filter
blends two faces.
"""

import numpy as np
import pytest

from lenscope.generator.blender_jobs import run_worker
from lenscope.generator.presets import RenderSettings
from lenscope.shards.exr import read_exr

from boxroom import FACE_COLOURS, box_room, equirect_rays, look_pose, save_inputs

pytestmark = [pytest.mark.blender, pytest.mark.cycles]

W, H = 64, 32
LO, HI = np.array([-2.0, -1.5, 0.0]), np.array([3.0, 2.5, 2.6])
NAMES = ("+x", "-x", "+y", "-y", "floor", "ceiling")


def face_hit(origin, dirs):
    """Index into NAMES of the box face that each world ray from ``origin`` hits first."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t_hi = np.where(dirs > 0, (HI - origin) / dirs, np.inf)
        t_lo = np.where(dirs < 0, (LO - origin) / dirs, np.inf)
    t = np.stack([t_hi[..., 0], t_lo[..., 0], t_hi[..., 1], t_lo[..., 1], t_lo[..., 2], t_hi[..., 2]], -1)
    return np.argmin(t, axis=-1)


def classify(rgb):
    pal = np.array([FACE_COLOURS[n] for n in NAMES])
    d = np.linalg.norm(rgb[..., None, :] - pal, axis=-1)
    return np.argmin(d, axis=-1), np.min(d, axis=-1)


def test_colour_coded_walls_land_where_the_convention_says(tmp_path):
    spec, mesh = box_room(LO[0], HI[0], LO[1], HI[1], HI[2], emissive=True)
    spec_path, mesh_path = save_inputs(tmp_path, spec, mesh)
    blend = tmp_path / "scene.blend"
    run_worker({"kind": "build", "spec": spec_path, "mesh": mesh_path, "out": str(blend), "exposure": False},
               tmp_path, timeout=300)
    poses = np.stack([look_pose([0.4, 0.7, 1.3], 30.0), look_pose([-1.0, -0.5, 0.9], -120.0)])
    settings = RenderSettings(width=W, height=H, samples=4, device="CPU", persistent_data=True)
    info = run_worker({"kind": "render", "blend": str(blend), "poses": poses.tolist(), "names": ["a", "b"],
                       "out_dir": str(tmp_path / "renders"), "settings": settings.to_dict()},
                      tmp_path, timeout=300)
    assert info["device"] == "CPU"
    rays = equirect_rays(W, H)
    for name, c2w in zip(("a", "b"), poses):
        ch = read_exr(tmp_path / "renders" / name / "rgb.exr")
        assert ch["R"].dtype == np.float16 and ch["R"].shape == (H, W)
        rgb = np.stack([ch["R"], ch["G"], ch["B"]], -1).astype(np.float32)
        expected = face_hit(c2w[:3, 3], rays @ c2w[:3, :3].T)
        got, dist = classify(rgb)
        # interior pixels: the expected label is uniform over the pixel filter's support (Cycles'
        # Blackman-Harris of width 1.5 px reaches 1.5 px from the centre: a 5x5 neighbourhood)
        uniform = np.ones_like(expected, dtype=bool)
        for dv in range(-2, 3):
            for du in range(-2, 3):
                shifted = np.roll(np.pad(expected, ((2, 2), (0, 0)), mode="edge"), (dv, du), (0, 1))[2:-2]
                uniform &= shifted == expected  # columns wrap around the seam, as the panorama does
        assert uniform.mean() > 0.5
        assert np.all(got[uniform] == expected[uniform]), f"pose {name}: {np.sum(got[uniform] != expected[uniform])} wrong"
        assert np.all(dist[uniform] < 0.05)
        assert (got == expected).mean() > 0.9
        # each face that the convention says is visible shows up, in its predicted place
        for k in np.unique(expected[uniform]):
            assert np.any(got[uniform] == k)
    # a convention slip would fail: mirrored (u -> W-1-u) or half-turned images disagree
    ch = read_exr(tmp_path / "renders" / "a" / "rgb.exr")
    got, _ = classify(np.stack([ch["R"], ch["G"], ch["B"]], -1).astype(np.float32))
    expected = face_hit(poses[0][:3, 3], rays @ poses[0][:3, :3].T)
    assert (got[:, ::-1] == expected).mean() < 0.8
    assert (np.roll(got, W // 2, axis=1) == expected).mean() < 0.8
    assert (got[::-1] == expected).mean() < 0.8
