"""Render farm: many scenes as independent, idempotent tasks on a local process pool or a Ray cluster.

Per seed there are three kinds of task, each run as one fresh process
(``python -m lenscope.generator.farm TASK.json``, which itself starts fresh Blender processes through
the Blender worker):

- ``build``  (CPU): spec, meshes, poses, plan, scene.blend, preview, covisibility;
- ``render`` (GPU when present): exact ground truth and Cycles RGB of one block of poses;
- ``finish``: manifest.json and the shard.

A task runs the pipeline's steps (:mod:`lenscope.generator.pipeline`), so it skips every output that
exists and verifies against its receipt and redoes anything else: rerunning a farm after a crash or a
kill carries on where it stopped, and a task whose outputs all verify reports "skipped". The pool is
``concurrent.futures`` threads, each waiting on its task process (the default); with a Ray address the
same task processes are started by Ray tasks (``max_retries`` for a worker that died, retries on a
failed task). Ray is the ``farm`` extra and is imported only when used. Scene directories must be on
storage every node sees (a shared file system) when tasks run on several machines.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lenscope import scene_folder as sf
from lenscope.errors import UserError
from lenscope.scene_records import read_poses

#: poses per render task
DEFAULT_BLOCK = 8
#: environment variable (tests): a render task stops after writing this many pose receipts and waits
STALL_ENV = "LENSCOPE_FARM_STALL_AFTER_POSES"
RESULT_PREFIX = "lenscope-farm-result "
LOG_TAIL_LINES = 15


def parse_seeds(text: str) -> list[int]:
    """Seeds from ``"0-99"``, ``"3"``, ``"1,4,7-9"``; UserError on anything else."""
    seeds: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        try:
            if "-" in part:
                a, b = part.split("-", 1)
                lo, hi = int(a), int(b)
                if lo < 0 or hi < lo:
                    raise ValueError
                seeds.extend(range(lo, hi + 1))
            else:
                v = int(part)
                if v < 0:
                    raise ValueError
                seeds.append(v)
        except ValueError:
            raise UserError(f"seeds: expected non-negative integers or ranges like 0-99, got {text!r}") from None
    return sorted(dict.fromkeys(seeds))


@dataclass(frozen=True)
class Task:
    """One unit of farm work."""

    kind: str  #: build, render or finish
    seed: int
    job: dict  #: the SceneJob as JSON (see job_to_dict)
    poses: tuple[int, ...] = ()  #: pose block of a render task

    @property
    def name(self) -> str:
        if self.kind == "render":
            return f"{self.seed}:render[{self.poses[0]}-{self.poses[-1]}]"
        return f"{self.seed}:{self.kind}"

    @property
    def log_path(self) -> Path:
        tag = self.kind if self.kind != "render" else f"render-{self.poses[0]:04d}-{self.poses[-1]:04d}"
        return Path(self.job["out"]) / "logs" / "farm" / f"{self.seed}-{tag}.log"

    def to_dict(self) -> dict:
        return {"kind": self.kind, "seed": self.seed, "job": self.job, "poses": list(self.poses)}


@dataclass
class TaskResult:
    task: Task
    ok: bool
    status: str  #: done, skipped or failed
    seconds: float
    poses_rendered: int = 0
    render_seconds: float = 0.0
    error: str = ""


def job_to_dict(job: Any) -> dict:
    """A SceneJob as JSON (what a task process needs to rebuild it)."""
    return {"seed": job.seed, "density": job.density, "preset": job.preset, "settings": job.settings.to_dict(),
            "poses": job.poses.to_dict(), "config": job.config.to_dict(), "out": str(job.out),
            "texture_root": job.texture_root, "generation": job.generation,
            "views": None if job.views is None else job.views.to_dict()}


def job_from_dict(d: dict) -> Any:
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.pipeline import SceneJob
    from lenscope.generator.poses import PoseConfig
    from lenscope.generator.presets import RenderSettings
    from lenscope.generator.views import ViewConfig

    return SceneJob(seed=int(d["seed"]), density=d["density"], preset=d["preset"],
                    settings=RenderSettings(**d["settings"]), poses=PoseConfig(**d["poses"]),
                    config=SceneConfig.from_dict(d["config"]), out=Path(d["out"]),
                    texture_root=d.get("texture_root"), generation=int(d.get("generation", 2)),
                    views=None if d.get("views") is None else ViewConfig.from_dict(d["views"]))


# ----------------------------------------------------------------------------- inside a task process
BUILD_STEPS = ("spec", "mesh", "poses", "views", "plan", "blend", "preview", "covisibility")
FINISH_STEPS = ("contact", "manifest", "shard")


def execute(task: dict) -> dict:
    """Run one task in this process; returns its result record (status, units run, render seconds)."""
    from lenscope.generator import pipeline, pose_steps
    from lenscope.generator.scene_steps import Scene

    job = job_from_dict(task["job"])
    job.scene_dir.mkdir(parents=True, exist_ok=True)
    scene = Scene(job)
    results = []
    if task["kind"] == "build":
        results = [pipeline.STEP_FUNCS[s](scene) for s in pipeline.check_steps(BUILD_STEPS, job.generation)]
    elif task["kind"] == "render":
        block = [int(k) for k in task["poses"]]
        stall = int(os.environ.get(STALL_ENV, "0") or 0)
        count = [0]

        def on_pose(k: int) -> None:
            count[0] += 1
            if stall and count[0] >= stall:
                (job.scene_dir / sf.WORK).mkdir(exist_ok=True)
                (job.scene_dir / sf.WORK / "stalled").write_text(f"{os.getpid()}\n")
                while True:  # a worker that hangs mid-task; the test kills it
                    time.sleep(1.0)

        results = [pose_steps.step_groundtruth(scene, block), pose_steps.step_render(scene, block, on_pose=on_pose)]
    elif task["kind"] == "finish":
        results = [pipeline.STEP_FUNCS[s](scene) for s in pipeline.check_steps(FINISH_STEPS, job.generation)]
    else:
        raise ValueError(f"task kind: unknown {task['kind']!r}")
    ran = any(r.status != "skipped" for r in results)
    rendered = sum(r.ran for r in results if r.step == "render")
    render_s = sum(r.seconds for r in results if r.step == "render")
    steps = [{"step": r.step, "status": r.status, "ran": r.ran, "units": r.units, "seconds": round(r.seconds, 3)}
             for r in results]
    return {"status": "done" if ran else "skipped", "poses_rendered": rendered, "render_seconds": render_s,
            "steps": steps}


def run_task_process(task: dict) -> dict:
    """Run ``task`` in a fresh Python process, its output in the task's log; raise RuntimeError on failure."""
    t = Task(task["kind"], task["seed"], task["job"], tuple(task["poses"]))
    log_path = t.log_path
    log_path.parent.mkdir(parents=True, exist_ok=True)
    job_file = log_path.with_suffix(".task.json")
    from lenscope.atomic import write_json

    write_json(job_file, task)
    with open(log_path, "w") as log:
        rc = subprocess.call([sys.executable, "-m", "lenscope.generator.farm", str(job_file)],
                             stdout=log, stderr=subprocess.STDOUT)
    text = log_path.read_text(errors="replace")
    if rc != 0:
        tail = "\n".join(text.splitlines()[-LOG_TAIL_LINES:])
        raise RuntimeError(f"exit code {rc}; log {log_path}:\n{tail}")
    for line in reversed(text.splitlines()):
        if line.startswith(RESULT_PREFIX):
            return json.loads(line[len(RESULT_PREFIX):])
    raise RuntimeError(f"no result line; log {log_path}")


