"""The scene pipeline's state and its whole-scene steps: spec, mesh, poses, views, plan, blend,
preview, contact, covisibility, manifest and shard (the per-pose steps are in
:mod:`lenscope.generator.pose_steps`; the order and the runner in :mod:`lenscope.generator.pipeline`).

Each step is ``step_<name>(scene) -> StepResult``: it computes its key from its inputs (seed,
settings, the sha256 of its input files), is skipped when its receipt matches, and otherwise writes
its outputs atomically and then its receipt (:mod:`lenscope.generator.receipts`). Inputs the scene
folder lacks are UserErrors naming the file.
"""

from __future__ import annotations

import io
import json
import os
import platform
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lenscope import __version__
from lenscope import scene_folder as sf
from lenscope.atomic import sweep_temporaries, write_bytes, write_text
from lenscope.errors import UserError
from lenscope.generator.blender_jobs import BuildJob, PreviewJob, blender_version, run_worker
from lenscope.generator.presets import RenderSettings
from lenscope.generator.receipts import Receipts, Timer, step_key, write_manifest
from lenscope.scene_records import (
    CameraRecord,
    PoseRecord,
    ViewRecord,
    missing_text,
    pose_matrices,
    read_poses,
    read_views,
    write_poses,
    write_views,
)

if TYPE_CHECKING:
    from lenscope.generator.pipeline import SceneJob
    from lenscope.generator.spec import SceneSpec

#: size and samples of preview.png (never larger than the render itself)
PREVIEW_WIDTH = 512
PREVIEW_SAMPLES = 16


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
            raise UserError(missing_text(self.dir / rel))
        return s

    def spec(self) -> SceneSpec:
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

    def poses(self) -> tuple[CameraRecord, list[PoseRecord]]:
        """The panorama camera and the poses of ``poses.json``."""
        if "poses" not in self._cache:
            from lenscope.camera_models import camera_from_dict

            self._cache["poses"] = read_poses(self.dir, camera_from_dict)
        return self._cache["poses"]

    def c2w(self) -> np.ndarray:
        """(K, 4, 4) float64 camera-to-world matrices of the poses."""
        return pose_matrices(self.poses()[1])

    def views(self) -> list[ViewRecord]:
        """The scene's direct views (``views.json``; none in generation 2)."""
        if self.job.generation != 1:
            return []
        if "views" not in self._cache:
            from lenscope.camera_models import camera_from_dict

            self._cache["views"] = read_views(self.dir, self.poses()[1], camera_from_dict)
        return self._cache["views"]

    def views_of(self, k: int) -> list[ViewRecord]:
        """The direct views of pose ``k``."""
        return [v for v in self.views() if v.pose == k]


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
    from lenscope.generator.asset_furniture import resolve_library

    return resolve_library(config.assets)


def step_spec(scene: Scene) -> StepResult:
    from lenscope.generator.asset_furniture import library_record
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
    from lenscope.generator.poses import place_poses, pose_records
    from lenscope.generator.seeding import stage_rng

    job = scene.job
    camera = camera_for(job.settings)

    def run() -> dict:
        c2w = place_poses(scene.spec(), scene.mesh(), job.poses, stage_rng(job.seed, "poses"))
        write_poses(scene.dir, CameraRecord(camera.to_dict()), pose_records(scene.spec(), c2w))
        for name in ("poses", "views"):
            scene._cache.pop(name, None)
        return {"count": int(len(c2w))}

    inputs = {sf.SPEC: scene.sha(sf.SPEC), sf.MESH: scene.sha(sf.MESH),
              "poses": job.poses.to_dict(), "camera": camera.to_dict()}
    return _single(scene, "poses", inputs, [sf.POSES], run)


def step_views(scene: Scene) -> StepResult:
    """Draw the direct views of every pose (generation 1): ``views.json``."""
    from lenscope.generator.seeding import stage_rng
    from lenscope.generator.views import plan_views

    job = scene.job

    def run() -> dict:
        views = plan_views(scene.c2w(), job.views, stage_rng(job.seed, "views"))
        write_views(scene.dir, views, job.views.to_dict())
        scene._cache.pop("views", None)
        return {"count": len(views)}

    return _single(scene, "views", {sf.POSES: scene.sha(sf.POSES), "views": job.views.to_dict()},
                   [sf.VIEWS], run)


def step_plan(scene: Scene) -> StepResult:
    from lenscope.generator.plan_picture import save_plan

    def run() -> None:
        save_plan(scene.spec(), scene.dir / sf.PLAN, poses=scene.c2w())

    inputs = {sf.SPEC: scene.sha(sf.SPEC), sf.POSES: scene.sha(sf.POSES)}
    return _single(scene, "plan", inputs, [sf.PLAN], run)


def step_blend(scene: Scene) -> StepResult:
    job = scene.job

    def run() -> None:
        library = scene_library(job.config)
        run_worker(BuildJob(spec=str(scene.dir / sf.SPEC), mesh=str(scene.dir / sf.MESH), out=str(scene.dir / sf.BLEND),
                            texture_root=job.texture_root, asset_root=None if library is None else str(library.root)),
                   scene.dir, "blend")

    inputs = {sf.SPEC: scene.sha(sf.SPEC), sf.MESH: scene.sha(sf.MESH),
              "texture_root": job.texture_root}
    return _single(scene, "blend", inputs, [sf.BLEND], run)


def step_preview(scene: Scene) -> StepResult:
    job = scene.job
    width = min(PREVIEW_WIDTH, job.settings.width)
    samples = min(PREVIEW_SAMPLES, job.settings.samples)
    c2w = scene.c2w()[0]

    def run() -> None:
        run_worker(PreviewJob(blend=str(scene.dir / sf.BLEND), out=str(scene.dir / sf.PREVIEW), c2w=c2w.tolist(),
                              width=width, height=width // 2, samples=samples, device=job.settings.device),
                   scene.dir, "preview")

    inputs = {sf.BLEND: scene.sha(sf.BLEND), "c2w": c2w.tolist(), "width": width, "samples": samples,
              "settings": job.settings.to_dict()}
    return _single(scene, "preview", inputs, [sf.PREVIEW], run)


def step_contact(scene: Scene) -> StepResult:
    """The contact sheet of pose 0's pack (generation 1): ``contact.png``."""
    from lenscope.generator.contact_sheet import write_contact_sheet

    views = scene.views_of(0)
    rgbs = [f"{sf.pose_dir(0)}/{sf.RGB}"] + [f"{v.dir}/{sf.RGB}" for v in views]

    def run() -> None:
        write_contact_sheet(scene.dir, [v.to_dict() for v in views], scene.dir / sf.CONTACT, pose=0)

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
