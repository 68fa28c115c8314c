"""Catalog furniture in generated scenes: records, share, hulls, clearances, determinism, meshes.

A small asset library written by the tests (tests/generator/asset_library.py) keeps them hermetic;
the same checks run against the installed library (``lenscope assets fetch``) when there is one,
and fall back to the small library otherwise, so every check always asserts something.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import MultiPoint, Polygon

from lenscope.atomic import dumps_json, sha256_file
from lenscope.errors import UserError
from lenscope.generator.asset_check import check_assets
from lenscope.generator.asset_furniture import (
    CATALOG_ONLY,
    NO_LIBRARY_NOTE,
    SCALE_TOLERANCE,
    Catalog,
    is_catalog,
    lenscope_category,
    resolve_library,
    world_hull,
)
from lenscope.generator.assets import AssetLibrary, default_library
from lenscope.generator.config import SceneConfig
from lenscope.generator.furniture import REGISTRY
from lenscope.generator.meshes import build_meshes
from lenscope.generator.spec import SceneSpec, generate_spec

from asset_library import make_asset_library

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
DENSE = SceneConfig(density="dense", rooms=(2, 3))
SEEDS = (0, 1, 2, 3)

@pytest.fixture(scope="module")
def small(tmp_path_factory) -> AssetLibrary:
    return AssetLibrary.open(make_asset_library(tmp_path_factory.mktemp("assets") / "lib"))


@pytest.fixture(scope="module", params=["small", "installed"])
def library(request, small) -> AssetLibrary:
    """The small library, and the installed one (the small one again where none is installed)."""
    if request.param == "installed":
        return default_library() or small
    return small


@pytest.fixture(scope="module")
def scenes(library) -> dict:
    out = {}
    for seed in SEEDS:
        spec = generate_spec(seed, DENSE, library=library)
        out[seed] = (spec, build_meshes(spec, library=library))
    return out


def _catalog_objects(spec) -> list[dict]:
    return [ob.to_dict() for ob in spec.objects if ob.is_catalog]


def _rows(mesh) -> dict[int, int]:
    return {int(o["name"].split("_", 1)[0][3:]): i for i, o in enumerate(mesh.objects) if o["name"].startswith("obj")}


def _object_faces(mesh, row: int) -> slice:
    o = mesh.objects[row]
    return slice(o["face_start"], o["face_start"] + o["face_count"])


def _without_asset_fields(spec) -> str:
    d = spec.to_dict()
    d.pop("assets")
    d["config"].pop("assets")
    d["config"].pop("asset_share")
    return dumps_json(d)


# -- records ------------------------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.timeout(300)
def test_catalog_objects_carry_their_records(library, scenes) -> None:
    ledger = library.root / "ledger.json"
    ledger_mesh = {e.id: next(f.sha256 for f in e.files if f.path.endswith("/mesh.npz")) for e in library.furniture()}
    placed = 0
    for spec, _mesh in scenes.values():
        doc = spec.to_dict()
        assert spec.assets == {"ledger_sha256": sha256_file(ledger), "format": "lenscope-assets/1"}
        materials = doc["materials"]
        prov = {p["asset"]: p for p in spec.provenance}
        for ob in _catalog_objects(spec):
            placed += 1
            entry = library.entry(ob["asset"])
            assert ob["category"] == lenscope_category(entry) and (ob["category"] in REGISTRY or ob["category"] in CATALOG_ONLY)
            assert entry.category.lower() != "exterior" and not entry.record.get("door_or_window")
            assert ob["asset_sha256"] == ledger_mesh[ob["asset"]]
            s = ob["scale"]
            assert s[0] == s[1] == s[2] and abs(s[0] - 1.0) <= SCALE_TOLERANCE + 1e-9
            assert ob["params"]["asset"] == ob["asset"] and ob["params"]["scale"] == s[0]
            assert len(ob["position"]) == 3 and 0.0 <= ob["yaw_deg"] < 360.0
            groups = library.load_mesh(ob["asset"]).groups
            assert sorted(ob["materials"]) == [f"g{i:03d}" for i in range(len(groups))]
            for i, g in enumerate(groups):
                m = materials[ob["materials"][f"g{i:03d}"]]
                assert m["family"] == "asset" and m["params"]["opacity"] == pytest.approx(g.opacity)
                assert m["params"]["roughness"] == 0.5
                lin = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in g.diffuse]
                np.testing.assert_allclose(m["params"]["base_color"], lin, atol=2e-6)
                tex = m["texture"]
                if g.texture is None:
                    assert tex is None
                else:
                    assert tex["kind"] == "asset_image" and tex["asset"] == ob["asset"]
                    assert tex["path"] == f"furniture/{ob['asset']}/{g.texture.name}"
                    assert tex["sha256"] == sha256_file(library.root / tex["path"]) and tex["path"] in prov
            assert f"furniture/{ob['asset']}/mesh.npz" in prov
    assert placed >= 10


@pytest.mark.timeout(120)
def test_exterior_models_and_doors_are_never_mapped(small) -> None:
    assert lenscope_category(small.entry("bench")) is None
    assert lenscope_category(small.entry("doorFrame")) is None
    cat = Catalog(small, REGISTRY, 0.8)
    assert "bench" not in {m for ms in cat.by_category.values() for m in ms}
    assert cat.by_category["dining_table"]["oakTable"].placement == "free"
    assert cat.by_category["wall_lamp"]["wallLight"].placement == "wall_hung"
    assert cat.by_category["prop"]["cupcake"].rooms == ("kitchen",)


@pytest.mark.timeout(60)
def test_miscellaneous_props_get_rooms_of_their_own(small) -> None:
    """A prop of a catalog category with no rooms (``Miscellaneous``) is placed in MODEL_ROOMS's rooms;
    one without an entry there is not placed at all."""
    from lenscope.generator.assets import AssetEntry, AssetLibrary

    base = small.entry("cupcake").record
    entries = [AssetEntry.from_dict(dict(base, id=i, name=i, category="Miscellaneous")) for i in ("headphones", "kalender")]
    cat = Catalog(AssetLibrary(small.root, entries), REGISTRY, 0.8)
    assert cat.by_category["prop"]["headphones"].rooms == ("living_room", "bedroom", "office")
    assert "kalender" not in cat.by_category["prop"]  # a prop, but Miscellaneous says no room


# -- share ----------------------------------------------------------------------------------------------
def _covered_share(spec, catalog: Catalog) -> tuple[int, int]:
    """(catalog pieces, pieces) among the pieces of categories with catalog models for their room
    (catalog-only categories left out)."""
    n = k = 0
    doc = spec.to_dict()
    for ob in doc["objects"]:
        if ob["category"] in CATALOG_ONLY:
            continue
        if catalog.models_for(ob["category"], doc["rooms"][ob["room"]]["type"]):
            n += 1
            k += int("asset" in ob)
    return k, n


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_asset_share_is_respected(small) -> None:
    shares = {}
    for share in (0.0, 0.5, 1.0):
        cfg = DENSE.replace(asset_share=share)
        catalog = Catalog(small, REGISTRY, share)
        k = n = 0
        for seed in range(6):
            a, b = _covered_share(generate_spec(seed, cfg, library=small), catalog)
            k, n = k + a, n + b
        shares[share] = k / n
    assert shares[0.0] == 0.0 and shares[1.0] >= 0.95 and 0.3 <= shares[0.5] <= 0.7, shares


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_share_zero_draws_the_procedural_scene(small) -> None:
    for seed in (0, 3):
        cfg = DENSE.replace(asset_share=0.0)
        with_lib = generate_spec(seed, cfg, library=small)
        assert _without_asset_fields(with_lib) == _without_asset_fields(generate_spec(seed, cfg))


# -- geometry -------------------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.timeout(300)
def test_footprints_are_the_model_hulls(library, scenes) -> None:
    """Placement used each model's convex footprint hull: it is the built triangles' plan hull, and
    for round or L-shaped models it is smaller than the bounding box."""
    smaller = 0
    for spec, mesh in scenes.values():
        rows = _rows(mesh)
        for ob in _catalog_objects(spec):
            hull_local = library.load_mesh(ob["asset"]).footprint.astype(np.float64) * ob["scale"][0]
            placed = Polygon(world_hull(hull_local, ob["position"], ob["yaw_deg"]))
            v = mesh.vertices[np.unique(mesh.faces[_object_faces(mesh, rows[ob["id"]])])]
            built = MultiPoint(v[:, :2]).convex_hull
            assert placed.symmetric_difference(built).area < 1e-4 * max(built.area, 1e-3), ob["asset"]
            sx, sy, _ = ob["params"]["size"]
            smaller += placed.area < 0.95 * sx * sy
    assert smaller >= 1


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_no_interpenetration_and_inside_rooms(scenes) -> None:
    """Objects whose height ranges overlap have disjoint plan hulls (parent and child exempt), on the
    built meshes; every catalog piece stays inside its room."""
    for seed, (spec, mesh) in scenes.items():
        doc = spec.to_dict()
        rows = _rows(mesh)
        info = []
        for ob in doc["objects"]:
            v = mesh.vertices[np.unique(mesh.faces[_object_faces(mesh, rows[ob["id"]])])]
            info.append((ob, MultiPoint(v[:, :2]).convex_hull, v[:, 2].min(), v[:, 2].max()))
            if "asset" in ob:
                r = doc["rooms"][ob["room"]]
                x0, y0, x1, y1 = r["rect"]
                assert x0 <= v[:, 0].min() and v[:, 0].max() <= x1 and y0 <= v[:, 1].min() and v[:, 1].max() <= y1
                room = Polygon(r.get("polygon") or [[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
                assert room.buffer(1e-6, join_style="mitre").contains(info[-1][1])  # inside an L or U too
                assert v[:, 2].max() <= r["floor_z"] + r["height"]
        for i, (a, ha, za0, za1) in enumerate(info):
            for b, hb, zb0, zb1 in info[i + 1:]:
                if a.get("parent") == b["id"] or b.get("parent") == a["id"] or min(za1, zb1) - max(za0, zb0) <= 1e-6:
                    continue
                assert ha.intersection(hb).area < 1e-6, f"seed {seed}: {a['category']} {a['id']} / {b['category']} {b['id']}"


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_pieces_on_catalog_tops_stand_on_them(scenes) -> None:
    """A child of a catalog piece stands at that piece's top and inside its plan."""
    children = 0
    for spec, mesh in scenes.values():
        doc = spec.to_dict()
        rows = _rows(mesh)
        by_id = {ob["id"]: ob for ob in doc["objects"]}
        for ob in doc["objects"]:
            host = by_id.get(ob["parent"]) if ob["parent"] is not None else None
            if host is None or "asset" not in host:
                continue
            children += 1
            hv = mesh.vertices[np.unique(mesh.faces[_object_faces(mesh, rows[host["id"]])])]
            cv = mesh.vertices[np.unique(mesh.faces[_object_faces(mesh, rows[ob["id"]])])]
            assert MultiPoint(hv[:, :2]).convex_hull.buffer(1e-6).contains(MultiPoint(cv[:, :2]).convex_hull)
            assert hv[:, 2].min() < cv[:, 2].min() < hv[:, 2].max() + 1e-6
    assert children >= 1


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_meshes_carry_the_asset_triangles_uvs_and_glass(library, small, scenes) -> None:
    transparent = 0
    for spec, mesh in scenes.values():
        rows = _rows(mesh)
        for ob in _catalog_objects(spec):
            model = library.load_mesh(ob["asset"])
            sl = _object_faces(mesh, rows[ob["id"]])
            assert sl.stop - sl.start == len(model.faces)
            th = np.radians(ob["yaw_deg"])
            R = np.array([[np.cos(th), -np.sin(th), 0.0], [np.sin(th), np.cos(th), 0.0], [0.0, 0.0, 1.0]])
            want = (model.vertices.astype(np.float64) * ob["scale"][0]) @ R.T + np.asarray(ob["position"])
            np.testing.assert_allclose(mesh.vertices[mesh.faces[sl]], want[model.faces], atol=1e-9)
            start = sl.start
            for i, g in enumerate(model.groups):
                gs = slice(start, start + len(g.faces))
                start += len(g.faces)
                if g.uvs is not None:
                    np.testing.assert_array_equal(mesh.uv[gs], g.uvs[g.faces])
                assert (mesh.face_material[gs] == ob["materials"][f"g{i:03d}"]).all()
                assert (mesh.face_solid[gs] == (not g.transparent)).all()
                transparent += int(g.transparent)
    if library is small:  # its desk lamp has a glass shade
        assert transparent >= 1


