"""The farm: a render worker killed mid-task, then a real local Ray cluster on a tiny seed range that
resumes the killed scene (no corrupt output, no finished work redone) and builds another one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from lenscope.atomic import TMP_MARK, is_temporary
from lenscope.errors import UserError
from lenscope.generator.farm import STALL_ENV, parse_seeds, run_farm
from lenscope.generator.receipts import Receipts, check_outputs, load_manifest
from lenscope.shards.exr import read_exr
from lenscope.shards.reader import ShardReader

CONFIG_TOML = "rooms = [1, 1]\n"
KILLED = 23


def test_parse_seeds() -> None:
    assert parse_seeds("0-3") == [0, 1, 2, 3]
    assert parse_seeds("5,1,2-3") == [1, 2, 3, 5]
    for bad in ("a", "-1", "4-2", ""):
        with pytest.raises(UserError):
            parse_seeds(bad)


def test_task_jobs_carry_the_generation() -> None:
    from lenscope.generator.farm import job_from_dict, job_to_dict
    from lenscope.generator.pipeline import make_job

    for generation in (1, 2):
        job = make_job(3, preset="test", out="o", generation=generation)
        back = job_from_dict(job_to_dict(job))
        assert back == job and back.meta() == job.meta()
    assert job_from_dict(job_to_dict(make_job(3, preset="test", generation=1))).views.max_long_side == 48


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """A farm run (local pool, one seed) whose render task hangs after one pose and is killed with the
    whole process group: the farm, its task process and the Blender worker."""
    tmp = tmp_path_factory.mktemp("farm")
    config = tmp / "scene.toml"
    config.write_text(CONFIG_TOML)
    out = tmp / "out"
    scene = out / "scenes" / str(KILLED)
    cmd = [sys.executable, "-m", "lenscope", "farm", "--seeds", str(KILLED), "--preset", "test", "--density",
           "sparse", "--out", str(out), "--device", "CPU", "--workers", "1", "--block", "3", "--config",
           str(config), "--quiet"]
    proc = subprocess.Popen(cmd, env={**os.environ, STALL_ENV: "1"}, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    marker = scene / ".work" / "stalled"
    try:
        deadline = time.monotonic() + 180
        while not marker.exists():
            assert proc.poll() is None, "the farm ended before the render task stalled"
            assert time.monotonic() < deadline, "the render task never stalled"
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    marker.unlink()
    first = scene / "renders" / "0000" / "rgb.exr"
    receipt = Receipts(scene).path("render-0000")
    return {"out": out, "config": config, "scene": scene, "first": first, "receipt": receipt,
            "stamp": (first.stat().st_mtime_ns, receipt.stat().st_mtime_ns)}


@pytest.mark.blender
@pytest.mark.cycles
def test_a_killed_render_task_leaves_finished_poses_and_no_partial_file(killed) -> None:
    scene = killed["scene"]
    finished = sorted(k for k in Receipts(scene).all() if k.startswith("render-"))
    assert finished == ["render-0000"]
    assert Receipts(scene).done("render-0000", Receipts(scene).load("render-0000")["key"])
    assert not (scene / "manifest.json").exists()
    for p in scene.rglob("*.exr"):  # no partial file under a final name: every EXR decodes
        read_exr(p)
    # the Blender worker renders ahead of the receipts: a write cut off by the kill is left only
    # under its hidden temporary name, outside every manifest (the scene's finish sweeps it)
    assert all(is_temporary(p) for p in scene.rglob("*") if p.is_file() and TMP_MARK in p.name)


@pytest.mark.blender
@pytest.mark.cycles
@pytest.mark.ray
def test_ray_farm_resumes_the_killed_scene_and_builds_another(killed) -> None:
    """A real local Ray cluster on seeds [KILLED - 1, KILLED]: the killed scene finishes without
    rendering its finished pose again; the other is built from scratch."""
    import ray

    out, scene = killed["out"], killed["scene"]
    seeds = [KILLED - 1, KILLED]
    stale = scene / "renders" / "0001" / f".rgb.exr{TMP_MARK}99999999"  # a write killed mid-way, for sure
    stale.parent.mkdir(parents=True, exist_ok=True)
    stale.write_bytes(b"partial")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        report = run_farm(seeds, preset="test", density="sparse", out=out, device="CPU", ray_address="auto",
                          block=3, config=killed["config"], show=False)
    finally:
        ray.shutdown()
    assert report.backend.startswith("Ray")
    assert not report.failed, [r.error for r in report.failed]
    by = {(r.task.seed, r.task.kind): r for r in report.results}
    assert by[(KILLED, "build")].status == "skipped" and by[(KILLED - 1, "build")].status == "done"
    assert report.count("done", "finish") == 2 and report.seconds_per_panorama() > 0
    n = len(list((scene / "renders").iterdir()))
    assert by[(KILLED, "render")].poses_rendered == n - 1  # pose 0 was not rendered again
    assert (killed["first"].stat().st_mtime_ns, killed["receipt"].stat().st_mtime_ns) == killed["stamp"]
    for seed in seeds:
        d = out / "scenes" / str(seed)
        assert check_outputs(d) == []
        assert not [p for p in d.rglob("*") if TMP_MARK in p.name]  # the finish swept the killed writes
        renders = [r for r in load_manifest(d)["outputs"] if r.endswith("/rgb.exr")]
        assert len(renders) == len(list((d / "renders").iterdir())) >= 2
        assert ShardReader(out / "shards" / f"scene-{seed}.tar").scenes() == [str(seed)]
    assert "seconds per panorama" in report.table()
