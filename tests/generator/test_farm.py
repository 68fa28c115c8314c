"""The farm: a real local Ray cluster on a tiny seed range, and a render worker killed mid-task whose
rerun completes with no corrupt output and without redoing finished work."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lenscope.errors import UserError
from lenscope.generator.farm import STALL_ENV, parse_seeds, run_farm
from lenscope.generator.manifest import Receipts, check_outputs, load_manifest
from lenscope.shards.reader import ShardReader

CONFIG_TOML = 'rooms = [1, 1]\n'


def test_parse_seeds() -> None:
    assert parse_seeds("0-3") == [0, 1, 2, 3]
    assert parse_seeds("5,1,2-3") == [1, 2, 3, 5]
    for bad in ("a", "-1", "4-2", ""):
        with pytest.raises(UserError):
            parse_seeds(bad)


def test_farm_on_a_local_ray_cluster(tmp_path) -> None:
    import ray

    config = tmp_path / "scene.toml"
    config.write_text(CONFIG_TOML)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        report = run_farm([21, 22], preset="test", density="sparse", out=tmp_path / "out", device="CPU",
                          ray_address="auto", block=3, config=config, show=False)
    finally:
        ray.shutdown()
    assert report.backend.startswith("Ray")
    assert not report.failed, [r.error for r in report.failed]
    assert report.count("done", "build") == 2 and report.count("done", "finish") == 2
    assert report.count("done", "render") == 2  # one block of <= 3 poses per seed
    assert report.seconds_per_panorama() > 0
    for seed in (21, 22):
        d = tmp_path / "out" / "scenes" / str(seed)
        assert check_outputs(d) == []
        renders = [r for r in load_manifest(d)["outputs"] if r.endswith("/rgb.exr")]
        assert len(renders) == len(list((d / "renders").iterdir())) >= 2
        assert ShardReader(tmp_path / "out" / "shards" / f"scene-{seed}.tar").scenes() == [str(seed)]
    # a rerun on the local pool finds everything done
    again = run_farm([21, 22], preset="test", density="sparse", out=tmp_path / "out", device="CPU", workers=2,
                     block=3, config=config, show=False)
    assert again.count("skipped") == len(again.results) and not again.failed
    assert "skipped" in again.table()


def test_killed_render_worker_resumes_without_redoing_finished_work(tmp_path) -> None:
    config = tmp_path / "scene.toml"
    config.write_text(CONFIG_TOML)
    out = tmp_path / "out"
    seed = 23
    scene = out / "scenes" / str(seed)
    cmd = [sys.executable, "-m", "lenscope", "farm", "--seeds", str(seed), "--preset", "test", "--density",
           "sparse", "--out", str(out), "--device", "CPU", "--workers", "1", "--block", "3", "--config",
           str(config), "--quiet"]
    env = {**os.environ, STALL_ENV: "1"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    marker = scene / ".work" / "stalled"
    try:
        deadline = time.monotonic() + 120
        while not marker.exists():
            assert proc.poll() is None, "the farm ended before the render task stalled"
            assert time.monotonic() < deadline, "the render task never stalled"
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the farm, its task process and any Blender worker
        proc.wait()
    receipts = Receipts(scene)
    finished = sorted(k for k in receipts.all() if k.startswith("render-"))
    assert finished == ["render-0000"]
    first = scene / "renders" / "0000" / "rgb.exr"
    stamp = (first.stat().st_mtime_ns, receipts.path("render-0000").stat().st_mtime_ns)
    assert not (scene / "manifest.json").exists()
    # no partial file under a final name: every EXR that exists decodes
    from lenscope.shards.exr import read_exr

    for p in scene.rglob("*.exr"):
        read_exr(p)
    marker.unlink()

    report = run_farm([seed], preset="test", density="sparse", out=out, device="CPU", workers=1, block=3,
                      config=config, show=False)
    assert not report.failed, [r.error for r in report.failed]
    assert report.count("skipped", "build") == 1
    n = len(list((scene / "renders").iterdir()))
    assert sum(r.poses_rendered for r in report.results) == n - 1  # pose 0 was not rendered again
    assert (first.stat().st_mtime_ns, receipts.path("render-0000").stat().st_mtime_ns) == stamp
    assert check_outputs(scene) == []
    assert ShardReader(out / "shards" / f"scene-{seed}.tar").scenes() == [str(seed)]
