"""The groundtruth step's labels survive a kill -9: a pipeline process killed in the middle of the step
leaves finished renders with receipts; the next run redoes only the rest and every file (labels,
objects.json and the old ground truth) is byte-identical to an uninterrupted run. No Blender needed:
only the spec, mesh, poses and groundtruth steps run."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lenscope import scene_folder as sf
from lenscope.atomic import sha256_file
from lenscope.generator.config import SceneConfig
from lenscope.generator.pipeline import make_job, run_scene
from lenscope.generator.poses import PoseConfig
from lenscope.generator.presets import RenderSettings

pytestmark = [pytest.mark.slow]

SEED = 3
STEPS = ["spec", "mesh", "poses", "groundtruth"]
#: large enough panoramas that a cast takes a noticeable time, so the kill lands between poses
SETTINGS = RenderSettings(width=1024, height=512, samples=1, device="CPU")
POSES = PoseConfig(min_count=5, max_count=5)

SCRIPT = """
import sys
from lenscope.generator.config import SceneConfig
from lenscope.generator.pipeline import make_job, run_scene
from lenscope.generator.poses import PoseConfig
from lenscope.generator.presets import RenderSettings
job = make_job(3, density="sparse", preset="test", out=sys.argv[1], device="CPU", config=SceneConfig(rooms=(1, 2)),
               settings=RenderSettings(width=1024, height=512, samples=1, device="CPU"),
               poses=PoseConfig(min_count=5, max_count=5))
run_scene(job, ["groundtruth"], show=False)
"""


def _job(out: Path):
    return make_job(SEED, density="sparse", preset="test", out=out, device="CPU", config=SceneConfig(rooms=(1, 2)),
                    settings=SETTINGS, poses=POSES)


def _hashes(scene_dir: Path) -> dict[str, str]:
    return {p.relative_to(scene_dir).as_posix(): sha256_file(p) for p in sorted(scene_dir.rglob("*"))
            if p.is_file() and not p.relative_to(scene_dir).parts[0].startswith(".")}


def test_kill_9_in_the_groundtruth_step_resumes_to_the_same_bytes(tmp_path) -> None:
    ref = _job(tmp_path / "ref")
    run_scene(ref, STEPS, show=False)
    job = _job(tmp_path / "killed")
    # the same spec, mesh and poses (with their receipts), without any ground truth yet
    shutil.copytree(ref.scene_dir, job.scene_dir,
                    ignore=lambda d, names: [n for n in names if n == sf.RENDERS or n.startswith("groundtruth-")])
    assert all(r.status == "skipped" for r in run_scene(job, STEPS[:3], show=False))
    first = job.scene_dir / sf.RECEIPTS / "groundtruth-0000.json"
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(job.out)], start_new_session=True)
    deadline = time.monotonic() + 120
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    done = sorted(p.stem for p in (job.scene_dir / sf.RECEIPTS).glob("groundtruth-*.json"))
    assert first.exists() and len(done) < 5, done  # killed after pose 0, before the last pose
    results = {r.step: r for r in run_scene(job, STEPS, show=False)}
    assert results["spec"].status == results["mesh"].status == results["poses"].status == "skipped"
    assert results["groundtruth"].ran == 5 - len(done)
    assert _hashes(job.scene_dir) == _hashes(ref.scene_dir)
    labels = {f"{sf.pose_dir(k)}/{n}" for k in range(5) for n in sf.LABELS}
    assert labels <= set(_hashes(job.scene_dir)) and sf.OBJECTS in _hashes(job.scene_dir)
    # every receipt lists its render's labels, and a lost label file is cast again
    (job.scene_dir / sf.pose_dir(2) / sf.INSTANCE).unlink()
    again = {r.step: r for r in run_scene(job, STEPS, show=False)}
    assert again["groundtruth"].ran == 1 and again["mesh"].status == "skipped"
    assert _hashes(job.scene_dir) == _hashes(ref.scene_dir)
