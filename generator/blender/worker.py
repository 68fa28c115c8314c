"""One Blender job in a fresh process: ``python -m lenscope.generator.blender.worker JOB.json``.

The job file holds one of the typed jobs of :mod:`lenscope.generator.blender_jobs` (build, render,
views, preview), read back through :func:`~lenscope.generator.blender_jobs.job_from_json`, which checks
every field. Prints ``progress i/n`` lines on stdout; writes the job's ``result`` record atomically;
exits 0, or prints one ``error: ...`` line on stderr and exits 1. It is started by
:func:`lenscope.generator.blender_jobs.run_worker`, the one launcher of Blender work.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from lenscope.atomic import write_json
from lenscope.generator.blender_jobs import BuildJob, PreviewJob, RenderJob, ViewsJob, WorkerJob, job_from_json


def _load_mesh(path: str):
    try:
        from lenscope.generator.meshes import SceneMesh  # the layout helper's loader, when present

        return SceneMesh.load(path)
    except ImportError:
        return path


def _progress(i: int, n: int) -> None:
    print(f"progress {i}/{n}", flush=True)


def run_job(job: WorkerJob) -> dict:
    """Run one job in this process (imports bpy) and return its result record."""
    if isinstance(job, BuildJob):
        from lenscope.generator.blender.build import build_blend
        from lenscope.generator.spec import SceneSpec

        spec = SceneSpec.load(job.spec)
        _progress(0, 1)
        res = build_blend(spec, _load_mesh(job.mesh), job.out, texture_root=job.texture_root,
                          asset_root=job.asset_root, exposure=job.exposure)
        _progress(1, 1)
        return res
    if isinstance(job, RenderJob):
        from lenscope.generator.blender.render import render_panoramas
        from lenscope.generator.presets import RenderSettings

        poses = np.load(job.poses) if isinstance(job.poses, str) else np.asarray(job.poses, dtype=np.float64)
        info: dict = {}
        paths = render_panoramas(job.blend, poses, job.out_dir, RenderSettings(**job.settings), names=job.names,
                                 progress=_progress, cycles_depth=job.cycles_depth, albedo=job.albedo, info=info)
        info["outputs"] = [str(p) for p in paths]
        print(f"device {info['device']}", flush=True)
        return info
    if isinstance(job, ViewsJob):
        from lenscope.generator.blender.render import render_views
        from lenscope.generator.presets import RenderSettings

        info = {}
        paths = render_views(job.blend, job.views, job.out_dir, RenderSettings(**job.settings), progress=_progress,
                             cycles_depth=job.cycles_depth, albedo=job.albedo, info=info)
        info["outputs"] = [str(p) for p in paths]
        print(f"device {info['device']}", flush=True)
        return info
    if isinstance(job, PreviewJob):
        from lenscope.generator.blender.render import render_preview

        _progress(0, 1)
        render_preview(job.blend, None if job.c2w is None else np.asarray(job.c2w, dtype=np.float64), job.out,
                       job.width, job.height, job.samples, device=job.device, threads=job.threads)
        _progress(1, 1)
        return {"out": job.out}
    raise TypeError(f"job: not a worker job ({type(job).__name__})")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("error: usage: python -m lenscope.generator.blender.worker JOB.json", file=sys.stderr)
        return 1
    try:
        job = job_from_json(json.loads(Path(argv[0]).read_text("utf-8")))
        result = run_job(job)
        if job.result:
            write_json(job.result, result)
    except Exception as exc:  # one line for the farm's log tail
        msg = " ".join(f"{type(exc).__name__}: {exc}".split())
        print(f"error: {msg}", file=sys.stderr, flush=True)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
