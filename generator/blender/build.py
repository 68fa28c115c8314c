"""Build ``scene.blend`` from a SceneSpec and its SceneMesh: objects, materials, lights, world, exposure.

One Blender mesh object per SceneMesh object-table row (world-space vertices, the object at the
identity), per-face material slots from ``face_material``, the per-corner ``uv`` as the ``UVMap`` layer.
Collections: ``Lenscope`` with children ``architecture``, ``furniture`` and ``lights``. The exposure
rule (``lenscope.generator.exposure``) renders a tiny probe panorama and sets Cycles' film exposure.
The file is saved under a temporary name and renamed into place.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import bpy
import numpy as np

from lenscope.colour import luminance
from lenscope.errors import UserError
from lenscope.generator.blender.images import ImageFiles
from lenscope.generator.blender.lights import make_light, make_world
from lenscope.generator.blender.materials import make_material
from lenscope.generator.blender.render import apply_settings, ensure_camera, render_equirect, select_device
from lenscope.generator.exposure import exposure_scale
from lenscope.generator.polygons import contains
from lenscope.generator.presets import RenderSettings
from lenscope.generator.spec import SceneSpec

MESH_FIELDS = ("vertices", "faces", "uv", "face_object", "face_material", "face_semantic", "face_solid", "objects")
#: Tiny probe render of the exposure rule (CPU, fixed seed: the same file gives the same exposure).
PROBE = RenderSettings(width=32, height=16, samples=8, max_bounces=6, diffuse_bounces=3, glossy_bounces=2,
                       transmission_bounces=4, clamp_indirect=0.0, device="CPU", persistent_data=True, threads=0)
#: OpenCV camera-to-world rotation of a gravity-aligned camera looking along world +X.
R_LOOK_X = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def mesh_arrays(mesh) -> dict:
    """The SceneMesh fields as numpy arrays / a list of object dicts (a SceneMesh, a dict or a mesh.npz path)."""
    if isinstance(mesh, (str, os.PathLike)):
        with np.load(mesh, allow_pickle=False) as z:
            src = {k: z[k] for k in z.files}
    elif isinstance(mesh, dict):
        src = mesh
    else:
        src = {k: getattr(mesh, k) for k in MESH_FIELDS if hasattr(mesh, k)}
    missing = [k for k in ("vertices", "faces", "face_material", "objects") if k not in src]
    if missing:
        raise ValueError(f"mesh: missing fields {missing}")
    out = dict(src)
    objs = src["objects"]
    if isinstance(objs, np.ndarray):
        objs = objs.item() if objs.ndim == 0 else objs.tolist()
    if isinstance(objs, (str, bytes)):
        objs = json.loads(objs)
    out["objects"] = list(objs)
    out["vertices"] = np.asarray(src["vertices"], dtype=np.float64)
    out["faces"] = np.asarray(src["faces"], dtype=np.int64)
    out["face_material"] = np.asarray(src["face_material"], dtype=np.int64)
    if src.get("uv") is not None:
        out["uv"] = np.asarray(src["uv"], dtype=np.float32)
    return out


def _collections(scene):
    root = bpy.data.collections.new("Lenscope")
    scene.collection.children.link(root)
    subs = {}
    for name in ("architecture", "furniture", "lights"):
        c = bpy.data.collections.new(name)
        root.children.link(c)
        subs[name] = c
    return root, subs


#: catalog models: edges between faces whose normals differ by more than this stay sharp
SMOOTH_ANGLE_DEG = 30.0


def _mesh_object(row: dict, m: dict, materials: dict[int, bpy.types.Material]) -> bpy.types.Object:
    s, n = int(row["face_start"]), int(row["face_count"])
    f = m["faces"][s:s + n]
    used, inv = np.unique(f, return_inverse=True)
    verts = m["vertices"][used]
    me = bpy.data.meshes.new(row["name"])
    me.vertices.add(len(verts))
    me.vertices.foreach_set("co", verts.astype(np.float32).ravel())
    me.loops.add(3 * n)
    me.loops.foreach_set("vertex_index", inv.reshape(-1).astype(np.int32))
    me.polygons.add(n)
    me.polygons.foreach_set("loop_start", np.arange(0, 3 * n, 3, dtype=np.int32))
    fm = m["face_material"][s:s + n]
    ids = sorted(int(i) for i in np.unique(fm))
    for mid in ids:
        if mid not in materials:
            raise UserError(f"mesh object {row['name']!r}: face material {mid} is not in the spec's materials")
        me.materials.append(materials[mid])
    me.polygons.foreach_set("material_index", np.searchsorted(ids, fm).astype(np.int32))
    if m.get("uv") is not None:
        uvl = me.uv_layers.new(name="UVMap")
        uvl.data.foreach_set("uv", m["uv"][s:s + n].reshape(-1).astype(np.float32))
    me.update(calc_edges=True)
    if row.get("asset"):
        # a catalog model is a smooth surface tessellated by its artist: smooth shading, sharp edges
        # kept above 30 degrees (shading normals only; the geometry and the ground truth are exact)
        me.shade_smooth()
        me.set_sharp_from_angle(angle=math.radians(SMOOTH_ANGLE_DEG))
    else:
        # flat: the mesh has no normals of its own, and smooth shading across the shared vertices of
        # box parts would bend light through window panes like a lens
        me.shade_flat()
    obj = bpy.data.objects.new(row["name"], me)
    obj["lenscope_category"] = str(row.get("category", ""))
    obj["lenscope_semantic"] = str(row.get("semantic", ""))
    return obj


def _free_point(scene, p: np.ndarray, clearance: float) -> bool:
    """True when rays in the 6 axis directions from ``p`` hit nothing closer than ``clearance``."""
    from mathutils import Vector

    dg = bpy.context.evaluated_depsgraph_get()
    for d in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)):
        hit, loc, *_ = scene.ray_cast(dg, Vector(p.tolist()), Vector(d))
        if hit and (Vector(loc) - Vector(p.tolist())).length < clearance:
            return False
    return True


def probe_poses(scene, spec: SceneSpec, vertices: np.ndarray, k: int = 1) -> list[np.ndarray]:
    """Up to ``k`` free camera poses (OpenCV c2w) for the exposure probe: points in the largest rooms."""
    cands = []
    rooms = sorted(spec.rooms, key=lambda r: (-(r.rect[2] - r.rect[0]) * (r.rect[3] - r.rect[1]), r.id))
    for r in rooms:
        x0, y0, x1, y1 = r.rect
        z = float(r.floor_z) + min(1.5, 0.55 * float(r.height))
        poly = r.polygon
        for fx, fy in ((0.5, 0.5), (0.3, 0.3), (0.7, 0.7), (0.3, 0.7), (0.7, 0.3)):
            x, y = x0 + fx * (x1 - x0), y0 + fy * (y1 - y0)
            if not contains(poly, x, y):  # outside an L- or U-shaped room
                x, y = poly[0][0] + 0.5 * (poly[1][0] - poly[0][0]), poly[0][1] + 0.6
            cands.append(np.array([x, y, z]))
    if not cands:
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        cands.append((lo + hi) / 2.0)
    out, used_rooms = [], set()
    for i, p in enumerate(cands):
        room = i // 5 if rooms else 0
        if room in used_rooms or not _free_point(scene, p, 0.3):
            continue
        c2w = np.eye(4)
        c2w[:3, :3], c2w[:3, 3] = R_LOOK_X, p
        out.append(c2w)
        used_rooms.add(room)
        if len(out) == k:
            break
    if not out:  # no free point found: use the first candidate anyway
        c2w = np.eye(4)
        c2w[:3, :3], c2w[:3, 3] = R_LOOK_X, cands[0]
        out.append(c2w)
    return out


def scale_emitters(scale: float) -> None:
    """Multiply every emitter of the file by ``scale``: light energies, world strength, emission shaders."""
    for light in bpy.data.lights:
        light.energy *= scale
    for world in bpy.data.worlds:
        if world.node_tree is not None:
            for node in world.node_tree.nodes:
                if node.bl_idname == "ShaderNodeBackground":
                    node.inputs["Strength"].default_value *= scale
    for mat in bpy.data.materials:
        if mat.node_tree is None:
            continue
        for node in mat.node_tree.nodes:
            if node.bl_idname == "ShaderNodeEmission":
                node.inputs["Strength"].default_value *= scale
            elif node.bl_idname == "ShaderNodeBsdfPrincipled":
                node.inputs["Emission Strength"].default_value *= scale


def apply_exposure_rule(scene, spec: SceneSpec, vertices: np.ndarray) -> dict:
    """Probe-render the scene and scale its emitters so that the median luminance is the key.

    Scaling the emitters (not the film) keeps scene radiance display-referred, so Cycles' indirect
    clamp means the same for every scene; the scale is stored as ``scene["lenscope_exposure"]``.
    """
    apply_settings(scene, PROBE)
    select_device(scene, "CPU")
    poses = probe_poses(scene, spec, vertices)
    lum = np.concatenate([luminance(render_equirect(scene, c2w)[0]).ravel() for c2w in poses])
    median = float(np.median(lum))
    scale = exposure_scale(median)
    scale_emitters(scale)
    scene["lenscope_exposure"] = scale
    scene["lenscope_probe_c2w"] = [float(x) for x in poses[0].ravel()]
    return {"probe_median": round(median, 8), "exposure": scale}


def build_blend(spec: SceneSpec, mesh, out_path: str | os.PathLike, *, texture_root: str | os.PathLike | None = None,
                asset_root: str | os.PathLike | None = None, exposure: bool = True) -> dict:
    """Build the Blender scene of ``spec`` + ``mesh`` and save it atomically to ``out_path``.

    ``texture_root`` is the CC0 texture library of the spec's texture sets; ``asset_root`` the asset
    library of its catalog images and HDRI (default: ``lenscope.generator.assets.default_library()``).
    Returns a summary: counts of objects, materials and lights, faces, the exposure and seconds.
    """
    t0 = time.perf_counter()
    out_path = Path(out_path)
    m = mesh_arrays(mesh)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.filepaths.save_version = 0
    scene = bpy.context.scene
    scene.name = "Lenscope"
    root, cols = _collections(scene)
    files = ImageFiles.for_spec(spec.to_dict(), texture_root or None, asset_root or None)
    # the Blender builders read the spec's JSON records
    materials = {mat.id: make_material(mat.to_dict(), files=files) for mat in spec.materials}
    n_obj = 0
    for row in m["objects"]:
        if int(row["face_count"]) == 0:
            continue
        obj = _mesh_object(row, m, materials)
        (cols["furniture"] if str(row["name"]).startswith("obj") else cols["architecture"]).objects.link(obj)
        n_obj += 1
    for light in spec.lights:
        make_light(light.to_dict(), cols["lights"])
    make_world(scene, spec.environment, cols["lights"], files=files)
    scene["lenscope_seed"] = int(spec.seed)
    scene["lenscope_generator_version"] = str(spec.generator_version)
    scene["lenscope_schema"] = str(spec.schema)
    ensure_camera(scene)
    summary = {"objects": n_obj, "materials": len(materials), "lights": len(cols["lights"].objects),
               "faces": int(len(m["faces"]))}
    t_build = time.perf_counter() - t0
    if exposure:
        summary.update(apply_exposure_rule(scene, spec, m["vertices"]))
    else:
        scene["lenscope_exposure"] = 1.0
        summary["exposure"] = 1.0
    apply_settings(scene, RenderSettings())  # the file opens with the default render settings
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(f".{out_path.stem}.tmp-{os.getpid()}.blend")
    try:
        bpy.ops.wm.save_as_mainfile(filepath=str(tmp), check_existing=False, compress=True, copy=True)
        os.replace(tmp, out_path)
    finally:
        if tmp.exists():
            tmp.unlink()
    summary["seconds_build"] = round(t_build, 3)
    summary["seconds_total"] = round(time.perf_counter() - t0, 3)
    return summary
