"""`lenscope verify --seed n`: regenerate a scene in a temporary directory and compare it with the one
on disk, category by category.

- The files on disk must hash to their manifest (a tampered or damaged output fails here).
- Every catalog object's asset must be in the asset library with the sha256 the spec recorded (the
  ``assets`` row names each one that is missing or changed; nothing is regenerated then).
- spec, meshes, objects.json, poses, depth, rays, masks, the labels (normals, semantic, instance) and
  covisibility must be bit-identical to the regenerated ones.
- RGB and albedo (and the preview) must be bit-identical when the device and the Blender version are
  the same; across devices or versions the PSNR of every panorama must be at least 75 dB (peak: the
  reference panorama's maximum, so the figure is scale-free for HDR images).
- scene.blend and plan.png are reported, not required (Blender and matplotlib embed build details).
"""

from __future__ import annotations

import fnmatch
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lenscope import scene_folder as sf
from lenscope.atomic import sha256_file
from lenscope.cli_checks import existing_dir, existing_file, output_dir, read_json
from lenscope.errors import UserError

if TYPE_CHECKING:
    from lenscope.generator.pipeline import SceneJob

#: minimum PSNR (dB) of RGB across devices or Blender versions (the paper's figure)
MIN_PSNR_DB = 75.0
#: category -> fnmatch patterns of scene-relative paths (``*`` also matches ``/``: ``renders/*/depth.exr``
#: covers the direct views' folders too); order is the report's
CATEGORIES: dict[str, tuple[str, ...]] = {
    "spec": (sf.SPEC,),
    "meshes": (sf.MESH,),
    "poses": (sf.POSES,),
    "views": (sf.VIEWS, f"{sf.RENDERS}/*/views/*/{sf.CAMERA}"),
    "depth": (f"{sf.RENDERS}/*/{sf.DEPTH}",),
    "rays": (f"{sf.RENDERS}/*/{sf.RAYS}",),
    "masks": (f"{sf.RENDERS}/*/{sf.MASK}",),
    "normals": (f"{sf.RENDERS}/*/{sf.NORMAL}",),
    "semantic": (f"{sf.RENDERS}/*/{sf.SEMANTIC}",),
    "instance": (f"{sf.RENDERS}/*/{sf.INSTANCE}",),
    "objects": (sf.OBJECTS,),
    "covisibility": (sf.COVISIBILITY,),
    "rgb": (f"{sf.RENDERS}/*/{sf.RGB}",),
    "albedo": (f"{sf.RENDERS}/*/{sf.ALBEDO}",),
    "preview": (sf.PREVIEW,),
    "contact": (sf.CONTACT,),
    "plan": (sf.PLAN,),
    "blend": (sf.BLEND,),
}
IMAGES = ("rgb", "albedo", "preview", "contact")
INFO = ("plan", "blend")


