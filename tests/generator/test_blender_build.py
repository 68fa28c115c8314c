"""Blender build with the real bpy (in fresh worker processes): objects, materials, lights, world and
collections as the spec says; the saved .blend reopens; a generated scene previews well exposed."""

import json
import subprocess
import sys

import numpy as np
import pytest

from lenscope.generator.blender_jobs import run_worker
from lenscope.generator.materials import FAMILIES
from lenscope.generator.textures import TextureLibrary, make_test_library

from boxroom import box_room, save_inputs

pytestmark = [pytest.mark.blender]

INSPECT = r"""
import json, sys
import bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
s = bpy.context.scene
def coll(o):
    return [c.name for c in o.users_collection]
out = {
 "objects": {o.name: {"type": o.type, "collections": coll(o),
             "polys": len(o.data.polygons) if o.type == "MESH" else 0,
             "materials": [m.name for m in o.data.materials] if o.type == "MESH" else [],
             "mat_index": sorted({p.material_index for p in o.data.polygons}) if o.type == "MESH" else [],
             "uv": [l.name for l in o.data.uv_layers] if o.type == "MESH" else [],
             "light": {"type": o.data.type, "energy": o.data.energy, "color": list(o.data.color)} if o.type == "LIGHT" else None}
             for o in s.objects},
 "materials": {m.name: {"family": m.get("lenscope_family"), "id": m.get("lenscope_id"),
               "nodes": sorted({n.bl_idname for n in m.node_tree.nodes})} for m in bpy.data.materials},
 "children": {c.name: sorted(ch.name for ch in c.children) for c in bpy.data.collections},
 "props": {k: s[k] for k in ("lenscope_seed", "lenscope_generator_version", "lenscope_exposure")},
 "film_exposure": s.cycles.film_exposure, "engine": s.render.engine,
 "world": sorted({n.bl_idname for n in s.world.node_tree.nodes}),
 "images": {i.name: i.packed_file is not None for i in bpy.data.images if i.source == "FILE"},
}
print("RESULT " + json.dumps(out))
"""