# ------------------------------------------------------------------------------------------ backends
class LocalBackend:
    """A pool of threads, each waiting on one task process at a time."""

    name = "local process pool"

    def __init__(self, workers: int) -> None:
        self.pool = cf.ThreadPoolExecutor(max_workers=workers)

    def submit(self, task: Task) -> Any:
        return self.pool.submit(run_task_process, task.to_dict())

    def wait(self, pending: list) -> tuple[list, list]:
        done, rest = cf.wait(pending, timeout=1.0, return_when=cf.FIRST_COMPLETED)
        return list(done), list(rest)

    def result(self, handle: Any) -> dict:
        return handle.result()

    def close(self) -> None:
        self.pool.shutdown(wait=True)


class RayBackend:
    """The same task processes started by Ray tasks (retried when a worker dies or a task fails)."""

    def __init__(self, address: str | None, max_retries: int, workers: int | None) -> None:
        import ray

        self.ray = ray
        if not ray.is_initialized():
            if address == "auto":
                try:
                    ray.init(address="auto", include_dashboard=False, log_to_driver=False)
                except ConnectionError:
                    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=address, log_to_driver=False)
        self.name = f"Ray ({ray.get_runtime_context().gcs_address})"
        self.remote = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=True)(run_task_process)

    def submit(self, task: Task) -> Any:
        return self.remote.remote(task.to_dict())

    def wait(self, pending: list) -> tuple[list, list]:
        done, rest = self.ray.wait(pending, num_returns=1, timeout=1.0)
        return list(done), list(rest)

    def result(self, handle: Any) -> dict:
        return self.ray.get(handle)

    def close(self) -> None:
        pass


