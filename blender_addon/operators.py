"""The add-on's operators (``bpy.ops.lenscope.*``): thin calls into lenscope.generator and lenscope.shards.

Every operator works headless (``execute``) and in the UI; failures become one ``self.report({'ERROR'})``
line and ``{'CANCELLED'}``. Nothing here generates anything itself: scenes come from the pipeline's
steps (:func:`lenscope.generator.pipeline.run_scene`), renders from ``lenscope scene`` in a child
process, shards from the pipeline's shard step (:func:`lenscope.shards.write_shard`).

Over 500 lines on purpose: every operator of the add-on with its one registration list.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import bpy
import numpy as np
from mathutils import Matrix

from lenscope import scene_folder as sf
from lenscope.atomic import write_json
from lenscope.errors import UserError
from lenscope.scene_records import read_poses

from . import preferences, runner

COLLECTION = "Lenscope"
POSES_COLLECTION = "Lenscope Poses"
#: pipeline steps behind each button (generator/pipeline.py STEPS)
GENERATE_STEPS = ("spec", "mesh", "poses", "views", "plan", "blend")
RENDER_STEPS = ("groundtruth", "render", "preview", "contact")
SHARD_STEPS = ("covisibility", "manifest", "shard")
DEFAULT_OUT = "//lenscope_out"
#: environment variable that sets the output folder when there are no add-on preferences (tests)
OUT_ENV = "LENSCOPE_OUT"
POSE_PROP = "lenscope_pose"
#: the render child of this Blender session, if one is running (one at a time)
_active_render: runner.ChildProcess | None = None
C2W_PROP = "lenscope_c2w"


# ------------------------------------------------------------------------------------ settings
def reroll_seed(seed: int) -> int:
    """The next seed after ``seed``: deterministic (SeedSequence), never from the clock."""
    return int(np.random.SeedSequence(int(seed)).generate_state(1)[0] % 2**31)


def output_root(context: bpy.types.Context) -> Path:
    """The output folder: the preferences', else ``$LENSCOPE_OUT``, else ``//lenscope_out``.

    ``//`` is relative to the saved .blend file; an unsaved file uses the home folder instead.
    """
    prefs = preferences.get(context)
    raw = (prefs.output_dir if prefs is not None else "") or os.environ.get(OUT_ENV, "") or DEFAULT_OUT
    if raw.startswith("//") and not bpy.data.filepath:
        return Path.home() / raw[2:]
    return Path(bpy.path.abspath(raw)).resolve()


def render_device(context: bpy.types.Context) -> str:
    prefs = preferences.get(context)
    return prefs.device if prefs is not None else "auto"


def texture_root(context: bpy.types.Context) -> str | None:
    """The CC0 texture library: the panel's path, else the preferences'; None when neither is set or
    the panel's Textures is off (then the pipeline uses the asset library's catalog textures, if on)."""
    if not context.scene.lenscope.use_textures:
        return None
    prefs = preferences.get(context)
    raw = context.scene.lenscope.texture_library or (prefs.texture_library if prefs is not None else "")
    if not raw:
        return None
    path = Path(bpy.path.abspath(raw))
    if not path.is_dir():
        raise UserError(f"texture library: {raw!r} is not a folder")
    return str(path.resolve())


def scene_config(density: str, rooms: int, textures: bool = True):
    """The SceneConfig of the panel: the defaults with ``density``, ``rooms`` fixed when > 0, and no
    texture sets (``texture_probability`` 0) when ``textures`` is off."""
    from lenscope.generator.config import SceneConfig

    config = SceneConfig(density=density)
    if rooms > 0:
        config = config.replace(rooms=(int(rooms), int(rooms)))
    return config if textures else config.replace(texture_probability=0.0)


def make_job(context: bpy.types.Context):
    """The pipeline's SceneJob for the panel's seed, density, rooms and preset (validated)."""
    from lenscope.generator import pipeline

    s = context.scene.lenscope
    job = pipeline.make_job(int(s.seed), density=s.density, preset=s.preset, out=output_root(context),
                            device=render_device(context), config=scene_config(s.density, s.rooms, s.use_textures),
                            generation=int(s.generation))
    return dataclasses.replace(job, texture_root=texture_root(context))


def blender_script_dirs() -> list[str]:
    """Blender's own script folders (kept out of a child's PYTHONPATH)."""
    dirs = list(bpy.utils.script_paths())
    for kind in ("LOCAL", "SYSTEM", "USER"):
        root = bpy.utils.resource_path(kind)
        if root:
            dirs.append(os.path.join(root, "scripts"))
    return dirs


def child_env() -> dict:
    """The environment of a child Python: this one's, with this process's sys.path on PYTHONPATH."""
    env = dict(os.environ)
    extra = runner.child_pythonpath(sys.path, blender_script_dirs())
    env["PYTHONPATH"] = os.pathsep.join(p for p in (extra, env.get("PYTHONPATH", "")) if p)
    if bpy.app.binary_path:
        env.setdefault("LENSCOPE_BLENDER", bpy.app.binary_path)
    return env


@contextmanager
def child_environment():
    """Let the pipeline's own child processes (the Blender worker) find the bundled wheels too."""
    saved = dict(os.environ)
    os.environ.update(child_env())
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


