"""`make bench-render`: seconds per panorama per preset, the pipeline's overhead against a bare Cycles
render, the cost of the exact ground truth, and quality per time (PSNR against a high-sample reference).

Runs on one generated dense scene (seed 0). The final preset (3072x1536 at 128 samples) takes about an
hour per panorama on a 2-core CPU, so on such a machine it is estimated from a measured render at
reduced resolution and the same samples, scaled by the pixel count (stated in the output).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _perf import machine, table, write_section

from lenscope.generator import pipeline
from lenscope.generator.farm import DEFAULT_BLOCK as pipeline_block
from lenscope.generator.cli_verify import psnr
from lenscope.generator.presets import preset
from lenscope.shards.exr import read_exr

SEED = 0
POSES = 2
REPEATS = 3
#: final-preset estimate: render at this width (same samples) and scale by the pixel count
FINAL_PROBE_WIDTH = 384
#: quality study resolution and reference samples (reduced on a CPU machine)
QUALITY_WIDTH = 128
REFERENCE_SAMPLES = 1024

BARE = """
import json, sys, time
import numpy as np
from lenscope.generator.blender.render import render_panoramas
from lenscope.generator.presets import RenderSettings
job = json.loads(open(sys.argv[1]).read())
render_panoramas(job["blend"], np.asarray(job["poses"]), job["out_dir"], RenderSettings(**job["settings"]),
                 names=job["names"])
"""


def worker_render(scene_dir: Path, blend: Path, c2w: np.ndarray, settings, tag: str) -> dict:
    """Render ``c2w`` with ``settings`` through the Blender worker; returns its info (seconds_per_pose...)."""
    out_dir = scene_dir / ".bench" / tag
    result = scene_dir / ".work" / f"bench-{tag}.json"
    job = {"kind": "render", "blend": str(blend), "poses": np.asarray(c2w).tolist(),
           "names": [f"{i:04d}" for i in range(len(c2w))], "out_dir": str(out_dir), "settings": settings.to_dict(),
           "result": str(result)}
    t0 = time.perf_counter()
    pipeline.run_worker(job, scene_dir, f"bench-{tag}")
    info = json.loads(result.read_text())
    info["wall"] = time.perf_counter() - t0
    info["rgb"] = [out_dir / f"{i:04d}" / "rgb.exr" for i in range(len(c2w))]
    return info


def rgb_of(path: Path) -> np.ndarray:
    ch = read_exr(path)
    return np.stack([ch["R"], ch["G"], ch["B"]], axis=-1).astype(np.float32)


def main() -> None:
    rows_preset, notes = [], []
    with tempfile.TemporaryDirectory(prefix="bench-render-") as tmp:
        job = pipeline.make_job(SEED, density="dense", preset="preview", out=tmp, device="CPU")
        t0 = time.perf_counter()
        pipeline.run_scene(job, ["spec", "mesh", "poses", "blend"], show=False)
        build_s = time.perf_counter() - t0
        scene = pipeline.Scene(job)
        d = scene.dir
        blend = d / "scene.blend"
        c2w = scene.c2w()[:POSES]
        n_faces = len(scene.mesh().faces)

        # --- the pipeline's render + ground-truth steps on POSES poses at the preview preset
        block = list(range(POSES))
        gt = pipeline.step_groundtruth(scene, block)
        pipeline.step_render(scene, block)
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
        tscene = pipeline.Scene(tjob)
        bare_job = d / ".work" / "bare.json"
        bare_job.write_text(json.dumps({"blend": str(blend), "poses": c2w.tolist(), "out_dir": str(d / ".bare"),
                                        "settings": tjob.settings.to_dict(), "names": [f"{i:04d}" for i in block]}))
        pipe_s, bare_times = [], []
        same = True
        for _ in range(REPEATS):
            for k in block:
                tscene.receipts.path(f"render-{k:04d}").unlink(missing_ok=True)
            pipe_s.append(pipeline.step_render(tscene, block).seconds)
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
        final = preset("final")
        probe = final.replace(width=FINAL_PROBE_WIDTH, height=FINAL_PROBE_WIDTH // 2, device="CPU")
        pr = worker_render(d, blend, c2w[:1], probe, "final-probe")
        scale = (final.width * final.height) / (probe.width * probe.height)
        final_est = float(pr["seconds_per_pose"][0]) * scale
        rows_preset.append(["final", "3072x1536", 128, f"{final_est:.0f} (~{final_est / 60:.0f} min)",
                            f"estimated: {probe.width}x{probe.height} at 128 measured "
                            f"({pr['seconds_per_pose'][0]:.1f} s) x {scale:.0f} pixels"])

        # --- exact ground truth cost
        from lenscope.camera_models.equirectangular import Equirectangular
        from lenscope.generator.groundtruth import exact_groundtruth

        caster = scene.caster()
        t0 = time.perf_counter()
        exact_groundtruth(scene.mesh(), c2w[0], Equirectangular(width=final.width, height=final.height), caster=caster)
        gt_final = time.perf_counter() - t0
        gt_preview = gt.seconds / POSES
        mrays = final.width * final.height / gt_final / 1e6

        # --- quality per time at reduced resolution
        q = preset("final").replace(width=QUALITY_WIDTH, height=QUALITY_WIDTH // 2, device="CPU")
        ref = worker_render(d, blend, c2w[:1], q.replace(samples=REFERENCE_SAMPLES), "ref")
        ref_rgb = rgb_of(ref["rgb"][0])
        qrows = []
        plain = worker_render(d, blend, c2w[:1], q, "s128")
        p128 = psnr(ref_rgb, rgb_of(plain["rgb"][0]))
        t128 = plain["seconds_per_pose"][0]
        qrows.append(["128 samples", f"{p128:.2f}", f"{t128:.2f}", "1.00"])
        equal = None
        for s in (8, 16, 32, 64, 128):
            r = worker_render(d, blend, c2w[:1], q.replace(samples=s, adaptive=True, denoise=True), f"ad{s}")
            p = psnr(ref_rgb, rgb_of(r["rgb"][0]))
            ts = r["seconds_per_pose"][0]
            qrows.append([f"adaptive + OIDN, {s} samples max", f"{p:.2f}", f"{ts:.2f}", f"{ts / t128:.2f}"])
            if equal is None and p >= p128:
                equal = (s, ts / t128)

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
    body += [f"### Quality per time ({QUALITY_WIDTH}x{QUALITY_WIDTH // 2}, reduced on this CPU machine; reference "
             f"{REFERENCE_SAMPLES} samples)", "",
             table(["render", "PSNR dB", "seconds", "time / 128 samples"], qrows), ""]
    if equal:
        body.append(f"Adaptive sampling with OpenImageDenoise reaches the PSNR of 128 plain samples with at most "
                    f"{equal[0]} samples, at {equal[1]:.2f}x the time.")
    else:
        body.append("Adaptive sampling with OpenImageDenoise did not reach the PSNR of 128 plain samples at the "
                    "sample counts tried (the denoiser trades noise for bias against a noisy-reference PSNR).")
    body += notes
    write_section("render", "Rendering (bench_render)", "\n".join(body))
    print("\n".join(body))


if __name__ == "__main__":
    main()
