"""`make bench-render`: seconds per panorama per preset, the pipeline's overhead against a bare Cycles
render, the cost of the exact ground truth, and quality per time (PSNR against a high-sample reference).

Runs on one generated dense scene (seed 0). The plain final render (3072x1536 at 128 samples) takes about
an hour per panorama on a 2-core CPU, so on such a machine the final presets are estimated from a measured
render at reduced resolution and the same samples, scaled by the pixel count (stated in the output).

The quality part compares the plain presets (``final-plain``: 128 samples, ``gen1-plain``: 64) against the
presets' adaptive sampling + OpenImageDenoise settings (``final``, ``gen1``) and a few alternatives, in one
Blender process (scene synced once, like the later poses of a render task), times measured back to back
and including the denoiser, and says whether the goal holds: PSNR >= plain at <= 1/3 of its time.
``--quality-only`` runs only that part and replaces only its subsection of docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from lenscope.generator import blender_jobs, pipeline, pose_steps, scene_steps
from lenscope.generator.farm import DEFAULT_BLOCK as pipeline_block
from lenscope.generator.presets import RenderSettings, preset
from lenscope.shards.exr import read_exr

from _perf import PERF, machine, table, write_section

SEED = 0
POSES = 2
REPEATS = 3
#: final-preset estimate: render at this width (same samples) and scale by the pixel count
FINAL_PROBE_WIDTH = 384
#: quality study resolution and reference samples (reduced on a CPU machine; at 128 px the fixed cost of a
#: render, about 1.5 s on a 2-core CPU, is too large a share of a denoised render's time to compare)
QUALITY_WIDTH = 256
REFERENCE_SAMPLES = 1024
#: the decisive plain/preset pairs are rendered this many times, alternating (median reported)
QUALITY_REPEATS = 2
#: goal: the preset's PSNR at least the plain render's, in at most this share of its time
GOAL_RATIO = 1 / 3

BARE = """
import json, sys, time
import numpy as np
from lenscope.generator.blender.render import render_panoramas
from lenscope.generator.presets import RenderSettings
job = json.loads(open(sys.argv[1]).read())
render_panoramas(job["blend"], np.asarray(job["poses"]), job["out_dir"], RenderSettings(**job["settings"]),
                 names=job["names"])
"""


QUALITY = r"""
import json, sys, time
import numpy as np
from lenscope.generator.blender.render import open_blend, apply_settings, select_device, render_equirect
from lenscope.generator.verify import psnr
from lenscope.generator.presets import RenderSettings
job = json.loads(open(sys.argv[1]).read())
scene = open_blend(job["blend"])
c2w = np.asarray(job["c2w"])
def render(settings):
    apply_settings(scene, RenderSettings(**settings))
    select_device(scene, "CPU")
    t0 = time.perf_counter()
    rgb, _ = render_equirect(scene, c2w)  # Cycles render incl. the denoiser, EXR written and read back
    return rgb, time.perf_counter() - t0
render(job["warmup"])  # scene sync and BVH once (persistent data)
ref, t_ref = render(job["reference"])
out = {"reference_s": t_ref, "runs": []}
for name, settings in job["runs"]:
    rgb, t = render(settings)
    out["runs"].append({"name": name, "psnr": psnr(ref, rgb), "seconds": t})
    print(f"{name}: {out['runs'][-1]['psnr']:.2f} dB {t:.2f} s", file=sys.stderr, flush=True)