def scene_dir(context: bpy.types.Context, *needed: str) -> Path:
    """The generated scene's folder; UserError when Generate has not run or files are missing."""
    raw = context.scene.lenscope.scene_dir
    if not raw:
        raise UserError("scene folder: none yet, press Generate scene first")
    path = Path(bpy.path.abspath(raw))
    for name in needed:
        if not (path / name).exists():
            raise UserError(f"{path / name}: missing, press Generate scene first")
    return path


def generated_scene(context: bpy.types.Context, job) -> Path:
    """The scene folder of ``job`` after checking that Generate made it with the panel's settings."""
    folder = scene_dir(context, sf.SPEC, sf.BLEND, sf.POSES)
    from lenscope.generator.spec import SceneSpec

    spec = SceneSpec.load(folder / sf.SPEC)
    made = (spec.seed, spec.density, list(spec.config.get("rooms", [])))
    wanted = (job.seed, job.density, list(job.config.rooms))
    if folder.resolve() != job.scene_dir.resolve() or made != wanted:
        raise UserError(f"panel: seed/density/rooms are {wanted[0]}/{wanted[1]}/{wanted[2]}, the scene in {folder} "
                        f"was made with {made[0]}/{made[1]}/{made[2]}; press Generate scene again")
    return folder


def one_line(exc: BaseException) -> str:
    """An exception as one line: its first line, and its last when the message has several."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()] or [type(exc).__name__]
    text = lines[0] if len(lines) == 1 else f"{lines[0]} ... {lines[-1]}"
    return text if isinstance(exc, UserError) else f"{type(exc).__name__}: {text}"


def _fail(op: bpy.types.Operator, context: bpy.types.Context, exc: Exception) -> set[str]:
    msg = one_line(exc)
    context.scene.lenscope.status = msg[:200]
    op.report({"ERROR"}, msg)
    return {"CANCELLED"}


def reported(method):
    """Turn a UserError or any other failure of ``execute(self, context)`` or
    ``invoke(self, context, event)`` into one ERROR report and ``{'CANCELLED'}``."""
    # Blender checks the argument count of these methods, so the wrapper keeps the exact signature
    if method.__code__.co_argcount == 3:
        @functools.wraps(method)
        def wrapper3(self, context, event):
            try:
                return method(self, context, event)
            except Exception as exc:  # UserError and anything the pipeline raises
                return _fail(self, context, exc)
        return wrapper3

    @functools.wraps(method)
    def wrapper2(self, context):
        try:
            return method(self, context)
        except Exception as exc:  # UserError and anything the pipeline raises
            return _fail(self, context, exc)
    return wrapper2


# ------------------------------------------------------------------------------- data helpers
def _tree(coll: bpy.types.Collection) -> list[bpy.types.Collection]:
    return [coll, *coll.children_recursive]


def _data_of(objects, worlds=()) -> list:
    """Object data, materials, images and node groups used by ``objects`` and ``worlds`` (for orphan
    removal)."""
    ids: list = []

    def add(x):
        if x is not None and x not in ids:
            ids.append(x)

    def node_tree(nt):
        if nt is None:
            return
        for node in nt.nodes:
            add(getattr(node, "image", None))
            group = getattr(node, "node_tree", None)
            if group is not None and group not in ids:
                add(group)
                node_tree(group)

    for obj in objects:
        add(obj.data)
        for mat in getattr(obj.data, "materials", []):
            if mat is not None and mat not in ids:
                add(mat)
                node_tree(mat.node_tree)
    for world in worlds:
        add(world)
        node_tree(world.node_tree)
    return ids


def remove_collection(name: str) -> int:
    """Delete collection ``name``, its child collections, their objects and the data only they used.

    Returns the number of objects removed (0 when there was no such collection).
    """
    coll = bpy.data.collections.get(name)
    if coll is None:
        return 0
    colls = _tree(coll)
    objects = list({o.name: o for c in colls for o in c.objects}.values())
    data = _data_of(objects)
    bpy.data.batch_remove(objects)
    bpy.data.batch_remove(colls)
    remove_orphans(data)
    return len(objects)


def remove_orphans(ids: list) -> None:
    """Remove those of ``ids`` that nothing uses any more (repeated: materials free images)."""
    ids = list(ids)
    while True:
        free = [i for i in ids if i.users == 0]
        if not free:
            return
        ids = [i for i in ids if i.users != 0]
        bpy.data.batch_remove(free)


def append_scene(context: bpy.types.Context, blend: Path) -> bpy.types.Collection:
    """Append the ``Lenscope`` collection (children, objects, lights) and the world of ``blend`` into
    the current file, replacing the previous Lenscope collection and world."""
    if not blend.is_file():
        raise UserError(f"{blend}: missing (the blend step did not write it)")
    remove_collection(COLLECTION)
    scene = context.scene
    old_world = scene.world if scene.world is not None and scene.world.name.startswith("LenscopeWorld") else None
    with bpy.data.libraries.load(str(blend), link=False) as (src, dst):
        if COLLECTION not in src.collections:
            raise UserError(f"{blend}: has no {COLLECTION!r} collection")
        dst.collections = [COLLECTION]
        dst.worlds = [w for w in src.worlds if w.startswith("LenscopeWorld")][:1]
    coll = dst.collections[0]
    scene.collection.children.link(coll)
    if dst.worlds and dst.worlds[0] is not None:
        scene.world = dst.worlds[0]
        if old_world is not None:
            remove_orphans(_data_of((), (old_world,)))  # the world and its HDRI image
        scene.world.name = "LenscopeWorld"
    coll.name = COLLECTION
    return coll


# ---------------------------------------------------------------------------------- operators
class LENSCOPE_OT_reroll(bpy.types.Operator):
    """Draw a new seed (derived deterministically from the current one)"""

    bl_idname = "lenscope.reroll"
    bl_label = "Re-roll seed"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        s = context.scene.lenscope
        s.seed = reroll_seed(s.seed)
        return {"FINISHED"}


class LENSCOPE_OT_generate(bpy.types.Operator):
    """Generate the seeded scene (spec, meshes, poses, plan, scene.blend) and append it to this file,
    replacing the previous Lenscope collection"""

    bl_idname = "lenscope.generate"
    bl_label = "Generate scene"
    bl_options = {"REGISTER"}

    @reported
    def execute(self, context):
        from lenscope.generator.pipeline import run_scene

        s = context.scene.lenscope
        job = make_job(context)
        wm = context.window_manager
        wm.progress_begin(0, 1)
        t0 = time.perf_counter()
        try:
            with child_environment():
                run_scene(job, steps=GENERATE_STEPS, show=False)
        finally:
            wm.progress_end()
        remove_collection(POSES_COLLECTION)  # the old pose markers belong to the old scene
        coll = append_scene(context, job.scene_dir / sf.BLEND)
        s.scene_dir = str(job.scene_dir)
        s.shard_path = ""
        s.render_progress = 0.0
        n = len(coll.all_objects)
        s.status = f"scene {job.seed}: {n} objects ({time.perf_counter() - t0:.1f} s)"
        self.report({"INFO"}, f"Lenscope: {s.status} in {job.scene_dir}")
        return {"FINISHED"}


class LENSCOPE_OT_place_poses(bpy.types.Operator):
    """Place one empty per panorama pose of poses.json in the collection 'Lenscope Poses'"""

    bl_idname = "lenscope.place_poses"
    bl_label = "Place poses"
    bl_options = {"REGISTER", "UNDO"}

    @reported
    def execute(self, context):
        from lenscope.generator.blender.render import blender_camera_matrix

        folder = scene_dir(context, sf.POSES)
        _, poses = read_poses(folder)
        remove_collection(POSES_COLLECTION)
        coll = bpy.data.collections.new(POSES_COLLECTION)
        context.scene.collection.children.link(coll)
        for rec in poses:
            k, m = rec.index, rec.c2w
            empty = bpy.data.objects.new(f"pose_{k:04d}", None)
            empty.empty_display_type = "ARROWS"
            empty.empty_display_size = 0.25
            # shown like a Blender camera at the pose: local -Z is the view direction, +Y up
            empty.matrix_world = Matrix(blender_camera_matrix(m).tolist())
            empty[POSE_PROP] = k
            empty["lenscope_room"] = -1 if rec.room is None else rec.room
            empty[C2W_PROP] = [float(x) for x in m.ravel()]
            coll.objects.link(empty)
        context.scene.lenscope.status = f"{len(poses)} poses placed"
        self.report({"INFO"}, f"Lenscope: {len(poses)} poses from {folder / sf.POSES}")
        return {"FINISHED"}


def selected_pose(context: bpy.types.Context) -> bpy.types.Object:
    obj = context.active_object
    if obj is None or POSE_PROP not in obj:
        obj = next((o for o in (context.selected_objects or []) if POSE_PROP in o), None)
    if obj is None:
        raise UserError("pose: select a pose marker first (Place poses creates them)")
    return obj


class LENSCOPE_OT_look_through(bpy.types.Operator):
    """Put an equirectangular camera at the selected pose and look through it"""

    bl_idname = "lenscope.look_through"
    bl_label = "Look through pose"
    bl_options = {"REGISTER", "UNDO"}

    @reported
    def execute(self, context):
        from lenscope.generator.blender.render import blender_camera_matrix, ensure_camera
        from lenscope.generator.presets import preset

        obj = selected_pose(context)
        c2w = np.asarray(list(obj[C2W_PROP]), dtype=np.float64).reshape(4, 4)
        scene = context.scene
        cam = ensure_camera(scene)
        cam.matrix_world = Matrix(blender_camera_matrix(c2w).tolist())
        scene.camera = cam
        scene.render.engine = "CYCLES"  # only Cycles renders panoramic cameras
        settings = preset(scene.lenscope.preset)
        scene.render.resolution_x, scene.render.resolution_y = settings.width, settings.height
        space = context.space_data
        if space is None or space.type != "VIEW_3D":
            area = next((a for a in (context.screen.areas if context.screen else []) if a.type == "VIEW_3D"), None)
            space = area.spaces.active if area is not None else None
        if space is not None and space.region_3d is not None:
            if space.use_local_camera:
                space.camera = cam
            space.region_3d.view_perspective = "CAMERA"
        scene.lenscope.status = f"looking through pose {int(obj[POSE_PROP])}"
        return {"FINISHED"}


class LENSCOPE_OT_render_poses(bpy.types.Operator):
    """Render every pose (Cycles RGB, exact depth, rays, masks, preview) in a background process;
    ESC cancels and keeps the poses already finished"""

    bl_idname = "lenscope.render_poses"
    bl_label = "Render poses"
    bl_options = {"REGISTER"}

    _child: runner.ChildProcess | None = None
    _timer = None

    def start(self, context) -> runner.ChildProcess:
        """Check the scene and start ``lenscope scene --steps groundtruth,render,preview``."""
        from lenscope.generator.presets import preset

        global _active_render
        if _active_render is not None and _active_render.poll() is None:
            raise UserError("render: one is already running (ESC in the 3D view cancels it)")
        job = make_job(context)
        folder = generated_scene(context, job)
        camera, _ = read_poses(folder)
        settings = preset(job.preset)
        if (camera.width, camera.height) != (settings.width, settings.height):
            raise UserError(f"preset: the poses were placed for {camera.width}x{camera.height} "
                            f"panoramas, preset {job.preset!r} renders {settings.width}x{settings.height}; "
                            "press Generate scene again")
        config_path = folder / sf.WORK / "addon_config.json"
        write_json(config_path, job.config.to_dict())
        cmd = runner.scene_command(job.seed, density=job.density, preset=job.preset, out=job.out,
                                   device=job.settings.device, steps=RENDER_STEPS, config=config_path,
                                   generation=job.generation)
        context.scene.lenscope.render_progress = 0.0
        _active_render = runner.ChildProcess(cmd, folder / sf.LOGS / "addon_render.log", env=child_env())
        return _active_render

    def finish(self, context, rc: int) -> set[str]:
        s = context.scene.lenscope
        child = self._child
        if rc != 0:
            msg = f"Render poses failed: {child.failure(rc)}"
            s.status = msg[:200]
            self.report({"ERROR"}, msg)
            return {"CANCELLED"}
        s.render_progress = 1.0
        s.status = "renders done"
        self.report({"INFO"}, f"Lenscope: renders in {Path(s.scene_dir) / 'renders'}")
        return {"FINISHED"}

    @reported
    def execute(self, context):
        self._child = self.start(context)
        s = context.scene.lenscope
        while self._child.poll() is None:
            time.sleep(0.2)
            s.render_progress = self._child.fraction
        return self.finish(context, self._child.wait())

    @reported
    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        self._child = self.start(context)
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.25, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0.0, 1.0)
        context.workspace.status_text_set("Lenscope: rendering poses (ESC cancels)")
        return {"RUNNING_MODAL"}

    def _cleanup(self, context) -> None:
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        for area in (context.screen.areas if context.screen else []):
            area.tag_redraw()

    def modal(self, context, event):
        s = context.scene.lenscope
        if event.type == "ESC":
            self._child.cancel()
            self._cleanup(context)
            s.status = "render cancelled (finished poses are kept)"
            self.report({"WARNING"}, "Lenscope: render cancelled; finished poses are kept")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        frac = self._child.fraction
        s.render_progress = frac
        context.window_manager.progress_update(frac)
        context.workspace.status_text_set(f"Lenscope: {self._child.label or 'starting'} "
                                          f"{100 * frac:.0f}% (ESC cancels)")
        rc = self._child.poll()
        if rc is None:
            return {"PASS_THROUGH"}
        self._cleanup(context)
        try:
            return self.finish(context, rc)
        except Exception as exc:
            self.report({"ERROR"}, one_line(exc))
            return {"CANCELLED"}

    def cancel(self, context):
        if self._child is not None and self._child.poll() is None:
            self._child.cancel()
        self._cleanup(context)


class LENSCOPE_OT_write_shard(bpy.types.Operator):
    """Compute the covisibility, write manifest.json and pack the scene into its shard"""

    bl_idname = "lenscope.write_shard"
    bl_label = "Write shard"
    bl_options = {"REGISTER"}

    @reported
    def execute(self, context):
        from lenscope.generator.pipeline import run_scene

        job = make_job(context)
        folder = generated_scene(context, job)
        missing = [k for k in range(len(read_poses(folder)[1]))
                   if not (folder / sf.pose_dir(k) / sf.RGB).is_file()]
        if missing:
            raise UserError(f"renders: {len(missing)} poses have no rgb.exr (first {missing[0]:04d}); "
                            "press Render poses first")
        with child_environment():
            run_scene(job, steps=SHARD_STEPS, show=False)
        s = context.scene.lenscope
        s.shard_path = str(job.shard_path)
        s.status = f"shard {job.shard_path.name} written"
        self.report({"INFO"}, f"Lenscope: shard {job.shard_path}")
        return {"FINISHED"}


CLASSES = [LENSCOPE_OT_reroll, LENSCOPE_OT_generate, LENSCOPE_OT_place_poses, LENSCOPE_OT_look_through,
           LENSCOPE_OT_render_poses, LENSCOPE_OT_write_shard]