def inspect(blend):
    p = subprocess.run([sys.executable, "-c", INSPECT, str(blend)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")][-1][7:])


def check_against(info, spec, mesh_objects, face_material):
    """Every non-empty mesh row is one object with the right material slots; materials and lights match."""
    for row in mesh_objects:
        if row["face_count"] == 0:
            continue
        o = info["objects"][row["name"]]
        assert o["type"] == "MESH" and o["polys"] == row["face_count"] and o["uv"] == ["UVMap"]
        fm = face_material[row["face_start"]:row["face_start"] + row["face_count"]]
        ids = sorted(int(i) for i in np.unique(fm))
        assert [info["materials"][m]["id"] for m in o["materials"]] == ids
        assert o["mat_index"] == list(range(len(ids)))
        assert o["collections"] == (["furniture"] if row["name"].startswith("obj") else ["architecture"])
    fams = {m["id"]: m["family"] for m in info["materials"].values() if m["id"] is not None}
    assert fams == {int(m["id"]): m["family"] for m in spec["materials"]}
    lights = {n: o for n, o in info["objects"].items() if o["type"] == "LIGHT"}
    for rec in spec["lights"]:
        light = lights[f"light{rec['id']}_{rec['kind']}"]["light"]
        exposure = info["props"]["lenscope_exposure"]
        assert light["type"] == rec["kind"].upper()
        assert light["energy"] == pytest.approx(rec["power_w"] * exposure, rel=1e-5)
        assert all(c["collections"] == ["lights"] for c in lights.values())
    assert ("sun" in lights) == (spec["environment"]["sun_strength"] > 0)
    assert info["children"]["Lenscope"] == ["architecture", "furniture", "lights"]
    assert "ShaderNodeTexSky" in info["world"]
    assert info["props"]["lenscope_seed"] == spec["seed"]
    assert info["props"]["lenscope_generator_version"] == spec["generator_version"]
    assert info["engine"] == "CYCLES"


def test_box_room_with_every_family_and_a_cc0_texture(tmp_path):
    spec, mesh = box_room(furniture_box=True, swatches=FAMILIES, seed=5)
    lib = TextureLibrary.open(make_test_library(tmp_path / "lib"))
    spec["materials"][0]["texture"] = lib.pick("parquet", np.random.default_rng(1))  # the floor
    spec["provenance"] = lib.provenance(spec["materials"][0]["texture"])
    spec_path, mesh_path = save_inputs(tmp_path, spec, mesh)
    res = run_worker({"kind": "build", "spec": spec_path, "mesh": mesh_path, "out": str(tmp_path / "scene.blend"),
                      "texture_root": str(tmp_path / "lib"), "exposure": False}, tmp_path, timeout=300)
    assert res["objects"] == 4 + len(FAMILIES) and res["materials"] == len(spec["materials"])
    assert not list(tmp_path.glob(".scene*"))  # no temporary file left behind
    info = inspect(tmp_path / "scene.blend")
    check_against(info, spec, json.loads(mesh["objects"]), mesh["face_material"])
    assert {m["family"] for m in info["materials"].values()} >= set(FAMILIES)
    floor = info["materials"][info["objects"]["room0_floor"]["materials"][0]]
    assert "ShaderNodeTexImage" in floor["nodes"] and "ShaderNodeNormalMap" in floor["nodes"]
    assert info["images"] and all(info["images"].values())  # packed: the .blend is self-contained
    by_family = {m["family"]: m["nodes"] for m in info["materials"].values() if m["id"] is not None and m["id"] > 0}
    assert "ShaderNodeTexBrick" in by_family["tiles"] and "ShaderNodeTexWave" in by_family["wood_oak"]
    assert "ShaderNodeEmission" in by_family["emission"]


FINISH_INSPECT = r"""
import json, sys
import numpy as np
import bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
out = {}
for m in bpy.data.materials:
    texs = [n for n in m.node_tree.nodes if n.bl_idname == "ShaderNodeTexImage"]
    maps = {}
    for n in texs:
        img = n.image
        px = np.empty(img.size[0] * img.size[1] * 4, np.float32)
        img.pixels.foreach_get(px)
        px = np.round(px.reshape(img.size[1], img.size[0], 4)[::-1] * 255).astype(np.uint8)  # row 0 at the top
        kind = img.name.rsplit("_", 1)[-1]
        maps[kind] = {"packed": img.packed_file is not None, "space": img.colorspace_settings.name,
                      "size": list(img.size), "sum": int(px[..., :3 if kind != "roughness" else 1].astype(np.int64).sum())}
    mapping = [n for n in m.node_tree.nodes if n.bl_idname == "ShaderNodeMapping"]
    normal = [n for n in m.node_tree.nodes if n.bl_idname == "ShaderNodeNormalMap"]
    out[m.name] = {"maps": maps, "scale": list(mapping[0].inputs["Scale"].default_value) if mapping else None,
                   "rot": list(mapping[0].inputs["Rotation"].default_value) if mapping else None,
                   "normal_linked": bool(normal) and normal[0].outputs[0].is_linked}
print("RESULT " + json.dumps(out))
"""


def test_procedural_finishes_build_with_their_images_packed(tmp_path):
    from lenscope.generator.materials import sample_material
    from lenscope.generator.procedural_textures import maps_of, texture_record

    spec, mesh = box_room(seed=2)
    finishes = {0: ("tiles", True), 1: ("brick", True), 3: ("wood_panel", False), 5: ("ceiling_panels", True)}
    for mid, (fam, along_u) in finishes.items():
        rng = np.random.default_rng(mid)
        params = sample_material(fam, rng)["params"]
        spec["materials"][mid] = {"id": mid, "family": fam, "params": params,
                                  "texture": texture_record(fam, params, rng, along_u=along_u, size=256)}
    spec_path, mesh_path = save_inputs(tmp_path, spec, mesh)
    run_worker({"kind": "build", "spec": spec_path, "mesh": mesh_path, "out": str(tmp_path / "scene.blend"),
                "exposure": False}, tmp_path, timeout=300)
    p = subprocess.run([sys.executable, "-c", FINISH_INSPECT, str(tmp_path / "scene.blend")], capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    info = json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")][-1][7:])
    for mid, (fam, along_u) in finishes.items():
        tex = spec["materials"][mid]["texture"]
        got = info[f"mat{mid}_{fam}"]
        assert set(got["maps"]) == {"color", "roughness", "normal"} and got["normal_linked"]
        assert got["scale"][:2] == pytest.approx([1.0 / tex["scale_m"]] * 2, rel=1e-6)
        assert got["rot"][2] == pytest.approx(0.0 if along_u else np.pi / 2)
        want = maps_of(tex)
        for name, arr in (("color", want.color), ("roughness", want.roughness), ("normal", want.normal)):
            m = got["maps"][name]
            assert m["packed"] and m["size"] == [256, 256]
            assert m["space"] == ("sRGB" if name == "color" else "Non-Color")
            assert m["sum"] == int(arr.astype(np.int64).sum())  # the very pixels of the numpy maps
    assert info["mat2_painted_plaster"]["maps"] == {}  # paint stays a node graph


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.meshes import build_meshes
    from lenscope.generator.spec import generate_spec

    d = tmp_path_factory.mktemp("gen")
    spec = generate_spec(4, SceneConfig().replace(density="sparse"))
    mesh = build_meshes(spec)
    (d / "scene.json").write_text(json.dumps(spec.to_dict()))
    mesh.save(d / "mesh.npz")
    res = run_worker({"kind": "build", "spec": str(d / "scene.json"), "mesh": str(d / "mesh.npz"),
                      "out": str(d / "scene.blend")}, d, timeout=300)
    return d, spec.to_dict(), mesh, res


def test_generated_scene_builds_as_its_spec_says(generated):
    d, spec, mesh, res = generated
    assert res["faces"] == mesh.n_faces and res["lights"] == len(spec["lights"]) + (spec["environment"]["sun_strength"] > 0)
    info = inspect(d / "scene.blend")
    check_against(info, spec, mesh.objects, mesh.face_material)
    finishes = [m for m in spec["materials"] if (m["texture"] or {}).get("kind") == "procedural"]
    assert finishes and all(info["images"].values())
    for m in finishes:
        nodes = info["materials"][f"mat{m['id']}_{m['family']}"]["nodes"]
        assert "ShaderNodeTexImage" in nodes and "ShaderNodeNormalMap" in nodes and "ShaderNodeMapping" in nodes
    assert info["film_exposure"] == 1.0 and res["exposure"] == pytest.approx(info["props"]["lenscope_exposure"])
    assert res["exposure"] != 1.0


@pytest.mark.cycles
def test_generated_scene_preview_is_well_exposed(generated):
    from PIL import Image

    d, _, _, res = generated
    png = d / "preview.png"
    run_worker({"kind": "preview", "blend": str(d / "scene.blend"), "c2w": None, "out": str(png),
                "width": 64, "height": 32, "samples": 4, "device": "CPU"}, d / "preview", timeout=300)
    srgb = np.asarray(Image.open(png).convert("RGB"), dtype=np.float64) / 255.0
    assert srgb.shape == (32, 64, 3)
    lin = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    lum = lin @ np.array([0.2126, 0.7152, 0.0722])
    assert 0.04 < float(np.median(lum)) < 0.6, float(np.median(lum))
    assert (lum > 0.99).mean() < 0.15 and (lum < 0.005).mean() < 0.3


def test_worker_cli_exit_codes(tmp_path):
    bad = tmp_path / "job.json"
    bad.write_text(json.dumps({"kind": "build", "spec": str(tmp_path / "nope.json"), "mesh": "x", "out": "y"}))
    p = subprocess.run([sys.executable, "-m", "lenscope.generator.blender.worker", str(bad)], capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 1
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "nope.json" in errors[0]