open(job["result"], "w").write(json.dumps(out))
"""


def describe(s: RenderSettings) -> str:
    """Short sampling description of ``s``: "128 samples" or "adaptive + OIDN, 16 samples max"."""
    if not (s.adaptive or s.denoise):
        return f"{s.samples} samples"
    parts = []
    if s.adaptive:
        parts.append("adaptive" + (f" {s.adaptive_threshold:g}" if s.adaptive_threshold != 0.01 else "")
                     + (f" min {s.adaptive_min_samples}" if s.adaptive_min_samples else ""))
    if s.denoise:
        parts.append("OIDN" + ("" if s.denoise_passes == "RGB_ALBEDO_NORMAL" else f" {s.denoise_passes}")
                     + ("" if s.denoise_prefilter == "ACCURATE" else f" prefilter {s.denoise_prefilter}")
                     + ("" if s.denoise_quality == "HIGH" else f" {s.denoise_quality}"))
    if not s.light_tree:
        parts.append("no light tree")
    return " + ".join(parts) + f", {s.samples} samples" + (" max" if s.adaptive else "")


def quality_study(d: Path, blend: Path, c2w: np.ndarray) -> list[str]:
    """Quality per time at QUALITY_WIDTH: the plain presets against the chosen ones; markdown lines."""
    size = dict(width=QUALITY_WIDTH, height=QUALITY_WIDTH // 2, device="CPU")
    final, gen1 = preset("final").replace(**size), preset("gen1").replace(**size)
    pairs = {"final": (preset("final-plain").replace(**size), final),
             "gen1": (preset("gen1-plain").replace(**size), gen1)}
    runs = []
    for _ in range(QUALITY_REPEATS):  # the decisive pairs, back to back
        for name, (plain, chosen) in pairs.items():
            runs += [(f"{name}-plain", plain), (name, chosen)]
    alternatives = [final.replace(samples=s) for s in (4, 12, 24, 32)]
    alternatives += [final.replace(denoise_passes="RGB"), final.replace(denoise_quality="BALANCED"),
                     final.replace(light_tree=False),
                     final.replace(samples=128, adaptive_threshold=0.05, adaptive_min_samples=16)]
    runs += [(describe(a), a) for a in alternatives]
    fixed = final.replace(samples=1, adaptive=False, denoise=False)
    runs.append(("fixed", fixed))
    job_path, result = d / ".work" / "quality.json", d / ".work" / "quality.result.json"
    job_path.write_text(json.dumps({
        "blend": str(blend), "c2w": np.asarray(c2w).tolist(), "result": str(result),
        "warmup": fixed.to_dict(), "reference": final.replace(samples=REFERENCE_SAMPLES, adaptive=False,
                                                              denoise=False).to_dict(),
        "runs": [[n, s.to_dict()] for n, s in runs]}))
    p = subprocess.run([sys.executable, "-c", QUALITY, str(job_path)], capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"quality study failed (exit {p.returncode}):\n{(p.stdout + p.stderr)[-3000:]}")
    out = json.loads(result.read_text())
    by = {}
    for r in out["runs"]:
        by.setdefault(r["name"], []).append(r)
    t_fixed = float(np.median([r["seconds"] for r in by["fixed"]]))
    med = {n: (float(np.median([r["psnr"] for r in rs])), float(np.median([r["seconds"] for r in rs])))
           for n, rs in by.items()}
    t128, t64 = med["final-plain"][1], med["gen1-plain"][1]

    def row(label, name, base):
        p, t = med[name]
        n = len(by[name])
        return [label, f"{p:.2f}", f"{t:.2f}" + (f" (median of {n})" if n > 1 else ""),
                f"{t / base:.2f}", f"{(t - t_fixed) / (base - t_fixed):.2f}"]

    rows = [row(f"`final-plain`: {describe(pairs['final'][0])}", "final-plain", t128),
            row(f"**`final`: {describe(final)}**", "final", t128),
            row(f"`gen1-plain`: {describe(pairs['gen1'][0])}", "gen1-plain", t64),
            row(f"**`gen1`: {describe(gen1)}**", "gen1", t64)]
    rows += [row(f"alternative: {describe(a)}", describe(a), t128) for a in alternatives]
    rows.append(["fixed cost of one render (1 sample, no denoiser)", "", f"{t_fixed:.2f}", "", ""])
    lines = [f"### Quality per time ({QUALITY_WIDTH}x{QUALITY_WIDTH // 2}, reduced on this CPU machine; reference "
             f"{REFERENCE_SAMPLES} plain samples, {out['reference_s']:.0f} s)", "",
             f"Machine: {machine()}. One pose, one Blender process (scene synced once), renders back to back; "
             f"seconds are the Cycles render including the denoiser. \"time / plain\" is against the plain "
             f"render of the same preset (the alternatives: against `final-plain`); \"net\" first subtracts "
             f"the fixed cost of a render ({t_fixed:.2f} s here), which vanishes at full resolution.", "",
             table(["render", "PSNR dB", "seconds", "time / plain", "net time / plain"], rows), ""]
    for name, base in (("final", t128), ("gen1", t64)):
        plain, chosen = pairs[name]
        (pp, _), (pc, tc) = med[f"{name}-plain"], med[name]
        ok = pc >= pp and tc <= GOAL_RATIO * base
        lines.append(f"- `{name}` ({describe(chosen)}) against `{name}-plain` ({plain.samples} samples): PSNR "
                     f"{pc:.2f} vs {pp:.2f} dB, time {tc / base:.2f}x (net {(tc - t_fixed) / (base - t_fixed):.2f}x)"
                     f": goal (PSNR >= plain, time <= 1/3) {'met' if ok else 'NOT met'}.")
    lines += ["", "The `final` and `gen1` presets use these adaptive + OpenImageDenoise settings; `final-plain` "
              "and `gen1-plain` keep plain sampling (docs/rendering.md, \"Sampling and denoising\")."]
    return lines


def write_quality_only(lines: list[str]) -> None:
    """Replace only the quality subsection of the render section of docs/performance.md."""
    text = PERF.read_text() if PERF.exists() else ""
    m = re.search(r"<!-- bench:render -->\n## [^\n]*\n\n(.*?)<!-- /bench:render -->", text, re.S)
    body = m.group(1) if m else ""
    body = re.split(r"^### Quality per time", body, flags=re.M)[0]
    write_section("render", "Rendering (bench_render)", body + "\n".join(lines))


def worker_render(scene_dir: Path, blend: Path, c2w: np.ndarray, settings, tag: str) -> dict:
    """Render ``c2w`` with ``settings`` through the Blender worker; returns its info (seconds_per_pose...)."""
    out_dir = scene_dir / ".bench" / tag
    job = blender_jobs.RenderJob(blend=str(blend), poses=np.asarray(c2w).tolist(),
                                 names=[f"{i:04d}" for i in range(len(c2w))], out_dir=str(out_dir),
                                 settings=settings.to_dict())
    t0 = time.perf_counter()
    info = blender_jobs.run_worker(job, scene_dir, f"bench-{tag}")
    info["wall"] = time.perf_counter() - t0
    info["rgb"] = [out_dir / f"{i:04d}" / "rgb.exr" for i in range(len(c2w))]
    return info


def rgb_of(path: Path) -> np.ndarray:
    ch = read_exr(path)
    return np.stack([ch["R"], ch["G"], ch["B"]], axis=-1).astype(np.float32)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quality-only", action="store_true",
                    help="run only the quality-per-time study and replace only its subsection")
    args = ap.parse_args()
    rows_preset, notes = [], []
    with tempfile.TemporaryDirectory(prefix="bench-render-") as tmp:
        job = pipeline.make_job(SEED, density="dense", preset="preview", out=tmp, device="CPU")
        t0 = time.perf_counter()
        pipeline.run_scene(job, ["spec", "mesh", "poses", "blend"], show=False)
        build_s = time.perf_counter() - t0
        scene = scene_steps.Scene(job)
        d = scene.dir
        blend = d / "scene.blend"
        c2w = scene.c2w()[:POSES]
        n_faces = len(scene.mesh().faces)
        if args.quality_only:
            lines = quality_study(d, blend, c2w[0])
            write_quality_only(lines)
            print("\n".join(lines))
            return

        # --- the pipeline's render + ground-truth steps on POSES poses at the preview preset
        block = list(range(POSES))
        gt = pose_steps.step_groundtruth(scene, block)
        pose_steps.step_render(scene, block)
        info = json.loads(next((d / ".work").glob("render-*.result.json")).read_text())
        cycles_preview = float(np.mean(info["seconds_per_pose"]))

        # --- overhead: the pipeline's render step against a bare Cycles render of the same .blend and
        # settings (a fresh bpy process that opens the file, renders and writes, nothing else). The
        # pipeline's extra work is a fixed cost per render task, so it is measured where it is visible
        # (test preset, repeated, alternating, median) and then expressed against the preview and the
        # final render time; this keeps the figure meaningful on a loaded shared machine.
        tjob = pipeline.SceneJob(seed=job.seed, density=job.density, preset="test",
                                 settings=preset("test").replace(device="CPU"), poses=job.poses, config=job.config,
                                 out=job.out)
        tscene = scene_steps.Scene(tjob)
        bare_job = d / ".work" / "bare.json"
        bare_job.write_text(json.dumps({"blend": str(blend), "poses": c2w.tolist(), "out_dir": str(d / ".bare"),
                                        "settings": tjob.settings.to_dict(), "names": [f"{i:04d}" for i in block]}))
        pipe_s, bare_times = [], []
        same = True
        for _ in range(REPEATS):
            for k in block:
                tscene.receipts.path(f"render-{k:04d}").unlink(missing_ok=True)
            pipe_s.append(pose_steps.step_render(tscene, block).seconds)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", BARE, str(bare_job)], check=True, capture_output=True)
            bare_times.append(time.perf_counter() - t0)
            same &= all(rgb_of(d / ".bare" / f"{i:04d}" / "rgb.exr").tobytes()
                        == rgb_of(d / "renders" / f"{i:04d}" / "rgb.exr").tobytes() for i in block)
        extra = float(np.median(pipe_s) - np.median(bare_times))
        bare_s = float(np.median(bare_times))

        # --- seconds per panorama per preset
        test = worker_render(d, blend, c2w, preset("test").replace(device="CPU"), "test")
        rows_preset.append(["test", "64x32", 4, f"{np.mean(test['seconds_per_pose']):.2f}", "measured"])
        rows_preset.append(["preview", "768x384", "16 + denoise", f"{cycles_preview:.2f}", "measured"])
        estimates = {}
        for name in ("final", "final-plain"):
            final = preset(name)
            probe = final.replace(width=FINAL_PROBE_WIDTH, height=FINAL_PROBE_WIDTH // 2, device="CPU")
            pr = worker_render(d, blend, c2w[:1], probe, f"{name}-probe")
            scale = (final.width * final.height) / (probe.width * probe.height)
            estimates[name] = est = float(pr["seconds_per_pose"][0]) * scale
            rows_preset.append([name, f"{final.width}x{final.height}", describe(final),
                                f"{est:.0f} (~{est / 60:.0f} min)",
                                f"estimated: {probe.width}x{probe.height} measured "
                                f"({pr['seconds_per_pose'][0]:.1f} s, fresh process) x {scale:.0f} pixels"])
        final, final_est = preset("final"), estimates["final"]

        # --- exact ground truth cost
        from lenscope.camera_models.equirectangular import Equirectangular
        from lenscope.generator.groundtruth import exact_groundtruth

        caster = scene.caster()
        t0 = time.perf_counter()
        exact_groundtruth(scene.mesh(), c2w[0], Equirectangular(width=final.width, height=final.height), caster=caster)
        gt_final = time.perf_counter() - t0
        gt_preview = gt.seconds / POSES
        mrays = final.width * final.height / gt_final / 1e6

        qlines = quality_study(d, blend, c2w[0])

    body = [f"Machine: {machine()}. Scene: seed {SEED}, dense, {n_faces} triangles; CPU device (Cycles on "
            f"the CPU; no GPU Blender here). Spec + meshes + poses + .blend build: {build_s:.1f} s.", ""]
    body += ["### Seconds per panorama (Cycles render time per pose)", "",
             table(["preset", "size", "samples", "s / panorama", "how"], rows_preset), ""]
    body += ["### Pipeline overhead against a bare Cycles render", "",
             table(["what", "seconds"], [
                 [f"pipeline render step, {POSES} test-preset poses (fresh Blender process, job file, receipts, "
                  f"hashes), median of {REPEATS}", f"{np.median(pipe_s):.2f}"],
                 [f"bare Cycles: fresh bpy process, open .blend, same settings, render + write {POSES} poses, "
                  f"median of {REPEATS}", f"{bare_s:.2f}"],
                 ["pipeline extra per render task", f"{extra:+.2f}"],
                 [f"overhead against {POSES} preview renders (target <= 5%)",
                  f"{100 * extra / (POSES * cycles_preview):+.2f}%"],
                 [f"overhead against a render task of {pipeline_block} final poses",
                  f"{100 * extra / (pipeline_block * final_est):+.4f}%"],
             ]),
             "", f"The pipeline's RGB and the bare render's are bit-identical: {same}.", ""]
    body += ["### Exact ground truth (depth, rays, mask by Embree ray casts at pixel centres)", "",
             table(["what", "value"], [
                 ["per preview pose (768x384, incl. EXR/PNG writes)", f"{gt_preview:.2f} s "
                  f"({100 * gt_preview / cycles_preview:.1f}% of the preview render)"],
                 ["per final pose (3072x1536, casts only)", f"{gt_final:.2f} s ({mrays:.2f} M rays/s; "
                  f"{100 * gt_final / final_est:.2f}% of the estimated final render)"],
             ]), ""]
    body += qlines
    body += notes
    write_section("render", "Rendering (bench_render)", "\n".join(body))
    print("\n".join(body))


if __name__ == "__main__":
    main()
