"""One headless Blender session that drives every add-on operator and writes a JSON report.

Run as ``python tests/blender_addon/addon_session.py OUT REPORT.json SEED`` (bpy is a singleton, so the
tests run this once in a fresh process and assert on the report). The add-on is registered as the
module ``lenscope.blender_addon`` (no preferences: the output folder comes from ``$LENSCOPE_OUT``).
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback
from pathlib import Path

OUT, REPORT, SEED = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
os.environ["LENSCOPE_OUT"] = str(OUT)

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import lenscope.blender_addon as addon  # noqa: E402
from lenscope.blender_addon import overlay, runner  # noqa: E402

report: dict = {"errors": {}, "timings": {}}


def call(name: str, op, **kwargs) -> dict:
    """Run an operator; returns its result set or the RuntimeError Blender raised for its ERROR report."""
    t0 = time.perf_counter()
    try:
        res = {"result": sorted(op(**kwargs))}
    except RuntimeError as exc:
        res = {"result": ["CANCELLED"], "error": str(exc).strip()}
    report["timings"][name] = round(time.perf_counter() - t0, 2)
    return res


def registration_state() -> dict:
    return {
        "classes": {cls.__name__: bool(cls.is_registered) for cls in addon._classes()},
        "scene_prop": hasattr(bpy.types.Scene, "lenscope"),
        "ops": sorted(n for n in dir(bpy.ops.lenscope) if not n.startswith("_")),
    }


def mesh_objects(coll: bpy.types.Collection) -> dict:
    """name -> [type, vertex count, polygon count] of every object under ``coll``."""
    out = {}
    for o in coll.all_objects:
        data = o.data
        out[o.name] = [o.type, len(data.vertices) if o.type == "MESH" else 0,
                       len(data.polygons) if o.type == "MESH" else 0]
    return dict(sorted(out.items()))


def main() -> None:
    # -- register / unregister twice (register twice in a row must be harmless) -----------------------
    cycles = []
    for _ in range(2):
        addon.register()
        addon.register()
        after_register = registration_state()
        addon.unregister()
        cycles.append({"registered": after_register, "unregistered": registration_state()})
    report["cycles"] = cycles
    addon.register()
    s = bpy.context.scene.lenscope
    report["defaults"] = {"seed": s.seed, "density": s.density, "rooms": s.rooms, "preset": s.preset}

    # -- errors before anything exists, re-roll ---------------------------------------------------------
    report["errors"]["place_before_generate"] = call("place_before", bpy.ops.lenscope.place_poses)
    report["errors"]["render_before_generate"] = call("render_before", bpy.ops.lenscope.render_poses)
    report["errors"]["look_without_pose"] = call("look_before", bpy.ops.lenscope.look_through)
    s.seed = SEED
    call("reroll", bpy.ops.lenscope.reroll)
    first = s.seed
    call("reroll", bpy.ops.lenscope.reroll)
    report["reroll"] = [SEED, first, s.seed]
    s.seed, s.density, s.rooms, s.preset = SEED, "sparse", 1, "test"
    s.texture_library = str(OUT / "no-such-textures")
    report["errors"]["bad_texture_library"] = call("generate_bad", bpy.ops.lenscope.generate)
    s.texture_library = ""

    # -- the Textures setting: the job's config and texture library, and the spec they make -------------
    from lenscope.blender_addon.operators import make_job
    from lenscope.generator.spec import generate_spec
    from lenscope.generator.textures import make_test_library, scene_textures

    report["textures"] = {"default": s.use_textures}
    s.texture_library = str(make_test_library(OUT / "textures"))
    for on in (True, False):
        s.use_textures = on
        job = make_job(bpy.context)
        spec = generate_spec(job.seed, job.config, textures=scene_textures(job.texture_root))
        report["textures"]["on" if on else "off"] = {
            "probability": job.config.texture_probability, "texture_root": job.texture_root,
            "textured": sum(1 for m in spec.materials if (m.texture or {}).get("kind") == "photo"),
            "finishes": sum(1 for m in spec.materials if (m.texture or {}).get("kind") == "procedural")}
    s.use_textures, s.texture_library = True, ""

    # -- generate (twice: the second replaces the first) ---------------------------------------------
    before = {o.name for o in bpy.data.objects}
    report["generate"] = call("generate", bpy.ops.lenscope.generate)
    coll = bpy.data.collections["Lenscope"]
    report["scene_dir"] = s.scene_dir
    report["kept_objects"] = sorted(before & {o.name for o in bpy.data.objects})
    report["before_objects"] = sorted(before)
    report["current"] = mesh_objects(coll)
    report["children"] = sorted(c.name for c in coll.children)
    report["world"] = bpy.context.scene.world.name if bpy.context.scene.world else None
    counts = lambda: {k: len(getattr(bpy.data, k)) for k in ("objects", "meshes", "materials", "lights",  # noqa: E731
                                                            "worlds", "collections", "images")}
    report["counts_first"] = counts()
    report["generate_again"] = call("generate_again", bpy.ops.lenscope.generate)
    report["counts_second"] = counts()
    report["current_again"] = mesh_objects(bpy.data.collections["Lenscope"])

    # -- poses ------------------------------------------------------------------------------------------
    report["place"] = call("place", bpy.ops.lenscope.place_poses)
    call("place_again", bpy.ops.lenscope.place_poses)
    pcoll = bpy.data.collections["Lenscope Poses"]
    empties = sorted(pcoll.objects, key=lambda o: o["lenscope_pose"])
    report["empties"] = [{"name": o.name, "type": o.type, "display": o.empty_display_type,
                          "pose": int(o["lenscope_pose"]), "matrix": [list(r) for r in o.matrix_world]}
                         for o in empties]
    report["pose_collections"] = sorted(c.name for c in bpy.data.collections if c.name.startswith("Lenscope Poses"))

    # -- look through the second pose -------------------------------------------------------------------
    target = empties[min(1, len(empties) - 1)]
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    target.select_set(True)
    bpy.context.view_layer.objects.active = target
    report["look"] = call("look", bpy.ops.lenscope.look_through)
    cam = bpy.context.scene.camera
    report["camera"] = {"name": cam.name, "type": cam.data.type, "panorama": cam.data.panorama_type,
                        "matrix": [list(r) for r in cam.matrix_world], "pose": int(target["lenscope_pose"]),
                        "engine": bpy.context.scene.render.engine}

    # -- cancelling a render child stops it and its process group ----------------------------------------
    from lenscope.blender_addon.operators import RENDER_STEPS, child_env

    cmd = runner.scene_command(SEED, density="sparse", preset="test", out=OUT, device="CPU",
                               steps=RENDER_STEPS)
    child = runner.ChildProcess(cmd, OUT / "cancel.log", env=child_env())
    time.sleep(1.0)
    rc = child.cancel()
    try:
        os.killpg(child.proc.pid, 0)
        group_alive = True
    except ProcessLookupError:
        group_alive = False
    except PermissionError:
        group_alive = True
    report["cancel"] = {"rc": rc, "group_alive": group_alive, "cancelled": child.cancelled}

    # -- render, then shard ------------------------------------------------------------------------------
    report["errors"]["shard_before_render"] = call("shard_before_render", bpy.ops.lenscope.write_shard)
    report["render"] = call("render", bpy.ops.lenscope.render_poses)
    report["render_progress"] = s.render_progress
    log = Path(s.scene_dir) / ".logs" / "addon_render.log"
    text = log.read_text() if log.exists() else ""
    parser = runner.ProgressParser()
    fractions = []
    for i in range(0, len(text), 97):  # the child's output in arbitrary chunks, as the pipe delivers it
        parser.feed(text[i:i + 97])
        fractions.append(parser.fraction)
    parser.feed("\n")
    fractions.append(parser.fraction)
    report["progress_trace"] = sorted(set(round(f, 6) for f in fractions))
    report["progress_monotone"] = all(b >= a for a, b in zip(fractions, fractions[1:]))
    # through invoke (the UI's entry; headless it runs synchronously): every pose verifies, nothing reruns
    mtimes = {p: p.stat().st_mtime_ns for p in Path(s.scene_dir, "renders").rglob("*") if p.is_file()}
    report["render_invoke"] = call("render_invoke", lambda: bpy.ops.lenscope.render_poses("INVOKE_DEFAULT"))
    report["render_invoke_rewrote"] = sorted(str(p) for p, t in mtimes.items() if p.stat().st_mtime_ns != t)
    s.preset = "preview"  # the poses were placed for the test preset's panoramas
    report["errors"]["render_other_preset"] = call("render_other_preset", bpy.ops.lenscope.render_poses)
    s.preset = "test"
    s.rooms = 2  # not the scene that Generate made
    report["errors"]["shard_other_rooms"] = call("shard_other_rooms", bpy.ops.lenscope.write_shard)
    s.rooms = 1
    report["write_shard"] = call("write_shard", bpy.ops.lenscope.write_shard)
    report["shard_path"] = s.shard_path

    from lenscope.shards import ShardReader

    with ShardReader(s.shard_path) as reader:
        scenes = reader.scenes()
        key = scenes[0]
        arrays = reader.read(key, [0], ("rgb", "depth", "mask"))
        report["shard"] = {"scenes": scenes, "covisibility_shape": list(reader.covisibility(key).shape),
                           "poses": reader.poses(key).tolist(),
                           "shapes": {k: list(v.shape) for k, v in arrays.items()},
                           "rgb_mean": float(np.mean(arrays["rgb"]))}

    # the overlay's segments from the pose markers and the scene's covisibility
    positions = np.array([o.matrix_world.translation[:] for o in empties])
    cov = np.load(Path(s.scene_dir) / "covisibility.npy")
    report["overlay_segments"] = [[list(p), list(q), w] for p, q, w in overlay.covisibility_segments(positions, cov)]
    report["pose_positions"] = positions.tolist()

    # -- the file the pipeline built, for comparison with the current file ------------------------------
    folder = Path(s.scene_dir)
    addon.unregister()
    report["after_unregister"] = registration_state()
    bpy.ops.wm.open_mainfile(filepath=str(folder / "scene.blend"), load_ui=False)
    report["blend"] = mesh_objects(bpy.data.collections["Lenscope"])
    report["blend_world"] = bpy.context.scene.world.name if bpy.context.scene.world else None


if __name__ == "__main__":
    try:
        main()
    except Exception:
        report["crash"] = traceback.format_exc()
    from lenscope.atomic import write_text

    write_text(REPORT, json.dumps(report, indent=1))
