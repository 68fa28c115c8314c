"""One seed to one finished scene directory: spec, meshes, poses, Blender build, renders, exact ground
truth, preview, covisibility, manifest and shard (`lenscope scene`, `make scene SEED=n`).

Layout of ``<out>/scenes/<seed>/`` is docs/architecture.md's; the shard goes to
``<out>/shards/scene-<seed>.tar``.

Resumability: every output is written atomically (temporary name, then rename) and each step leaves a
receipt in ``.receipts/`` (see :mod:`lenscope.generator.manifest`). A step whose receipt matches its
current inputs and whose outputs still hash to the receipt is skipped; anything else is redone. A run
that is killed leaves finished files and receipts behind and the next run carries on from there.

Bad input (a negative seed, an unknown preset, density or device, a bad config file) raises
UserError before anything is written. If a step fails with a UserError (a configuration that cannot be
satisfied) and the scene directory was created by this run, it is removed, so no partial scene is left.

Blender work (build, render, preview) runs in a fresh process each time: ``python -m
lenscope.generator.blender.worker JOB.json``; its log goes to ``.logs/<step>.log``.
"""

from __future__ import annotations

import io
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lenscope import __version__
from lenscope import scene_folder as sf
from lenscope.atomic import sweep_temporaries, write_bytes, write_json, write_text
from lenscope.errors import UserError
from lenscope.generator.manifest import Receipts, Timer, step_key, write_manifest
from lenscope.generator.poses import PoseConfig, load_poses, place_poses, pose_config_for, poses_record
from lenscope.generator.presets import DEVICES, RenderSettings
from lenscope.generator.presets import preset as get_preset
from lenscope.generator.vocabulary import DENSITIES

#: the steps, in order; ``steps=`` of make_scene takes a subset
STEPS: tuple[str, ...] = (
    "spec", "mesh", "poses", "views", "plan", "blend", "groundtruth", "render", "preview", "contact",
    "covisibility", "manifest", "shard",
)
#: the steps of first-generation scenes only (direct views and their contact sheet)
GENERATION1_STEPS = ("views", "contact")
GENERATIONS = (1, 2)
#: size and samples of preview.png (never larger than the render itself)
PREVIEW_WIDTH = 512
PREVIEW_SAMPLES = 16
WORKER = "lenscope.generator.blender.worker"


@dataclass(frozen=True)
class SceneJob:
    """Everything that determines one scene's outputs (validated by :func:`make_job`)."""

    seed: int  #: scene seed (non-negative)
    density: str  #: "sparse" or "dense"
    preset: str  #: render preset name (test, preview, final)
    settings: RenderSettings  #: render settings (preset with the chosen device)
    poses: PoseConfig  #: pose placement
    config: Any  #: SceneConfig of the generator
    out: Path  #: output root (scenes/ and shards/ below it)
    texture_root: str | None = None  #: optional CC0 texture library
    generation: int = 2  #: 2: panoramas only; 1: panoramas plus direct pinhole and fisheye views
    views: Any = None  #: ViewConfig of the direct views (generation 1)

    @property
    def scene_dir(self) -> Path:
        return self.out / "scenes" / str(self.seed)

    @property
    def shard_path(self) -> Path:
        return self.out / "shards" / f"scene-{self.seed}.tar"

    def meta(self) -> dict:
        """The manifest's record of how this scene was made (no timings: it is reproducible)."""
        return {
            "generator_version": __version__,
            "seed": self.seed,
            "density": self.density,
            "preset": self.preset,
            "settings": self.settings.to_dict(),
            "poses_config": self.poses.to_dict(),
            "scene_config": self.config.to_dict(),
            "generation": self.generation,
            **({"views_config": self.views.to_dict()} if self.generation == 1 else {}),
        }


