"""SceneMesh: arrays and object table, architecture pieces, furniture assembly, mesh.npz I/O."""

from __future__ import annotations

import numpy as np
import pytest
from shell_areas import expected_floor_area, expected_wall_area, triangle_area

from lenscope.errors import IntegrityError
from lenscope.generator.meshes import SceneMesh, box_uv, build_meshes, door_leaf_mesh, wall_face
from lenscope.generator.semantics import CLASSES, semantic_id
from lenscope.generator.spec import generate_spec


@pytest.fixture(scope="module")
def built():
    spec = generate_spec(11)
    return spec, build_meshes(spec)


def test_arrays_and_object_table(built):
    spec, m = built
    F = m.n_faces
    assert m.vertices.dtype == np.float64 and m.faces.dtype == np.int32 and m.uv.dtype == np.float32
    assert m.uv.shape == (F, 3, 2) and m.face_semantic.dtype == np.int16 and m.face_solid.dtype == bool
    assert m.faces.min() >= 0 and m.faces.max() < len(m.vertices)
    start = 0
    for row, o in enumerate(m.objects):  # contiguous, in order, covering every face
        assert o["face_start"] == start and o["face_count"] > 0
        sl = slice(start, start + o["face_count"])
        assert (m.face_object[sl] == row).all()
        assert sorted(set(m.face_material[sl].tolist())) == o["material_ids"]
        start += o["face_count"]
    assert start == F
    assert m.face_material.max() < len(spec.to_dict()["materials"])
    assert m.face_semantic.max() < len(CLASSES)
    names = {o["name"] for o in m.objects}
    for r in spec.to_dict()["rooms"]:
        assert {f"room{r['id']}_floor", f"room{r['id']}_walls", f"room{r['id']}_ceiling"} <= names
    for ob in spec.to_dict()["objects"]:
        assert f"obj{ob['id']}_{ob['category']}" in names
    for o in spec.to_dict()["openings"]:
        assert f"opening{o['id']}_frame" in names
        if o["kind"] == "window":
            sl = m.object_faces(f"opening{o['id']}_glass")
            assert not m.face_solid[sl].any() and (m.face_semantic[sl] == semantic_id("window")).all()
        if o["kind"] == "door" and o["leaf"]:
            assert m.face_solid[m.object_faces(f"opening{o['id']}_leaf")].all()


def test_non_solid_faces_are_glass_or_emitters(built):
    spec, m = built
    fams = np.array([mm["family"] for mm in spec.to_dict()["materials"]])
    non = ~m.face_solid
    assert non.any()
    from lenscope.generator.furniture import REGISTRY

    emitter_faces = 0
    for ob in spec.to_dict()["objects"]:
        parts = REGISTRY[ob["category"]].build(ob["params"])
        emitter_faces += sum(len(p.mesh.faces) for p in parts if p.emitter or not p.solid)
    glass_faces = int(np.isin(fams[m.face_material], ["glass", "emission"]).sum())
    assert non.sum() <= glass_faces + emitter_faces
    assert set(fams[m.face_material[non]]) <= set(fams)  # every non-solid face has a real material


def test_room_shell_areas(built):
    """Floor = the room's polygon grown by half a wall; walls = per polygon edge (extended by half a
    wall past convex corners only) x height, minus the openings."""
    spec, m = built
    t = spec.building.wall_thickness
    openings = spec.to_dict()["openings"]
    for r in spec.rooms:
        fl = m.faces[m.object_faces(f"room{r.id}_floor")]
        assert triangle_area(m.vertices, fl) == pytest.approx(expected_floor_area(r, t))
        if r.is_rectangle:
            x0, y0, x1, y1 = r.rect
            assert triangle_area(m.vertices, fl) == pytest.approx((x1 - x0 + t) * (y1 - y0 + t))
        walls = m.faces[m.object_faces(f"room{r.id}_walls")]
        assert triangle_area(m.vertices, walls) == pytest.approx(expected_wall_area(r, t, openings), rel=1e-9)