# ------------------------------------------------------------------------------------------- driver
@dataclass
class FarmReport:
    results: list[TaskResult] = field(default_factory=list)
    seconds: float = 0.0
    backend: str = ""
    dataset: Path | None = None  #: the dataset manifest written over <out>/shards (None: no shard)

    def count(self, status: str, kind: str | None = None) -> int:
        return sum(1 for r in self.results if r.status == status and (kind is None or r.task.kind == kind))

    @property
    def failed(self) -> list[TaskResult]:
        return [r for r in self.results if not r.ok]

    def seconds_per_panorama(self) -> float:
        n = sum(r.poses_rendered for r in self.results)
        return sum(r.render_seconds for r in self.results) / n if n else float("nan")

    def table(self) -> str:
        rows = [f"{'task':<8}{'done':>6}{'skipped':>9}{'failed':>8}"]
        for kind in ("build", "render", "finish"):
            rows.append(f"{kind:<8}{self.count('done', kind):>6}{self.count('skipped', kind):>9}"
                        f"{self.count('failed', kind):>8}")
        rows.append(f"{'total':<8}{self.count('done'):>6}{self.count('skipped'):>9}{self.count('failed'):>8}")
        spp = self.seconds_per_panorama()
        panos = sum(r.poses_rendered for r in self.results)
        rows.append(f"panoramas rendered: {panos}, seconds per panorama: "
                    + ("-" if spp != spp else f"{spp:.2f}") + f", wall {self.seconds:.1f} s on {self.backend}")
        if self.dataset is not None:
            rows.append(f"dataset: {self.dataset.parent} (manifest.json, splits.json)")
        return "\n".join(rows)


def _block_tasks(seed: int, job: dict, n_poses: int, block: int) -> list[Task]:
    return [Task("render", seed, job, tuple(range(s, min(s + block, n_poses)))) for s in range(0, n_poses, block)]