def make_job(
    seed: Any,
    *,
    density: str = "dense",
    preset: str = "preview",
    out: str | os.PathLike = "out",
    device: str = "auto",
    config: Any = None,
    settings: RenderSettings | None = None,
    poses: PoseConfig | None = None,
    generation: int = 2,
) -> SceneJob:
    """Validate the user's choices into a SceneJob; UserError names the first bad one."""
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.seeding import check_seed
    from lenscope.generator.views import view_config_for

    seed = check_seed(seed)
    if density not in DENSITIES:
        raise UserError(f"density: unknown {density!r}, expected one of {', '.join(DENSITIES)}")
    base = settings if settings is not None else get_preset(preset)
    if device not in DEVICES:
        raise UserError(f"device: unknown {device!r}, expected one of {', '.join(DEVICES)}")
    if isinstance(config, (str, os.PathLike)):
        config = SceneConfig.from_file(config)
    if isinstance(generation, bool) or generation not in GENERATIONS:
        raise UserError(f"generation: expected 1 or 2, got {generation!r}")
    config = (config or SceneConfig()).replace(density=density)
    return SceneJob(seed=seed, density=density, preset=preset, settings=base.replace(device=device),
                    poses=poses or pose_config_for(preset), config=config, out=Path(out), generation=generation,
                    views=view_config_for(preset) if generation == 1 else None)


# ---------------------------------------------------------------------------------------- helpers
def bpy_command(code: str) -> list[str]:
    """The command line that runs Python ``code`` where ``import bpy`` works.

    Normally this interpreter (the bpy module is installed beside lenscope). Inside a Blender
    application, whose bundled Python cannot import bpy in a child process, the add-on sets
    ``LENSCOPE_BLENDER`` to Blender's executable and the code runs in ``blender --background``.
    """
    blender = os.environ.get("LENSCOPE_BLENDER")
    if blender:
        return [blender, "--background", "--factory-startup", "--python-exit-code", "1", "--python-expr", code]
    return [sys.executable, "-c", code]


def blender_version() -> str:
    """Blender's version string, asked of a fresh process (bpy is imported only in generator/blender)."""
    try:
        r = subprocess.run(bpy_command("import bpy; print(bpy.app.version_string)"),
                           capture_output=True, text=True, timeout=300)
        return r.stdout.strip().splitlines()[-1] if r.returncode == 0 and r.stdout.strip() else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_worker(job: dict, workdir: str | os.PathLike, name: str | None = None,
               on_line: Callable[[str], None] | None = None, *, timeout: float | None = None,
               env: dict | None = None) -> dict:
    """Run one Blender worker job (:mod:`lenscope.generator.blender.worker`) in a fresh process.

    The one launcher of Blender work: the pipeline, the farm, the add-on (through ``LENSCOPE_BLENDER``,
    :func:`bpy_command`), the benchmarks and the tests use it. The job goes to
    ``<workdir>/.work/<name>.json`` (``name`` defaults to the job's kind), the worker's output to
    ``<workdir>/.logs/<name>.log`` and, line by line, to ``on_line``. Returns the job's result record
    (``job["result"]``, by default ``<workdir>/.work/<name>.result.json``). A failed or timed-out job
    raises RuntimeError with the worker's ``error:`` line and the log's tail.
    """
    import threading

    workdir = Path(workdir)
    name = name or str(job.get("kind", "job"))
    work, logs = workdir / sf.WORK, workdir / sf.LOGS
    work.mkdir(parents=True, exist_ok=True)
    logs.mkdir(parents=True, exist_ok=True)
    job = {**job, "result": str(job.get("result") or work / f"{name}.result.json")}
    job_path = work / f"{name}.json"
    write_json(job_path, job)
    log_path = logs / f"{name}.log"
    lines: list[str] = []
    code = (f"import runpy, sys; sys.argv = ['worker', {str(job_path)!r}]; "
            f"runpy.run_module({WORKER!r}, run_name='__main__')")
    with open(log_path, "w") as log:
        proc = subprocess.Popen(bpy_command(code), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                bufsize=1, env=None if env is None else {**os.environ, **env})
        timer = threading.Timer(timeout, proc.kill) if timeout else None
        if timer is not None:
            timer.start()
        try:
            assert proc.stdout is not None
            for line in proc.stdout:
                log.write(line)
                log.flush()
                lines.append(line)
                if on_line is not None:
                    on_line(line.rstrip("\n"))
            rc = proc.wait()
        finally:
            if timer is not None:
                timer.cancel()
    if rc != 0:
        errors = [ln.strip() for ln in lines if ln.startswith("error:")]
        why = errors[-1] if errors else (f"killed after {timeout} s" if timeout and rc < 0 else "no error line")
        raise RuntimeError(f"blender worker {name!r} failed with exit code {rc}: {why} (log {log_path})\n"
                           + "".join(lines[-20:]))
    return json.loads(Path(job["result"]).read_text("utf-8"))




def npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.ascontiguousarray(arr), version=(1, 0), allow_pickle=False)
    return buf.getvalue()


def camera_for(settings: RenderSettings):
    """The Equirectangular camera model of the panoramas."""
    from lenscope.camera_models.equirectangular import Equirectangular

    return Equirectangular(width=settings.width, height=settings.height)


# ------------------------------------------------------------------------------------------ state
@dataclass
class StepResult:
    step: str
    status: str  #: "done" (ran), "skipped" (verified) or "partial" (some of its units ran)
    seconds: float
    units: int = 1  #: work units (poses for render/groundtruth)
    ran: int = 0  #: units that ran


@dataclass
class Scene:
    """A scene directory being built: the job, its receipts and lazily loaded inputs."""

    job: SceneJob
    receipts: Receipts = field(init=False)
    _cache: dict = field(default_factory=dict, init=False)

    def __post_init__(self) -> None:
        self.receipts = Receipts(self.job.scene_dir)

    @property
    def dir(self) -> Path:
        return self.job.scene_dir

    def sha(self, rel: str) -> str:
        s = self.receipts.sha(rel)
        if s is None:
            raise UserError(f"{self.dir / rel}: missing (run the earlier steps first)")
        return s

    def spec(self):
        if "spec" not in self._cache:
            from lenscope.generator.spec import SceneSpec

            self._cache["spec"] = SceneSpec.load(self.dir / sf.SPEC)
        return self._cache["spec"]

    def mesh(self):
        if "mesh" not in self._cache:
            from lenscope.generator.meshes import SceneMesh

            self._cache["mesh"] = SceneMesh.load(self.dir / sf.MESH)
        return self._cache["mesh"]

    def face_instance(self) -> np.ndarray:
        """(F,) uint16 instance id of every mesh face (``groundtruth.face_instance_ids``)."""
        if "face_instance" not in self._cache:
            from lenscope.generator.groundtruth import face_instance_ids

            self._cache["face_instance"] = face_instance_ids(self.mesh())
        return self._cache["face_instance"]

    def caster(self):
        if "caster" not in self._cache:
            from lenscope.generator.groundtruth import RayCaster

            self._cache["caster"] = RayCaster(self.mesh())
        return self._cache["caster"]

    def c2w(self) -> np.ndarray:
        return load_poses(json.loads((self.dir / sf.POSES).read_text()))

    def views(self) -> list[dict]:
        """The scene's direct views (``views.json``; none in generation 2)."""
        if self.job.generation != 1:
            return []
        if "views" not in self._cache:
            from lenscope.generator.views import load_views

            path = self.dir / sf.VIEWS
            if not path.is_file():
                raise UserError(f"{path}: missing: a first-generation scene needs its views step first")
            self._cache["views"] = load_views(json.loads(path.read_text()), path)
        return self._cache["views"]

    def views_of(self, k: int) -> list[dict]:
        """The direct views of pose ``k``."""
        return [v for v in self.views() if v["pose"] == k]


# ------------------------------------------------------------------------------------------ steps
def _single(scene: Scene, step: str, key_inputs: dict, outputs: list[str], fn: Callable[[], dict | None]) -> StepResult:
    key = step_key(key_inputs)
    if scene.receipts.done(step, key):
        return StepResult(step, "skipped", 0.0)
    with Timer() as t:
        extra = fn() or {}
    scene.receipts.write(step, key, outputs, t.seconds, **extra)
    return StepResult(step, "done", t.seconds, 1, 1)


