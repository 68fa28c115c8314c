"""Tiny synthetic scene directories and shards, built once per test session (real EXRs, real tars)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from lenscope.shards.exr import read_exr, write_exr
from lenscope.shards.writer import write_shard

from synthetic_scenes import make_scene_dir

WIDTH, HEIGHT = 64, 32


@pytest.fixture(scope="session")
def scene_root(tmp_path_factory) -> Path:
    """Two analytic-ray scenes (3 and 4 poses) and one whose stored rays differ from the model."""
    root = tmp_path_factory.mktemp("scenes")
    make_scene_dir(root, "scene-a", width=WIDTH, height=HEIGHT, n_poses=3, seed=1)
    make_scene_dir(root, "scene-b", width=WIDTH, height=HEIGHT, n_poses=4, seed=2, two_rooms=True)
    c = make_scene_dir(root, "scene-c", width=WIDTH, height=HEIGHT, n_poses=2, seed=3)
    # rays that are not the analytic model: turned by 1 degree about the camera y axis
    a = np.deg2rad(1.0)
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    for r in sorted((c / "renders").iterdir()):
        ch = read_exr(r / "rays.exr")
        rays = np.stack([ch[k] for k in "XYZ"], axis=-1).astype(np.float64) @ rot.T
        write_exr(r / "rays.exr", {k: rays[..., i].astype(np.float32) for i, k in enumerate("XYZ")})
    return root


@pytest.fixture(scope="session")
def shard_path(scene_root, tmp_path_factory) -> Path:
    """A shard of scene-a and scene-b (analytic rays)."""
    out = tmp_path_factory.mktemp("shards") / "ab.tar"
    write_shard([scene_root / "scene-a", scene_root / "scene-b"], out)
    return out


@pytest.fixture()
def shard_copy(shard_path, tmp_path) -> Path:
    """A private copy of the shard (and its sidecar) that a test may damage."""
    dst = tmp_path / shard_path.name
    shutil.copyfile(shard_path, dst)
    shutil.copyfile(str(shard_path) + ".index.json", str(dst) + ".index.json")
    return dst
