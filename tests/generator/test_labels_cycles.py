"""albedo.exr, Cycles' diffuse-colour pass (real bpy and Cycles in fresh worker processes, tiny renders):
turning the pass on leaves rgb.exr byte-identical, and a surface of known base colour reads back as
that colour, scene-linear."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from lenscope.camera_models import Equirectangular
from lenscope.generator.blender_jobs import run_worker
from lenscope.generator.groundtruth import render_groundtruth
from lenscope.generator.presets import RenderSettings
from lenscope.shards.exr import read_exr

from boxroom import box_room, look_pose, save_inputs

pytestmark = [pytest.mark.blender, pytest.mark.cycles]

W, H = 128, 64
#: the +X wall's paint (scene-linear), a wood_painted finish: a flat Base Color, no texture
PAINT = [0.62, 0.31, 0.12]
#: the largest relative shortfall of DiffCol below the base colour: Cycles' Principled BSDF weights its
#: diffuse layer by one minus the directional albedo of the dielectric specular layer above it (IOR
#: 1.5, F0 = 4 %; under 10 % away from grazing incidence), so DiffCol is slightly below Base Color.
SPECULAR_SHORTFALL = 0.10
#: the mean over the wall must also be this close (measured: 3.9 % at 256x128, 3.7-4.5 % per pixel)
MEAN_SHORTFALL = 0.06


@pytest.fixture(scope="module")
def painted(tmp_path_factory):
    """The box room with a plain-painted +X wall, built once (no exposure probe)."""
    tmp = tmp_path_factory.mktemp("albedo")
    spec, mesh = box_room(seed=5)
    wall = 1  # FACE_ORDER: floor, +x, ...
    spec["materials"][wall] = {"id": wall, "family": "wood_painted", "texture": None,
                               "params": {"base_color": PAINT, "roughness": 0.5, "grain_scale": 3.0, "bump": 0.0}}
    spec_path, mesh_path = save_inputs(tmp / "room", spec, mesh)
    run_worker({"kind": "build", "spec": spec_path, "mesh": mesh_path, "out": str(tmp / "room" / "scene.blend"),
                "exposure": False}, tmp / "room", timeout=300)
    return tmp / "room" / "scene.blend", mesh


def _render(tmp, blend, c2w, settings: RenderSettings, albedo: bool) -> dict:
    out = tmp / ("on" if albedo else "off")
    run_worker({"kind": "render", "blend": str(blend), "poses": [c2w.tolist()], "names": ["p"],
                "out_dir": str(out), "settings": settings.to_dict(), "albedo": albedo}, tmp, timeout=300)
    return {"rgb": (out / "p" / "rgb.exr").read_bytes(), "dir": out / "p"}


@pytest.mark.parametrize("settings", [RenderSettings(width=W, height=H, samples=4, device="CPU"),
                                      RenderSettings(width=W, height=H, samples=8, adaptive=True, denoise=True,
                                                     device="CPU")], ids=["plain", "adaptive-denoised"])
def test_albedo_pass_leaves_rgb_bytes_unchanged(tmp_path, painted, settings) -> None:
    blend, _ = painted
    c2w = look_pose([0.6, 0.4, 1.3], 15.0)
    on = _render(tmp_path, blend, c2w, settings, True)
    off = _render(tmp_path, blend, c2w, settings, False)
    assert on["rgb"] == off["rgb"]
    assert (on["dir"] / "albedo.exr").is_file() and not (off["dir"] / "albedo.exr").exists()


def test_albedo_of_a_known_base_colour(tmp_path, painted) -> None:
    blend, mesh = painted
    c2w = look_pose([0.6, 0.4, 1.3], 15.0)  # facing the +X wall
    settings = RenderSettings(width=W, height=H, samples=4, device="CPU")
    d = _render(tmp_path, blend, c2w, settings, True)["dir"]
    ch = read_exr(d / "albedo.exr")
    assert sorted(ch) == ["B", "G", "R"] and ch["R"].dtype == np.float16 and ch["R"].shape == (H, W)
    albedo = np.stack([ch[c].astype(np.float64) for c in "RGB"], axis=-1)
    # the exact cast says which pixels see the +X wall, away from its edges: albedo is pixel-filtered
    # like RGB, and Cycles' Blackman-Harris filter spans twice the filter width (2 x 1.5 px), so a
    # pixel is clear of other surfaces when its 5x5 neighbourhood is all wall
    m = SimpleNamespace(**{k: np.asarray(v) for k, v in mesh.items() if k != "objects"}, objects=[])
    m.face_object = np.zeros(len(m.faces), dtype=np.int32)
    gt = render_groundtruth(m, c2w, Equirectangular(width=W, height=H))
    on_wall = np.isclose(gt["normal"][..., 0], -1.0, atol=1e-6)  # +X wall, normal turned to the camera
    pad = np.pad(on_wall, 2, constant_values=False)
    inner = np.ones_like(on_wall)
    for dy in range(5):
        for dx in range(5):
            inner &= pad[dy : dy + H, dx : dx + W]
    assert inner.sum() > 200
    a = albedo[inner]
    ratio = a / np.asarray(PAINT)
    assert np.all(ratio <= 1.0 + 2e-3), ratio.max()  # half-float rounding only above
    assert np.all(ratio >= 1.0 - SPECULAR_SHORTFALL), ratio.min()
    assert abs(float(ratio.mean()) - 1.0) <= MEAN_SHORTFALL, ratio.mean()
    # the chromaticity is the base colour's: the shortfall is one grey factor per pixel
    np.testing.assert_allclose(ratio / ratio.mean(axis=1, keepdims=True), 1.0, atol=3e-3)