def scene_library(config: Any):
    """The CC0 asset library that ``config.assets`` names (None: procedural furniture only)."""
    from lenscope.generator.catalog import resolve_library

    return resolve_library(config.assets)


def step_spec(scene: Scene) -> StepResult:
    from lenscope.generator.catalog import library_record
    from lenscope.generator.spec import generate_spec
    from lenscope.generator.textures import scene_textures

    job = scene.job
    library = scene_library(job.config)

    def run() -> None:
        spec = generate_spec(job.seed, job.config, library=library,
                             textures=scene_textures(job.texture_root, library))
        write_text(scene.dir / sf.SPEC, spec.to_json())
        scene._cache.pop("spec", None)

    return _single(scene, "spec", {"seed": job.seed, "config": job.config.to_dict(), "version": __version__,
                                   "assets": library_record(library), "texture_root": job.texture_root},
                   [sf.SPEC], run)


def step_mesh(scene: Scene) -> StepResult:
    """``mesh.npz`` and its instance table ``objects.json`` (generator/objects_index.py)."""
    from lenscope.generator.meshes import build_meshes
    from lenscope.generator.objects_index import OBJECTS_FORMAT, write_objects
    from lenscope.generator.spec import SceneSpec

    def run() -> None:
        spec = SceneSpec.from_json((scene.dir / sf.SPEC).read_text())
        mesh = build_meshes(spec)
        mesh.save(scene.dir / sf.MESH)
        write_objects(scene.dir / sf.OBJECTS, spec, mesh)
        for name in ("mesh", "caster", "face_instance"):
            scene._cache.pop(name, None)

    return _single(scene, "mesh", {sf.SPEC: scene.sha(sf.SPEC), "objects": OBJECTS_FORMAT},
                   [sf.MESH, sf.OBJECTS], run)


def step_poses(scene: Scene) -> StepResult:
    from lenscope.generator.seeding import stage_rng

    job = scene.job
    camera = camera_for(job.settings)

    def run() -> dict:
        c2w = place_poses(scene.spec(), scene.mesh(), job.poses, stage_rng(job.seed, "poses"))
        write_json(scene.dir / sf.POSES, poses_record(scene.spec(), c2w, camera))
        return {"count": int(len(c2w))}

    inputs = {sf.SPEC: scene.sha(sf.SPEC), sf.MESH: scene.sha(sf.MESH),
              "poses": job.poses.to_dict(), "camera": camera.to_dict()}
    return _single(scene, "poses", inputs, [sf.POSES], run)


def step_views(scene: Scene) -> StepResult:
    """Draw the direct views of every pose (generation 1): ``views.json``."""
    from lenscope.generator.seeding import stage_rng
    from lenscope.generator.views import plan_views, views_record

    job = scene.job

    def run() -> dict:
        views = plan_views(scene.c2w(), job.views, stage_rng(job.seed, "views"))
        write_json(scene.dir / sf.VIEWS, views_record(views, job.views))
        scene._cache.pop("views", None)
        return {"count": len(views)}

    return _single(scene, "views", {sf.POSES: scene.sha(sf.POSES), "views": job.views.to_dict()},
                   [sf.VIEWS], run)


def step_plan(scene: Scene) -> StepResult:
    from lenscope.generator.plan import save_plan

    def run() -> None:
        save_plan(scene.spec(), scene.dir / sf.PLAN, poses=scene.c2w())

    inputs = {sf.SPEC: scene.sha(sf.SPEC), sf.POSES: scene.sha(sf.POSES)}
    return _single(scene, "plan", inputs, [sf.PLAN], run)


