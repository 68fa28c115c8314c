"""The add-on's Generate and `lenscope scene` (`make scene`) give the same scene for the same seed."""

from __future__ import annotations

import pytest

pytestmark = [pytest.mark.blender, pytest.mark.cycles]


def test_generate_matches_lenscope_scene(addon_run):
    cli_dir = addon_run.cli_out / "scenes" / str(addon_run.seed)
    for name in ("scene.json", "mesh.npz", "poses.json"):
        a, b = (addon_run.scene_dir / name).read_bytes(), (cli_dir / name).read_bytes()
        assert a == b, f"{name}: the add-on and lenscope scene differ"


def test_current_file_matches_scene_blend(addon_run):
    r = addon_run.report
    assert r["current"] == r["blend"]  # object names, types, vertex and polygon counts
    assert r["world"] == r["blend_world"] == "LenscopeWorld"
    assert len(r["current"]) >= 5