def run_farm(
    seeds: Sequence[int],
    *,
    preset: str = "final",
    density: str = "dense",
    out: str | os.PathLike = "out",
    device: str = "auto",
    workers: int | None = None,
    ray_address: str | None = None,
    max_retries: int = 2,
    block: int = DEFAULT_BLOCK,
    config: Any = None,
    show: bool = True,
    generation: int = 2,
) -> FarmReport:
    """Build, render and shard ``seeds``; returns a report. Failures are reported, the others go on."""
    from tqdm import tqdm

    from lenscope.generator.pipeline import make_job

    if block < 1:
        raise UserError(f"block: must be at least 1, got {block}")
    out = Path(out).resolve()  # task processes may start in another working directory (Ray workers)
    jobs = {s: job_to_dict(make_job(s, density=density, preset=preset, out=out, device=device, config=config,
                                    generation=generation))
            for s in seeds}
    workers = workers or max(1, (os.cpu_count() or 1))
    backend = RayBackend(ray_address, max_retries, workers) if ray_address else LocalBackend(workers)
    report = FarmReport(backend=backend.name)
    t0 = time.perf_counter()
    handles: dict[Any, Task] = {}
    remaining_renders: dict[int, int] = {}
    started: dict[Any, float] = {}
    mean: dict[str, list[float]] = {"build": [], "render": [], "finish": []}
    failed_seeds: set[int] = set()

    def submit(task: Task) -> None:
        h = backend.submit(task)
        handles[h] = task
        started[h] = time.perf_counter()

    bar = tqdm(total=len(seeds) * 2, desc="farm", unit="task", disable=not show)
    for s in seeds:
        submit(Task("build", s, jobs[s]))
    try:
        while handles:
            done, _ = backend.wait(list(handles))
            for h in done:
                task = handles.pop(h)
                seconds = time.perf_counter() - started.pop(h)
                try:
                    res = backend.result(h)
                    tr = TaskResult(task, True, res["status"], seconds, res.get("poses_rendered", 0),
                                    res.get("render_seconds", 0.0))
                except Exception as exc:  # a failed task: report it, go on with the others
                    msg = str(exc)
                    tr = TaskResult(task, False, "failed", seconds, error=msg)
                    tqdm.write(f"FAILED seed {task.seed} task {task.name}:\n{_tail(msg)}")
                report.results.append(tr)
                mean[task.kind].append(seconds)
                bar.update(1)
                if tr.ok and task.kind == "build":
                    n = _pose_count(Path(task.job["out"]), task.seed)
                    blocks = _block_tasks(task.seed, task.job, n, block)
                    remaining_renders[task.seed] = len(blocks)
                    bar.total += len(blocks)
                    for b in blocks:
                        submit(b)
                elif tr.ok and task.kind == "render":
                    remaining_renders[task.seed] -= 1
                    if remaining_renders[task.seed] == 0:
                        submit(Task("finish", task.seed, task.job))
                elif not tr.ok and task.kind in ("build", "render") and task.seed not in failed_seeds:
                    failed_seeds.add(task.seed)
                    bar.total -= 1  # its finish task will not come
                bar.set_postfix_str(_eta(mean, handles))
    finally:
        bar.close()
        backend.close()
    from lenscope.generator.pipeline import index_dataset

    report.dataset = index_dataset(out)
    report.seconds = time.perf_counter() - t0
    return report


def _pose_count(out: Path, seed: int) -> int:
    return len(read_poses(out / "scenes" / str(seed))[1])


def _eta(mean: dict[str, list[float]], handles: dict) -> str:
    parts = [f"{k} ~{sum(v) / len(v):.1f}s/task" for k, v in mean.items() if v]
    queued = list(handles.values())
    eta = sum(sum(mean[t.kind]) / len(mean[t.kind]) for t in queued if mean[t.kind])
    return ", ".join(parts) + (f", queued {len(queued)} (~{eta:.0f} task-s left)" if queued else "")


def _tail(text: str) -> str:
    return "\n".join("    " + line for line in text.splitlines()[-LOG_TAIL_LINES:])


def main(argv: list[str] | None = None) -> int:
    """Entry point of a task process: ``python -m lenscope.generator.farm TASK.json``."""
    argv = sys.argv[1:] if argv is None else argv
    task = json.loads(Path(argv[0]).read_text())
    # die with the parent: a killed farm leaves no orphaned task behind
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    result = execute(task)
    print(RESULT_PREFIX + json.dumps(result, sort_keys=True), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