@dataclass
class Row:
    category: str
    files: int
    identical: int
    status: str  #: PASS, FAIL or INFO
    detail: str = ""


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """PSNR in dB of ``b`` against the reference ``a`` with the peak set to ``max(a)`` (inf if equal)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    mse = float(np.mean((a - b) ** 2))
    if mse == 0.0:
        return float("inf")
    peak = max(float(np.max(np.abs(a))), 1e-12)
    return 10.0 * np.log10(peak * peak / mse)


def _image(path: Path) -> np.ndarray:
    if path.suffix == ".exr":
        from lenscope.shards.exr import read_exr

        ch = read_exr(path)
        return np.stack([ch[c] for c in ("R", "G", "B")], axis=-1)
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"))


def compare_scenes(original: Path, regenerated: Path, same_renderer: bool) -> list[Row]:
    """Compare two scene directories (both with manifests) category by category."""
    from lenscope.generator.receipts import load_manifest

    ref = load_manifest(original)["outputs"]
    new = load_manifest(regenerated)["outputs"]
    rows = []
    for cat, patterns in CATEGORIES.items():
        rels = sorted({r for r in set(ref) | set(new) if any(fnmatch.fnmatch(r, p) for p in patterns)})
        if not rels and cat in ("views", "contact"):
            continue  # a second-generation scene has no direct views
        same = 0
        missing = []
        worst = float("inf")
        for rel in rels:
            a, b = original / rel, regenerated / rel
            if not a.is_file() or not b.is_file():
                missing.append(rel)
                continue
            if sha256_file(a) == sha256_file(b):
                same += 1
            elif cat in IMAGES and not same_renderer:
                worst = min(worst, psnr(_image(a), _image(b)))
        n = len(rels)
        if missing:
            rows.append(Row(cat, n, same, "FAIL", f"missing: {', '.join(missing[:3])}"))
        elif cat in INFO:
            rows.append(Row(cat, n, same, "INFO", "not required to be bit-identical"))
        elif cat in IMAGES and not same_renderer:
            ok = same == n or worst >= MIN_PSNR_DB
            rows.append(Row(cat, n, same, "PASS" if ok else "FAIL",
                            f"min PSNR {worst:.1f} dB (need {MIN_PSNR_DB:.0f}, other device/Blender)"))
        else:
            rows.append(Row(cat, n, same, "PASS" if same == n else "FAIL",
                            "bit-identical" if same == n else f"{n - same} file(s) differ"))
    return rows


def _job_from_manifest(seed: int, man: dict, path: Path, out: Path) -> SceneJob:
    """The SceneJob that regenerates a scene from its manifest; UserError naming a bad field."""
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.pipeline import SceneJob
    from lenscope.generator.poses import PoseConfig
    from lenscope.generator.presets import RenderSettings
    from lenscope.generator.views import ViewConfig

    for key, kind in (("outputs", dict), ("density", str), ("preset", str), ("settings", dict),
                      ("poses_config", dict), ("scene_config", dict), ("device", str), ("blender_version", str)):
        if not isinstance(man.get(key), kind):
            want = "a table" if kind is dict else "a string"
            raise UserError(f"{path}: {key}: missing or not {want}")
    fields = {}
    for key, cls in (("settings", RenderSettings), ("poses_config", PoseConfig)):
        try:
            fields[key] = cls(**man[key])
        except (TypeError, ValueError, UserError) as exc:
            raise UserError(f"{path}: {key}: {exc}") from None
    generation = man.get("generation", 2)
    if generation not in (1, 2) or (generation == 1 and not isinstance(man.get("views_config"), dict)):
        raise UserError(f"{path}: generation: expected 2, or 1 with a views_config table")
    try:
        views = ViewConfig.from_dict(man["views_config"]) if generation == 1 else None
    except (TypeError, ValueError, UserError) as exc:
        raise UserError(f"{path}: views_config: {exc}") from None
    return SceneJob(seed=seed, density=man["density"], preset=man["preset"], settings=fields["settings"],
                    poses=fields["poses_config"], config=SceneConfig.from_dict(man["scene_config"],
                                                                            source=f"{path}: scene_config"),
                    out=out, generation=generation, views=views)


def assets_row(scene_dir: Path, config) -> Row | None:
    """The ``assets`` row: every catalog object of the scene's spec is in the asset library that
    ``config.assets`` names, with the recorded sha256 (``asset_check.check_assets``); None for a
    scene without catalog furniture."""
    from lenscope.generator.asset_check import check_assets
    from lenscope.generator.asset_furniture import resolve_library
    from lenscope.generator.spec import SceneSpec

    try:
        spec = SceneSpec.load(scene_dir / sf.SPEC).to_dict()
    except UserError as exc:
        return Row("assets", 0, 0, "FAIL", str(exc))
    n = sum(1 for ob in spec.get("objects", []) if "asset" in ob)
    if n == 0:
        return None
    problems = check_assets(spec, resolve_library(config.assets))
    if problems:
        more = f" (+{len(problems) - 3} more)" if len(problems) > 3 else ""
        return Row("assets", n, n - len(problems), "FAIL", "; ".join(problems[:3]) + more)
    return Row("assets", n, n, "PASS", "catalog furniture as recorded")


def verify_scene(seed: int, out: str | Path = "out", *, workdir: str | Path | None = None,
                 show: bool = False) -> list[Row]:
    """Regenerate scene ``seed`` of ``out`` from its manifest's settings and compare; returns the rows.

    The regenerated scene goes to a temporary directory, or to ``workdir`` (kept, and resumable: a
    second verify against the same ``workdir`` reuses what verifies there).
    """
    from lenscope.generator.pipeline import STEPS, run_scene
    from lenscope.generator.receipts import check_outputs, load_manifest
    from lenscope.generator.seeding import check_seed

    seed = check_seed(seed)
    existing_dir(out, "output folder")
    original = existing_dir(Path(out) / "scenes" / str(seed), "scene folder")
    read_json(existing_file(original / sf.MANIFEST, "manifest"))
    if workdir is not None:
        output_dir(workdir)
    man = load_manifest(original)
    recorded = _job_from_manifest(seed, man, original / sf.MANIFEST, Path(out))
    bad = check_outputs(original)
    rows = [Row("receipts", len(man["outputs"]), len(man["outputs"]) - len(bad), "FAIL" if bad else "PASS",
                "; ".join(bad[:3]) if bad else "every output hashes to manifest.json")]
    assets = assets_row(original, recorded.config)
    if assets is not None:
        rows.append(assets)
        if assets.status == "FAIL":  # the catalog furniture cannot be regenerated: nothing to compare
            return rows
    with tempfile.TemporaryDirectory(prefix="lenscope-verify-") as tmp:
        job = _job_from_manifest(seed, man, original / sf.MANIFEST,
                                 Path(str(workdir) if workdir is not None else tmp))
        run_scene(job, [s for s in STEPS if s != "shard"], show=show)
        new = load_manifest(job.scene_dir)
        same_renderer = new["device"] == man["device"] and new["blender_version"] == man["blender_version"]
        rows += compare_scenes(original, job.scene_dir, same_renderer)
    return rows


def format_rows(rows: list[Row]) -> str:
    out = [f"{'category':<14}{'files':>6}{'same':>6}  {'status':<8}detail"]
    out += [f"{r.category:<14}{r.files:>6}{r.identical:>6}  {r.status:<8}{r.detail}" for r in rows]
    return "\n".join(out)
