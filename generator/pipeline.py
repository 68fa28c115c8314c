"""One seed to one finished scene directory: spec, meshes, poses, Blender build, renders, exact ground
truth, preview, covisibility, manifest and shard (`lenscope scene`, `make scene SEED=n`).

Layout of ``<out>/scenes/<seed>/`` is docs/architecture.md's; the shard goes to
``<out>/shards/scene-<seed>.tar``.

Resumability: every output is written atomically (temporary name, then rename) and each step leaves a
receipt in ``.receipts/`` (see :mod:`lenscope.generator.receipts`). A step whose receipt matches its
current inputs and whose outputs still hash to the receipt is skipped; anything else is redone. A run
that is killed leaves finished files and receipts behind and the next run carries on from there.

Bad input (a negative seed, an unknown preset, density or device, a bad config file, a step whose
input files are neither in the scene folder nor made by an earlier step of the run) raises UserError
before anything is written. If a step fails with a UserError (a configuration that cannot be
satisfied) and the scene directory was created by this run, it is removed, so no partial scene is left.

Blender work (build, render, preview) runs in a fresh process each time: ``python -m
lenscope.generator.blender.worker JOB.json`` (:mod:`lenscope.generator.blender_jobs`); its log goes to
``.logs/<step>.log``. The steps themselves are in :mod:`lenscope.generator.scene_steps` (whole-scene
steps) and :mod:`lenscope.generator.pose_steps` (per-pose ground truth and renders).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lenscope import __version__
from lenscope import scene_folder as sf
from lenscope.errors import UserError
from lenscope.generator import pose_steps, scene_steps
from lenscope.generator.poses import PoseConfig, pose_config_for
from lenscope.generator.presets import DEVICES, RenderSettings
from lenscope.generator.presets import preset as get_preset
from lenscope.generator.scene_steps import Scene, StepResult
from lenscope.generator.vocabulary import DENSITIES
from lenscope.scene_records import WRITTEN_BY, missing_text

#: the steps, in order; ``steps=`` of make_scene takes a subset
STEPS: tuple[str, ...] = (
    "spec", "mesh", "poses", "views", "plan", "blend", "groundtruth", "render", "preview", "contact",
    "covisibility", "manifest", "shard",
)
#: the steps of first-generation scenes only (direct views and their contact sheet)
GENERATION1_STEPS = ("views", "contact")
GENERATIONS = (1, 2)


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


STEP_FUNCS: dict[str, Callable[..., StepResult]] = {
    "spec": scene_steps.step_spec, "mesh": scene_steps.step_mesh, "poses": scene_steps.step_poses,
    "views": scene_steps.step_views, "plan": scene_steps.step_plan, "blend": scene_steps.step_blend,
    "groundtruth": pose_steps.step_groundtruth, "render": pose_steps.step_render,
    "preview": scene_steps.step_preview, "contact": scene_steps.step_contact,
    "covisibility": scene_steps.step_covisibility, "manifest": scene_steps.step_manifest,
    "shard": scene_steps.step_shard,
}
#: the scene-folder files each step reads (the first-generation steps also read views.json)
STEP_INPUTS: dict[str, tuple[str, ...]] = {
    "spec": (), "mesh": (sf.SPEC,), "poses": (sf.SPEC, sf.MESH), "views": (sf.POSES,), "plan": (sf.SPEC, sf.POSES),
    "blend": (sf.SPEC, sf.MESH), "groundtruth": (sf.MESH, sf.POSES), "render": (sf.POSES, sf.BLEND),
    "preview": (sf.POSES, sf.BLEND), "contact": (sf.POSES, sf.VIEWS), "covisibility": (sf.MESH, sf.POSES),
    "manifest": (), "shard": (sf.MANIFEST,),
}
#: the per-pose steps that also read the direct views of a first-generation scene
VIEW_STEPS = ("groundtruth", "render")


def check_steps(steps: Sequence[str] | None, generation: int = 2) -> tuple[str, ...]:
    """The steps to run, in pipeline order (the first-generation steps only for generation 1)."""
    if steps is not None:
        bad = [s for s in steps if s not in STEPS]
        if bad:
            raise UserError(f"steps: unknown {bad}, expected some of {', '.join(STEPS)}")
    return tuple(s for s in STEPS if (steps is None or s in steps)
                 and (generation == 1 or s not in GENERATION1_STEPS))


def check_inputs(scene_dir: Path, steps: Sequence[str], generation: int = 2) -> None:
    """UserError naming the first input file of ``steps`` (in pipeline order) that is neither in
    ``scene_dir`` nor written by an earlier step of ``steps``; so a run that cannot finish writes nothing."""
    made: set[str] = set()
    for step in steps:
        needs = STEP_INPUTS[step] + ((sf.VIEWS,) if generation == 1 and step in VIEW_STEPS else ())
        for rel in needs:
            if WRITTEN_BY[rel] not in made and not (scene_dir / rel).is_file():
                raise UserError(missing_text(scene_dir / rel))
        made.add(step)


def run_scene(job: SceneJob, steps: Sequence[str] | None = None, *, show: bool = True) -> list[StepResult]:
    """Run ``steps`` (default all) of ``job`` in order; returns what each step did."""
    from tqdm import tqdm

    steps = check_steps(steps, job.generation)
    check_inputs(job.scene_dir, steps, job.generation)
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