# -- lights ---------------------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.timeout(300)
def test_catalog_lamps_light_up_at_their_light_sources(small) -> None:
    lit = 0
    for seed in range(6):
        spec = generate_spec(seed, DENSE.replace(lamp_on_probability=1.0), library=small)
        doc = spec.to_dict()
        lights = {li["object"]: li for li in doc["lights"] if li["object"] is not None}
        for ob in _catalog_objects(spec):
            sources = small.entry(ob["asset"]).record["light_sources_m"]
            if not sources:
                assert ob["id"] not in lights
                continue
            th = np.radians(ob["yaw_deg"])
            lx, ly, lz = np.mean(sources, axis=0) * ob["scale"][0]
            want = [ob["position"][0] + np.cos(th) * lx - np.sin(th) * ly,
                    ob["position"][1] + np.sin(th) * lx + np.cos(th) * ly, ob["position"][2] + lz]
            np.testing.assert_allclose(lights[ob["id"]]["position"], want, atol=1e-5)
            assert lights[ob["id"]]["power_w"] == ob["params"]["power_w"] > 0
            lit += 1
    assert lit >= 2


# -- determinism ------------------------------------------------------------------------------------------
_HASH_SCENE = """
import hashlib, sys
from lenscope.generator.assets import AssetLibrary
from lenscope.generator.config import SceneConfig
from lenscope.generator.meshes import build_meshes
from lenscope.generator.spec import generate_spec
lib = AssetLibrary.open(sys.argv[1])
spec = generate_spec(int(sys.argv[2]), SceneConfig(density="dense", rooms=(2, 3)), library=lib)
doc = spec.to_dict()
print(hashlib.sha256(spec.to_json().encode()).hexdigest(), hashlib.sha256(build_meshes(spec, library=lib).to_bytes()).hexdigest())
"""


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_same_bytes_in_process_and_across_hash_seeds(small) -> None:
    seed = 2
    a = generate_spec(seed, DENSE, library=small)
    b = generate_spec(seed, DENSE, library=small)
    assert a.to_json() == b.to_json() and _catalog_objects(a)
    ma, mb = build_meshes(a, library=small).to_bytes(), build_meshes(b, library=small).to_bytes()
    assert ma == mb
    here = f"{hashlib.sha256(a.to_json().encode()).hexdigest()} {hashlib.sha256(ma).hexdigest()}"
    for hash_seed in ("0", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed, PYTHONPATH=str(HERE))
        p = subprocess.run([sys.executable, "-c", _HASH_SCENE, str(small.root), str(seed)], capture_output=True,
                           text=True, timeout=240, env=env, cwd=ROOT)
        assert p.returncode == 0, p.stderr[-2000:]
        assert p.stdout.split()[-2:] == here.split()