def test_wall_face_holes_and_orientation():
    v, f = wall_face("y", 0.0, 1, 0.0, 4.0, 0.0, 2.5, [(1.0, 2.0, 0.0, 2.1), (2.5, 3.5, 0.9, 2.0)])
    assert triangle_area(v, f) == pytest.approx(4.0 * 2.5 - 2.1 - 1.1)
    n = np.cross(v[f][:, 1] - v[f][:, 0], v[f][:, 2] - v[f][:, 0])
    assert (n[:, 1] > 0).all()  # inward +1 on a y wall faces +y
    v, f = wall_face("x", 3.0, -1, 0.0, 2.0, 0.0, 2.4, [])
    n = np.cross(v[f][:, 1] - v[f][:, 0], v[f][:, 2] - v[f][:, 0])
    assert (n[:, 0] < 0).all()


@pytest.mark.parametrize("open_deg,hinge,swing", [(0.0, "start", 1), (90.0, "start", 1), (90.0, "end", -1),
                                                   (45.0, "end", 1)])
def test_door_leaf_swings_into_its_side(open_deg, hinge, swing):
    o = {"axis": "y", "coord": 2.0, "from": 1.0, "to": 1.9, "top": 2.1,
         "leaf": {"open_deg": open_deg, "hinge": hinge, "swing": swing}}
    t = 0.15
    v, f = door_leaf_mesh(o, t)
    across = v[:, 1] - 2.0
    if open_deg == 0.0:
        assert np.all(np.abs(across) <= t / 2 + 1e-9)  # closed: inside the wall thickness
    else:
        reach = 0.89 * np.sin(np.radians(open_deg))
        assert np.max(swing * across) == pytest.approx(t / 2 + reach, abs=0.05)
        assert np.min(swing * across) >= t / 2 - 0.04 - 1e-9
    n = np.cross(v[f][:, 1] - v[f][:, 0], v[f][:, 2] - v[f][:, 0])
    out = v[f].mean(axis=1) - v.mean(axis=0)
    assert (np.einsum("ij,ij->i", n, out) > 0).all()  # outward winding


def test_box_uv_in_metres():
    v = np.array([[0, 0, 0], [2.0, 0, 0], [2.0, 3.0, 0], [0, 3.0, 0]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    uv = box_uv(v, f)
    assert uv.shape == (2, 3, 2)
    assert np.ptp(uv[..., 0]) == pytest.approx(2.0) and np.ptp(uv[..., 1]) == pytest.approx(3.0)


def test_furniture_follows_position_and_yaw(built):
    spec, m = built
    from lenscope.generator.furniture import REGISTRY
    from lenscope.generator.meshes import furniture_size

    for ob in spec.to_dict()["objects"][:20]:
        sl = m.object_faces(f"obj{ob['id']}_{ob['category']}")
        v = m.vertices[np.unique(m.faces[sl])]
        sx, sy, sz = furniture_size(REGISTRY, ob["category"], ob["params"])
        th = np.radians(ob["yaw_deg"])
        R = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])  # world -> local
        local = (v[:, :2] - np.asarray(ob["position"][:2])) @ R.T
        assert np.all(np.abs(local[:, 0]) <= sx / 2 + 1e-6) and np.all(np.abs(local[:, 1]) <= sy / 2 + 1e-6)
        assert v[:, 2].min() == pytest.approx(ob["position"][2], abs=1e-6)


def test_save_load_bytes_and_plain_numpy(built, tmp_path):
    _spec, m = built
    p = tmp_path / "mesh.npz"
    m.save(p)
    again = SceneMesh.load(p)
    for name in ("vertices", "faces", "uv", "face_object", "face_material", "face_semantic", "face_solid"):
        assert np.array_equal(getattr(again, name), getattr(m, name))
        assert getattr(again, name).dtype == getattr(m, name).dtype
    assert again.objects == m.objects
    assert again.to_bytes() == p.read_bytes() == m.to_bytes()
    with np.load(p) as z:  # what covisibility reads, without the generator
        assert z["vertices"].shape == m.vertices.shape and z["face_solid"].dtype == bool
    p.write_bytes(p.read_bytes()[:100])
    with pytest.raises(IntegrityError):
        SceneMesh.load(p)


def test_build_from_reloaded_spec_is_identical(built, tmp_path):
    spec, m = built
    from lenscope.generator.spec import SceneSpec

    spec.save(tmp_path / "scene.json")
    again = build_meshes(SceneSpec.load(tmp_path / "scene.json"))
    assert again.to_bytes() == m.to_bytes()