def step_blend(scene: Scene) -> StepResult:
    job = scene.job

    def run() -> None:
        library = scene_library(job.config)
        run_worker({"kind": "build", "spec": str(scene.dir / sf.SPEC), "mesh": str(scene.dir / sf.MESH),
                    "out": str(scene.dir / sf.BLEND), "texture_root": job.texture_root,
                    "asset_root": None if library is None else str(library.root)}, scene.dir, "blend")

    inputs = {sf.SPEC: scene.sha(sf.SPEC), sf.MESH: scene.sha(sf.MESH),
              "texture_root": job.texture_root}
    return _single(scene, "blend", inputs, [sf.BLEND], run)


def _pose_keys(scene: Scene, kind: str, indices: Sequence[int]) -> dict[int, str]:
    c2w = scene.c2w()
    job = scene.job
    if kind == "groundtruth":
        base = {sf.MESH: scene.sha(sf.MESH), "camera": camera_for(job.settings).to_dict(), "labels": list(sf.LABELS)}
    else:
        base = {sf.BLEND: scene.sha(sf.BLEND), "settings": job.settings.to_dict(), "albedo": sf.ALBEDO}
    return {k: step_key({**base, "c2w": c2w[k].tolist()}) for k in indices}


def _view_keys(scene: Scene, kind: str, views: Sequence[dict]) -> dict[str, str]:
    if kind == "groundtruth":
        base = {sf.MESH: scene.sha(sf.MESH), "labels": list(sf.LABELS)}
    else:
        base = {sf.BLEND: scene.sha(sf.BLEND), "settings": scene.job.settings.to_dict(), "albedo": sf.ALBEDO}
    return {view_step(v): step_key({**base, "camera": v["camera"], "c2w": v["c2w"]}) for v in views}


def view_step(view: dict) -> str:
    """The receipt suffix of one direct view: ``<pppp>-<name>``."""
    return f"{sf.pose_name(view['pose'])}-{view['name']}"


def pose_indices(scene: Scene, block: Sequence[int] | None = None) -> list[int]:
    n = len(scene.c2w())
    return list(range(n)) if block is None else [k for k in block if 0 <= k < n]


