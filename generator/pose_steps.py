"""The pipeline's per-pose steps: exact ground truth (in this process) and Cycles renders (in one
Blender worker), each pose and each direct view a unit with its own receipt, so that a killed step
keeps the units it finished and a block of poses (the farm's tasks) runs alone.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lenscope import scene_folder as sf
from lenscope.atomic import write_json
from lenscope.generator.blender_jobs import RenderJob, ViewsJob, run_worker
from lenscope.generator.receipts import Timer, step_key
from lenscope.generator.scene_steps import Scene, StepResult, camera_for
from lenscope.scene_records import CameraRecord, ViewRecord, write_camera


def _pose_keys(scene: Scene, kind: str, indices: Sequence[int]) -> dict[int, str]:
    c2w = scene.c2w()
    job = scene.job
    if kind == "groundtruth":
        base = {sf.MESH: scene.sha(sf.MESH), "camera": camera_for(job.settings).to_dict(), "labels": list(sf.LABELS)}
    else:
        base = {sf.BLEND: scene.sha(sf.BLEND), "settings": job.settings.to_dict(), "albedo": sf.ALBEDO}
    return {k: step_key({**base, "c2w": c2w[k].tolist()}) for k in indices}


def _view_keys(scene: Scene, kind: str, views: Sequence[ViewRecord]) -> dict[str, str]:
    if kind == "groundtruth":
        base = {sf.MESH: scene.sha(sf.MESH), "labels": list(sf.LABELS)}
    else:
        base = {sf.BLEND: scene.sha(sf.BLEND), "settings": scene.job.settings.to_dict(), "albedo": sf.ALBEDO}
    return {view_step(v): step_key({**base, "camera": v.camera, "c2w": v.c2w.tolist()}) for v in views}


def view_step(view: ViewRecord) -> str:
    """The receipt suffix of one direct view: ``<pppp>-<name>``."""
    return f"{sf.pose_name(view.pose)}-{view.name}"


def pose_indices(scene: Scene, block: Sequence[int] | None = None) -> list[int]:
    n = len(scene.c2w())
    return list(range(n)) if block is None else [k for k in block if 0 <= k < n]


def step_groundtruth(scene: Scene, block: Sequence[int] | None = None, progress: Any = None) -> StepResult:
    """Exact depth, rays, mask, normals, classes and instances of every pose (or of ``block``) and of
    their direct views, in this process: one ray cast per render."""
    from lenscope.camera_models import camera_from_dict
    from lenscope.generator.groundtruth import render_groundtruth, write_groundtruth

    indices = pose_indices(scene, block)
    keys = _pose_keys(scene, "groundtruth", indices)
    views = [v for k in indices for v in scene.views_of(k)]
    vkeys = _view_keys(scene, "groundtruth", views)
    vtodo = {view_step(v) for v in views if not scene.receipts.done(f"groundtruth-{view_step(v)}", vkeys[view_step(v)])}
    todo = [k for k in indices if not scene.receipts.done(f"groundtruth-{sf.pose_name(k)}", keys[k])
            or any(view_step(v) in vtodo for v in scene.views_of(k))]
    camera = camera_for(scene.job.settings)
    c2w = scene.c2w()

    def cast(rel: str, matrix: np.ndarray, cam: Any, step: str, key: str, extra: list[str]) -> None:
        with Timer() as tk:
            gt = render_groundtruth(scene.mesh(), matrix, cam, caster=scene.caster(),
                                    face_instance=scene.face_instance())
            names = write_groundtruth(scene.dir / rel, gt)
        scene.receipts.write(step, key, [f"{rel}/{name}" for name in names] + extra, tk.seconds)

    with Timer() as t:
        for k in todo:
            if not scene.receipts.done(f"groundtruth-{sf.pose_name(k)}", keys[k]):
                cast(sf.pose_dir(k), c2w[k], camera, f"groundtruth-{sf.pose_name(k)}", keys[k], [])
            for v in scene.views_of(k):
                if view_step(v) in vtodo:
                    rel = v.dir
                    write_camera(scene.dir / rel, CameraRecord(v.camera, v.c2w))
                    cast(rel, v.c2w, camera_from_dict(v.camera),
                         f"groundtruth-{view_step(v)}", vkeys[view_step(v)], [f"{rel}/{sf.CAMERA}"])
            if progress is not None:
                progress(1)
    status = "skipped" if not todo else ("done" if len(todo) == len(indices) else "partial")
    return StepResult("groundtruth", status, t.seconds, len(indices), len(todo))


def step_render(scene: Scene, block: Sequence[int] | None = None, progress: Any = None,
                on_pose: Callable[[int], None] | None = None) -> StepResult:
    """Cycles RGB and diffuse-colour albedo of every pose (or of ``block``) in one fresh Blender process
    (persistent data).

    Each pose's receipt is written as soon as the worker reports it finished, so a killed render
    keeps the poses it completed.
    """
    indices = pose_indices(scene, block)
    keys = _pose_keys(scene, "render", indices)
    todo = [k for k in indices if not scene.receipts.done(f"render-{sf.pose_name(k)}", keys[k])]
    views = [v for k in indices for v in scene.views_of(k)]
    vkeys = _view_keys(scene, "render", views)
    vtodo = [v for v in views if not scene.receipts.done(f"render-{view_step(v)}", vkeys[view_step(v)])]
    if not todo and not vtodo:
        return StepResult("render", "skipped", 0.0, len(indices), 0)
    with Timer() as t:
        if todo:
            _render_panoramas(scene, todo, keys, progress, on_pose)
        if vtodo:
            _render_views(scene, vtodo, vkeys)
    ran = len(set(todo) | {v.pose for v in vtodo})
    return StepResult("render", "done" if ran == len(indices) else "partial", t.seconds, len(indices), ran)


def _render_panoramas(scene: Scene, todo: list[int], keys: dict[int, str], progress: Any,
                      on_pose: Callable[[int], None] | None) -> None:
    """The Cycles panoramas of poses ``todo`` in one Blender process, a receipt per finished pose."""
    c2w = scene.c2w()
    names = [sf.pose_name(k) for k in todo]

    def receipt(i: int, seconds: float) -> None:
        k = todo[i]
        scene.receipts.write(f"render-{sf.pose_name(k)}", keys[k],
                             [f"{sf.pose_dir(k)}/{name}" for name in sf.RENDERED], seconds)
        if progress is not None:
            progress(1)
        if on_pose is not None:
            on_pose(k)

    result = scene.dir / sf.WORK / f"render-{names[0]}-{names[-1]}.result.json"
    job = RenderJob(blend=str(scene.dir / sf.BLEND), poses=c2w[todo].tolist(), names=names,
                    out_dir=str(scene.dir / sf.RENDERS), settings=scene.job.settings.to_dict(), result=str(result))
    _run_with_receipts(scene, job, f"render-{names[0]}-{names[-1]}", len(todo), receipt)
    _record_renderer(scene, result)


def _run_with_receipts(scene: Scene, job: RenderJob | ViewsJob, name: str, n: int, receipt: Callable[[int, float], None]) -> None:
    """Run a Blender job of ``n`` units, calling ``receipt(i, seconds)`` once per unit as soon as the
    worker's ``progress i/n`` line says it is finished (a killed job keeps the units it completed)."""
    done: set[int] = set()
    last = [time.perf_counter()]

    def finish(i: int, seconds: float) -> None:
        if i not in done:
            receipt(i, seconds)
            done.add(i)

    def on_line(line: str) -> None:
        if line.startswith("progress "):
            count = int(line.split()[1].split("/")[0])
            now = time.perf_counter()
            for i in range(len(done), min(count, n)):
                finish(i, now - last[0])
            last[0] = now

    run_worker(job, scene.dir, name, on_line)
    for i in range(n):
        finish(i, 0.0)


def _record_renderer(scene: Scene, result: Path) -> None:
    info = json.loads(result.read_text())
    write_json(scene.dir / sf.WORK / "renderer.json",
               {"device": info.get("device", scene.job.settings.device),
                "blender_version": info.get("blender_version", "unknown")})


def _render_views(scene: Scene, views: list[ViewRecord], keys: dict[str, str]) -> None:
    """The Cycles direct views ``views`` in one Blender process, a receipt per finished view."""
    def receipt(i: int, seconds: float) -> None:
        v = views[i]
        scene.receipts.write(f"render-{view_step(v)}", keys[view_step(v)],
                             [f"{v.dir}/{name}" for name in sf.RENDERED], seconds)

    first, final = view_step(views[0]), view_step(views[-1])
    result = scene.dir / sf.WORK / f"views-{first}-{final}.result.json"
    job = ViewsJob(blend=str(scene.dir / sf.BLEND), out_dir=str(scene.dir),
                   views=[{"dir": v.dir, "camera": v.camera, "c2w": v.c2w.tolist()} for v in views],
                   settings=scene.job.settings.to_dict(), result=str(result))
    _run_with_receipts(scene, job, f"views-{first}-{final}", len(views), receipt)
    _record_renderer(scene, result)
