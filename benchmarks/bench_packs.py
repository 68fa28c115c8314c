"""`make bench-packs`: render times of one first-generation pack (a pose's panorama, five pinhole and
two fisheye Cycles renders), and the contact sheet of docs/rendering.md.

One one-room scene (seed 0, `configs/scene_one_room.toml`), pose 0:

1. the `preview` preset's pack, measured per render, whose contact sheet becomes docs/render_pack.png;
2. the `gen1` preset's sampling on a pack drawn with the same cameras at 1/8 of the size on each side,
   measured per render and scaled by each render's pixel count to the full `gen1` pack (the draws are
   the same: only the size cap differs). On a 2-core CPU the full pack takes hours; the fixed cost of a
   render (scene sync, about a second) makes the scaled figures an upper bound.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import tempfile
import time
from pathlib import Path

from lenscope.generator import pipeline, pose_steps, scene_steps
from lenscope.generator.config import SceneConfig
from lenscope.generator.presets import preset
from lenscope.generator.seeding import stage_rng
from lenscope.generator.views import plan_views, view_config_for

from _perf import machine, table, write_section

ROOT = Path(__file__).resolve().parent.parent
SEED = 0
PROBE = 8  #: the gen1 probe renders at 1/PROBE of the size on each side


def _render_pose0(job) -> dict:
    """Build the scene up to the blend, render pose 0's pack; seconds per render from the workers."""
    pipeline.run_scene(job, ["spec", "mesh", "poses", "views", "plan", "blend"], show=False)
    scene = scene_steps.Scene(job)
    t0 = time.perf_counter()
    pose_steps.step_groundtruth(scene, [0])
    gt = time.perf_counter() - t0
    pose_steps.step_render(scene, [0])
    work = job.scene_dir / ".work"
    pano = json.loads(next(work.glob("render-*.result.json")).read_text())["seconds_per_pose"][0]
    views = json.loads(next(work.glob("views-*.result.json")).read_text())["seconds_per_view"]
    return {"scene": scene, "panorama_s": pano, "views_s": views, "groundtruth_s": gt}


def main() -> None:
    config = SceneConfig.from_file(ROOT / "configs" / "scene_one_room.toml")
    with tempfile.TemporaryDirectory(prefix="lenscope-bench-packs-") as tmp:
        # 1. the preview pack and its contact sheet
        job = pipeline.make_job(SEED, preset="preview", out=Path(tmp) / "preview", device="CPU", config=config,
                                generation=1)
        pv = _render_pose0(job)
        scene_steps.step_contact(pv["scene"])
        shutil.copyfile(job.scene_dir / "contact.png", ROOT / "docs" / "render_pack.png")
        views = pv["scene"].views_of(0)
        rows_pv = [["panorama", f"{job.settings.width}x{job.settings.height}", f"{pv['panorama_s']:.1f}"]]
        rows_pv += [[f"{v.name} ({v.camera['model']}, {v.fov_deg:.0f} deg)",
                     f"{v.camera['width']}x{v.camera['height']}", f"{s:.1f}"]
                    for v, s in zip(views, pv["views_s"])]
        rows_pv.append(["pack (8 renders)", "", f"{pv['panorama_s'] + sum(pv['views_s']):.1f}"])

        # 2. the gen1 sampling at 1/PROBE size, scaled to the full gen1 pack
        full = preset("gen1")
        small = full.replace(width=full.width // PROBE, height=full.height // PROBE, device="CPU")
        cap = view_config_for("gen1")
        job = pipeline.make_job(SEED, preset="gen1", out=Path(tmp) / "gen1", device="CPU", config=config,
                                generation=1, settings=small)
        job = dataclasses.replace(job, views=dataclasses.replace(
            cap, max_long_side=cap.max_long_side // PROBE, fisheye_size=cap.fisheye_size // PROBE))
        g1 = _render_pose0(job)
        probe_views = g1["scene"].views_of(0)
        c2w = g1["scene"].c2w()
        full_views = [v for v in plan_views(c2w, cap, stage_rng(SEED, "views")) if v.pose == 0]
        rows_g1 = []
        scale = (full.width * full.height) / (small.width * small.height)
        est = [g1["panorama_s"] * scale]
        rows_g1.append(["panorama", f"{small.width}x{small.height}", f"{g1['panorama_s']:.1f}",
                        f"{full.width}x{full.height}", f"{est[0]:.0f}"])
        for p, f, s in zip(probe_views, full_views, g1["views_s"]):
            pp, fp = p.camera["width"] * p.camera["height"], f.camera["width"] * f.camera["height"]
            est.append(s * fp / pp)
            rows_g1.append([f"{f.name} ({f.camera['model']}, {f.fov_deg:.0f} deg, {f.px_per_deg:.1f} px/deg)",
                            f"{p.camera['width']}x{p.camera['height']}", f"{s:.1f}",
                            f"{f.camera['width']}x{f.camera['height']}", f"{est[-1]:.0f}"])
        rows_g1.append(["pack (8 renders)", "", f"{g1['panorama_s'] + sum(g1['views_s']):.1f}", "",
                        f"{sum(est):.0f} (~{sum(est) / 60:.0f} min)"])
        pano_share = est[0] / sum(est)
    sampling = ("plain" if not (small.adaptive or small.denoise) else
                f"adaptive (threshold {small.adaptive_threshold:g}) + OIDN" if small.adaptive and small.denoise else
                "adaptive" if small.adaptive else "OIDN")
    body = [f"Machine: {machine()}; Cycles on the CPU. Scene: seed {SEED}, one room "
            f"(`configs/scene_one_room.toml`), pose 0.", "",
            f"### The `preview` pack ({preset('preview').samples} samples + OIDN), measured", "",
            table(["render", "size", "seconds"], rows_pv), "",
            f"Exact ground truth of the pack (Embree): {pv['groundtruth_s']:.2f} s.", "",
            f"### The `gen1` pack ({full.samples} samples max, {sampling}): measured at 1/{PROBE} size, "
            "scaled by pixel count", "",
            table(["render", "probe size", "probe s", "gen1 size", "gen1 s (estimated)"], rows_g1), "",
            f"The panorama is {100 * pano_share:.0f}% of the pack's estimated time: the five pinholes at "
            "18-40 px/deg hold most of the pack's pixels. On a GPU the pack renders in seconds to minutes."]
    write_section("packs", "First-generation render packs (bench_packs)", "\n".join(body))
    print("\n".join(body))


if __name__ == "__main__":
    main()