def step_groundtruth(scene: Scene, block: Sequence[int] | None = None, progress: Any = None) -> StepResult:
    """Exact depth, rays, mask, normals, classes and instances of every pose (or of ``block``) and of
    their direct views, in this process: one ray cast per render."""
    from lenscope.camera_models import camera_from_dict
    from lenscope.generator.groundtruth import render_groundtruth, write_groundtruth
    from lenscope.generator.views import view_dir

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
                    rel = view_dir(v)
                    write_json(scene.dir / rel / sf.CAMERA, {"camera": v["camera"], "c2w": v["c2w"]})
                    cast(rel, np.asarray(v["c2w"], dtype=np.float64), camera_from_dict(v["camera"]),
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
    ran = len(set(todo) | {v["pose"] for v in vtodo})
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
    job = {"kind": "render", "blend": str(scene.dir / sf.BLEND), "poses": c2w[todo].tolist(),
           "names": names, "out_dir": str(scene.dir / sf.RENDERS), "settings": scene.job.settings.to_dict(),
           "result": str(result)}
    _run_with_receipts(scene, job, f"render-{names[0]}-{names[-1]}", len(todo), receipt)
    _record_renderer(scene, result)


def _run_with_receipts(scene: Scene, job: dict, name: str, n: int, receipt: Callable[[int, float], None]) -> None:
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


def _render_views(scene: Scene, views: list[dict], keys: dict[str, str]) -> None:
    """The Cycles direct views ``views`` in one Blender process, a receipt per finished view."""
    from lenscope.generator.views import view_dir

    def receipt(i: int, seconds: float) -> None:
        v = views[i]
        scene.receipts.write(f"render-{view_step(v)}", keys[view_step(v)],
                             [f"{view_dir(v)}/{name}" for name in sf.RENDERED], seconds)

    first, final = view_step(views[0]), view_step(views[-1])
    result = scene.dir / sf.WORK / f"views-{first}-{final}.result.json"
    job = {"kind": "views", "blend": str(scene.dir / sf.BLEND), "out_dir": str(scene.dir),
           "views": [{"dir": view_dir(v), "camera": v["camera"], "c2w": v["c2w"]} for v in views],
           "settings": scene.job.settings.to_dict(), "result": str(result)}
    _run_with_receipts(scene, job, f"views-{first}-{final}", len(views), receipt)
    _record_renderer(scene, result)


def step_preview(scene: Scene) -> StepResult:
    job = scene.job
    width = min(PREVIEW_WIDTH, job.settings.width)
    samples = min(PREVIEW_SAMPLES, job.settings.samples)
    c2w = scene.c2w()[0]

    def run() -> None:
        run_worker({"kind": "preview", "blend": str(scene.dir / sf.BLEND), "c2w": c2w.tolist(),
                    "out": str(scene.dir / sf.PREVIEW), "width": width, "height": width // 2,
                    "samples": samples, "device": job.settings.device}, scene.dir, "preview")

    inputs = {sf.BLEND: scene.sha(sf.BLEND), "c2w": c2w.tolist(), "width": width, "samples": samples,
              "settings": job.settings.to_dict()}
    return _single(scene, "preview", inputs, [sf.PREVIEW], run)


def step_contact(scene: Scene) -> StepResult:
    """The contact sheet of pose 0's pack (generation 1): ``contact.png``."""
    from lenscope.generator.contact_sheet import write_contact_sheet
    from lenscope.generator.views import view_dir

    views = scene.views_of(0)
    rgbs = [f"{sf.pose_dir(0)}/{sf.RGB}"] + [f"{view_dir(v)}/{sf.RGB}" for v in views]

    def run() -> None:
        write_contact_sheet(scene.dir, views, scene.dir / sf.CONTACT, pose=0)

    return _single(scene, "contact", {rel: scene.sha(rel) for rel in rgbs}, [sf.CONTACT], run)


def step_covisibility(scene: Scene) -> StepResult:
    from lenscope.shards.covisibility import offline_covisibility

    def run() -> None:
        m = scene.mesh()
        cov = offline_covisibility(m.vertices, m.faces, m.face_solid, scene.c2w()[:, :3, 3])
        write_bytes(scene.dir / sf.COVISIBILITY, npy_bytes(cov.astype(np.float32)))

    inputs = {sf.MESH: scene.sha(sf.MESH), sf.POSES: scene.sha(sf.POSES)}
    return _single(scene, "covisibility", inputs, [sf.COVISIBILITY], run)


def manifest_meta(scene: Scene) -> dict:
    """Versions, device and settings recorded in manifest.json."""
    import trimesh

    renderer = scene.dir / sf.WORK / "renderer.json"
    if renderer.exists():
        info = json.loads(renderer.read_text())
    else:
        info = {"device": scene.job.settings.device, "blender_version": blender_version()}
    return {
        **scene.job.meta(),
        "blender_version": info["blender_version"],
        "device": info["device"],
        "versions": {"lenscope": __version__, "blender": info["blender_version"],
                     "python": platform.python_version(), "numpy": np.__version__, "trimesh": trimesh.__version__},
        "platform": f"{platform.system()} {platform.machine()}",
    }


def step_manifest(scene: Scene) -> StepResult:
    """``manifest.json`` of the finished scene; first the temporary files of writes that were
    killed mid-write are removed (every task of the scene is over when it finishes)."""
    with Timer() as t:
        sweep_temporaries(scene.dir)
        path = scene.dir / sf.MANIFEST
        before = path.read_bytes() if path.exists() else None
        write_manifest(scene.dir, manifest_meta(scene))
    changed = before != path.read_bytes()
    return StepResult("manifest", "done" if changed else "skipped", t.seconds, 1, int(changed))


def step_shard(scene: Scene) -> StepResult:
    from lenscope.shards.writer import write_shard

    shard = scene.job.shard_path
    rel = os.path.relpath(shard, scene.dir)

    def run() -> None:
        write_shard([scene.dir], shard)

    return _single(scene, "shard", {sf.MANIFEST: scene.sha(sf.MANIFEST)}, [rel, rel + ".index.json"], run)


STEP_FUNCS: dict[str, Callable[..., StepResult]] = {
    "spec": step_spec, "mesh": step_mesh, "poses": step_poses, "views": step_views, "plan": step_plan,
    "blend": step_blend, "groundtruth": step_groundtruth, "render": step_render, "preview": step_preview,
    "contact": step_contact,
    "covisibility": step_covisibility, "manifest": step_manifest, "shard": step_shard,
}


def check_steps(steps: Sequence[str] | None, generation: int = 2) -> tuple[str, ...]:
    """The steps to run, in pipeline order (the first-generation steps only for generation 1)."""
    if steps is not None:
        bad = [s for s in steps if s not in STEPS]
        if bad:
            raise UserError(f"steps: unknown {bad}, expected some of {', '.join(STEPS)}")
    return tuple(s for s in STEPS if (steps is None or s in steps)
                 and (generation == 1 or s not in GENERATION1_STEPS))


def run_scene(job: SceneJob, steps: Sequence[str] | None = None, *, show: bool = True) -> list[StepResult]:
    """Run ``steps`` (default all) of ``job`` in order; returns what each step did."""
    from tqdm import tqdm

    steps = check_steps(steps, job.generation)
    created = not job.scene_dir.exists()
    job.scene_dir.mkdir(parents=True, exist_ok=True)
    scene = Scene(job)
    results: list[StepResult] = []
    bar = tqdm(total=len(steps), desc=f"scene {job.seed}", unit="step", disable=not show, leave=True)
    try:
        for name in steps:
            bar.set_postfix_str(name)
            if name in ("groundtruth", "render"):
                n = len(scene.c2w())
                with tqdm(total=n, desc=f"  {name}", unit="pose", disable=not show, leave=False) as pbar:
                    res = STEP_FUNCS[name](scene, progress=pbar.update)
            else:
                res = STEP_FUNCS[name](scene)
            results.append(res)
            bar.update(1)
        if "shard" in steps:
            index_dataset(job.out)
    except UserError:
        if created:
            shutil.rmtree(job.scene_dir, ignore_errors=True)
        raise
    finally:
        bar.close()
    return results


def index_dataset(out: str | os.PathLike) -> Path | None:
    """Write ``<out>/shards/manifest.json`` and ``splits.json`` over every shard there (the dataset
    folder that ``lenscope train`` reads); None when there is no shard yet."""
    from lenscope.shards.dataset import write_dataset_index

    folder = Path(out) / "shards"
    if not any(folder.glob("*.tar")):
        return None
    return write_dataset_index(folder)[0]


def summary_table(results: list[StepResult]) -> str:
    """A plain-text table of the steps: status, units run, seconds."""
    rows = [f"{'step':<14}{'status':<9}{'ran':>9}{'seconds':>10}"]
    for r in results:
        rows.append(f"{r.step:<14}{r.status:<9}{f'{r.ran}/{r.units}':>9}{r.seconds:>10.2f}")
    rows.append(f"{'total':<14}{'':<9}{'':>9}{sum(r.seconds for r in results):>10.2f}")
    return "\n".join(rows)


def make_scene(
    seed: int,
    *,
    density: str = "dense",
    preset: str = "preview",
    out: str | os.PathLike = "out",
    device: str = "auto",
    config: Any = None,
    steps: Sequence[str] | None = None,
    show: bool = False,
    generation: int = 2,
) -> Path:
    """Generate, render and shard one scene into ``<out>/scenes/<seed>/``; returns that directory.

    Idempotent: a finished scene is verified step by step and nothing that verifies is redone.
    Raises UserError (nothing written) for a bad seed, density, preset, device or config.
    """
    job = make_job(seed, density=density, preset=preset, out=out, device=device, config=config,
                   generation=generation)
    run_scene(job, steps, show=show)
    return job.scene_dir