# -- configuration, verification --------------------------------------------------------------------------
@pytest.mark.timeout(60)
def test_config_names_the_library(small, tmp_path, monkeypatch, capsys) -> None:
    assert SceneConfig(assets=str(small.root)).assets == str(small.root)
    with pytest.raises(UserError, match=str(tmp_path / "nothing")):
        SceneConfig(assets=str(tmp_path / "nothing"))
    with pytest.raises(UserError, match="asset_share"):
        SceneConfig(asset_share=1.5)
    assert SceneConfig.from_dict(SceneConfig(assets="none").to_dict()).assets == "none"
    assert resolve_library("none") is None
    assert resolve_library(str(small.root)).root == small.root
    monkeypatch.setenv("LENSCOPE_ASSETS", str(tmp_path / "empty"))
    from lenscope.generator import asset_furniture

    asset_furniture._note_no_library.cache_clear()
    assert resolve_library("auto") is None and resolve_library("auto") is None
    assert capsys.readouterr().err.count(NO_LIBRARY_NOTE) == 1
    monkeypatch.setenv("LENSCOPE_ASSETS", str(small.root))
    assert resolve_library("auto").root == small.root


@pytest.mark.timeout(120)
def test_default_library_folder_is_not_the_working_directory(tmp_path, monkeypatch) -> None:
    from lenscope.generator.assets.fetch import default_dir

    monkeypatch.delenv("LENSCOPE_ASSETS", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    assert default_dir() == tmp_path / "cache" / "lenscope" / "assets"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert default_dir() == Path.home() / ".cache" / "lenscope" / "assets"
    monkeypatch.setenv("LENSCOPE_ASSETS", str(tmp_path / "lib"))
    assert default_dir() == tmp_path / "lib"


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_check_assets_names_missing_and_changed_assets(small, tmp_path) -> None:
    import shutil

    spec = generate_spec(1, DENSE, library=small).to_dict()
    objs = [ob for ob in spec["objects"] if "asset" in ob]
    assert objs and check_assets(spec, small) == []
    assert len(check_assets(spec, None)) == len(objs)
    copy = tmp_path / "lib"
    shutil.copytree(small.root, copy)
    victim = objs[0]["asset"]
    with open(copy / "furniture" / victim / "mesh.npz", "ab") as f:
        f.write(b"x")
    problems = check_assets(spec, AssetLibrary.open(copy))
    named = [ob for ob in objs if ob["asset"] == victim]
    assert len(problems) == len(named) and all(victim in p and "sha256" in p for p in problems)
    assert all(f"object {ob['id']} " in p for ob, p in zip(named, problems))
    ledger = json.loads((copy / "ledger.json").read_text())
    ledger["assets"] = [a for a in ledger["assets"] if a["id"] != victim]
    (copy / "ledger.json").write_text(json.dumps(ledger))
    assert all("missing" in p for p in check_assets(spec, AssetLibrary.open(copy)))
    with pytest.raises(UserError, match=victim):
        build_meshes(SceneSpec.from_dict(spec), library=AssetLibrary.open(copy))


# -- the .blend has the same geometry ----------------------------------------------------------------------
_READ_BLEND = r"""
import sys
import bpy
import numpy as np
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
dg = bpy.context.evaluated_depsgraph_get()
out = {}
for o in bpy.context.scene.objects:
    if o.type != "MESH" or not o.name.startswith("obj"):
        continue
    ev = o.evaluated_get(dg)
    me = ev.to_mesh()
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    loops = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", loops)
    uv = np.empty(len(me.loops) * 2, np.float32)
    me.uv_layers["UVMap"].data.foreach_get("uv", uv)
    mi = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("material_index", mi)
    world = np.array(o.matrix_world, dtype=np.float64)
    v = co.reshape(-1, 3).astype(np.float64) @ world[:3, :3].T + world[:3, 3]
    out[o.name + "/corners"] = v[loops].reshape(-1, 3, 3)
    out[o.name + "/uv"] = uv.reshape(-1, 3, 2)
    out[o.name + "/material"] = np.array([int(ev.material_slots[i].material["lenscope_id"]) for i in mi], np.int32)
    ev.to_mesh_clear()
np.savez(sys.argv[2], **out)
"""


@pytest.mark.blender
@pytest.mark.timeout(600)
def test_blend_geometry_equals_mesh_npz(small, tmp_path) -> None:
    from lenscope.generator.blender_jobs import run_worker

    spec = generate_spec(4, SceneConfig(density="dense", rooms=(1, 2)), library=small)
    doc = spec.to_dict()
    mesh = build_meshes(spec, library=small)
    assert _catalog_objects(spec)
    (tmp_path / "scene.json").write_text(spec.to_json())
    mesh.save(tmp_path / "mesh.npz")
    run_worker({"kind": "build", "spec": str(tmp_path / "scene.json"), "mesh": str(tmp_path / "mesh.npz"),
                "out": str(tmp_path / "scene.blend"), "asset_root": str(small.root), "exposure": False},
               tmp_path, timeout=540)
    p = subprocess.run([sys.executable, "-c", _READ_BLEND, str(tmp_path / "scene.blend"), str(tmp_path / "blend.npz")],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    got = np.load(tmp_path / "blend.npz")
    furniture = [o for o in mesh.objects if o["name"].startswith("obj")]
    assert {k.split("/")[0] for k in got.files} == {o["name"] for o in furniture}
    for o in furniture:
        sl = slice(o["face_start"], o["face_start"] + o["face_count"])
        want = mesh.vertices[mesh.faces[sl]]
        corners = got[o["name"] + "/corners"]
        assert corners.shape == want.shape, o["name"]
        np.testing.assert_allclose(corners, want, atol=2e-6 * max(1.0, float(np.abs(want).max())), err_msg=o["name"])
        np.testing.assert_allclose(got[o["name"] + "/uv"], mesh.uv[sl], atol=1e-6, err_msg=o["name"])
        np.testing.assert_array_equal(got[o["name"] + "/material"], mesh.face_material[sl], err_msg=o["name"])
    assert any(is_catalog(ob["params"]) for ob in doc["objects"])


@pytest.mark.blender
@pytest.mark.cycles
@pytest.mark.timeout(900)
def test_pipeline_scene_with_catalog_furniture_verifies_and_names_a_changed_asset(small, tmp_path, capsys) -> None:
    import shutil

    from lenscope.cli import main
    from lenscope.generator.pipeline import make_job, run_scene
    from lenscope.generator.verify import verify_scene

    lib = tmp_path / "lib"
    shutil.copytree(small.root, lib)
    out = tmp_path / "out"
    job = make_job(4, density="dense", preset="test", out=out, device="CPU",
                   config=SceneConfig(rooms=(1, 2), assets=str(lib)))
    run_scene(job, show=False)
    spec = json.loads((job.scene_dir / "scene.json").read_text())
    catalog = [ob for ob in spec["objects"] if "asset" in ob]
    assert catalog and spec["assets"]["ledger_sha256"] == sha256_file(lib / "ledger.json")
    rows = {r.category: r for r in verify_scene(4, out, workdir=tmp_path / "again")}
    assert all(rows[c].status == "PASS" for c in ("assets", "spec", "meshes", "depth", "rgb")), rows
    victim = catalog[0]
    with open(lib / "furniture" / victim["asset"] / "mesh.npz", "ab") as f:
        f.write(b"changed")
    rows = verify_scene(4, out)
    assert [r.category for r in rows] == ["receipts", "assets"] and rows[1].status == "FAIL"
    assert f"object {victim['id']} ({victim['category']})" in rows[1].detail and victim["asset"] in rows[1].detail
    capsys.readouterr()
    assert main(["verify", "--seed", "4", "--out", str(out), "--quiet"]) == 1
    printed = capsys.readouterr().out
    assert "assets" in printed and "verify: FAIL (assets)" in printed
