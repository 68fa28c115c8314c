"""Furniture library: every category, many seeds, real trimesh meshes."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from lenscope.errors import UserError
from lenscope.generator.furniture import PLACEMENTS, REGISTRY, ROOM_TYPES, Part, Surface, for_room, get
from lenscope.generator.vocabulary import MATERIAL_FAMILIES

SEEDS = range(10)
NAMES = list(REGISTRY)
# hard size limits on top of each category's own budget
GLOBAL_TRIANGLE_LIMIT = {"chair": 2000, "plant": 5000}


def _samples(name):
    t = REGISTRY[name]
    out = []
    for s in SEEDS:
        room = t.rooms[s % len(t.rooms)]
        out.append((room, t.sample_params(np.random.default_rng(1000 + s), room_type=room)))
    return out


def _floats(obj):
    if isinstance(obj, float):
        yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _floats(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _floats(v)


def _union(parts: list[Part]) -> trimesh.Trimesh:
    return trimesh.util.concatenate([p.mesh for p in parts])


def test_registry_shape():
    assert len(REGISTRY) >= 22
    assert NAMES == sorted(NAMES)
    for name, t in REGISTRY.items():
        assert t.name == name
        assert t.placement in PLACEMENTS
        assert t.rooms and set(t.rooms) <= set(ROOM_TYPES), name
        assert isinstance(t.semantic, str) and t.semantic
        for slot, fams in t.slots.items():
            assert fams and set(fams) <= set(MATERIAL_FAMILIES), (name, slot, fams)
    for room in ROOM_TYPES:
        assert len(for_room(room)) >= 3, room
    assert get("sofa") is REGISTRY["sofa"]


def test_names_match_the_semantic_classes_and_material_families():
    from lenscope.generator.materials import FAMILIES as MATERIAL_FAMILIES
    from lenscope.generator.semantics import CLASSES, semantic_id

    for name, t in REGISTRY.items():
        assert t.semantic in CLASSES, (name, t.semantic)  # canonical names, not aliases
        assert semantic_id(t.semantic) > 0
        for fams in t.slots.values():
            assert set(fams) <= set(MATERIAL_FAMILIES), (name, fams)


def test_unknown_category_raises_user_error():
    with pytest.raises(UserError, match="unknown_thing"):
        get("unknown_thing")


def test_bad_params_raise_value_error():
    with pytest.raises(ValueError, match="room_type"):
        get("sofa").sample_params(np.random.default_rng(0), room_type="ballroom")
    p = get("sofa").sample_params(np.random.default_rng(0), room_type="living_room")
    del p["seat_height"]
    with pytest.raises(ValueError, match="seat_height"):
        get("sofa").build(p)


@pytest.mark.parametrize("name", NAMES)
def test_category_invariants(name):
    t = REGISTRY[name]
    extents, counts = set(), set()
    for room, p in _samples(name):
        # params: JSON-safe, floats rounded to 4 decimals, reproducible from the same generator state
        assert json.loads(json.dumps(p)) == p
        assert all(round(x, 4) == x for x in _floats(p)), (name, p)
        assert t.sample_params(np.random.default_rng(1000 + list(SEEDS)[0]), room_type=t.rooms[0]) == \
            t.sample_params(np.random.default_rng(1000 + list(SEEDS)[0]), room_type=t.rooms[0])
        a, b = t.build(p), t.build(json.loads(json.dumps(p)))
        assert [q.name for q in a] == [q.name for q in b]
        for qa, qb in zip(a, b):
            assert qa.mesh.vertices.tobytes() == qb.mesh.vertices.tobytes()
            assert qa.mesh.faces.tobytes() == qb.mesh.faces.tobytes()
        names = [q.name for q in a]
        assert len(set(names)) == len(names), names
        for q in a:
            assert q.slot in t.slots, (name, q.slot)
            v = q.mesh.vertices
            assert len(q.mesh.faces) > 0 and np.isfinite(v).all(), (name, q.name)
            assert q.mesh.is_winding_consistent and q.mesh.volume > 0, (name, q.name)
            if q.emitter:
                assert not q.solid
        # footprint: exactly the bounds of the built meshes, centred in x, y, from z = 0
        v = np.vstack([q.mesh.vertices for q in a])
        lo, hi = v.min(axis=0), v.max(axis=0)
        fp = np.array(t.footprint(p))
        np.testing.assert_allclose(hi - lo, fp, atol=1e-6, err_msg=f"{name} {p}")
        np.testing.assert_allclose(lo[:2], -hi[:2], atol=1e-6)
        assert abs(lo[2]) < 1e-6
        tris = sum(len(q.mesh.faces) for q in a)
        assert tris <= t.max_triangles, (name, tris)
        assert tris <= GLOBAL_TRIANGLE_LIMIT.get(name, 4000), (name, tris)
        extents.add(tuple(np.round(fp, 4)))
        counts.add(len(v))
        _check_surfaces(t, p, a, fp)
        _check_light(t, p, a, lo, hi)
        assert t.placement_for(p) in PLACEMENTS
    # shape varies with the params
    assert len(extents) >= 5, (name, extents)


@pytest.mark.parametrize("name", NAMES)
def test_every_declared_slot_is_used(name):
    t = REGISTRY[name]
    used = set()
    for s in range(20):
        p = t.sample_params(np.random.default_rng(1000 + s), room_type=t.rooms[s % len(t.rooms)])
        used |= {q.slot for q in t.build(p)}
    assert used == set(t.slots), (name, set(t.slots) - used)


def _check_surfaces(t, p, parts, fp):
    """Each Surface lies on top of real geometry: a ray cast down from just above it hits at its z."""
    surfaces = t.surfaces(p)
    if not surfaces:
        return
    mesh = _union(parts)
    for s in surfaces:
        assert isinstance(s, Surface)
        x0, y0, x1, y1 = s.rect
        assert x0 < x1 and y0 < y1
        assert -fp[0] / 2 - 1e-9 <= x0 and x1 <= fp[0] / 2 + 1e-9
        assert -fp[1] / 2 - 1e-9 <= y0 and y1 <= fp[1] / 2 + 1e-9
        assert 0.0 < s.z <= fp[2] + 1e-9
        xs, ys = np.linspace(x0 + 1e-3, x1 - 1e-3, 3), np.linspace(y0 + 1e-3, y1 - 1e-3, 3)
        origins = np.array([[x, y, s.z + 0.01] for x in xs for y in ys])
        dirs = np.tile([0.0, 0.0, -1.0], (len(origins), 1))
        locs, idx, _ = mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
        assert len(idx) == len(origins), (t.name, s)
        np.testing.assert_allclose(locs[:, 2], s.z, atol=1e-4, err_msg=f"{t.name} surface {s}")


def _check_light(t, p, parts, lo, hi):
    light = t.light(p)
    emitters = [q for q in parts if q.emitter]
    if t.semantic != "lamp":  # every lamp emits, nothing else does
        assert light is None and not emitters
        return
    assert emitters, t.name
    assert light["kind"] in ("point", "area", "spot")
    assert light["power_w"] > 0 and 2000 <= light["temperature_k"] <= 6500
    pos = np.array(light["position"])
    assert ((pos >= lo - 1e-6) & (pos <= hi + 1e-6)).all(), (t.name, pos)
    json.dumps(light)


@pytest.mark.parametrize("name", NAMES)
def test_shape_varies_with_single_params(name):
    """Changing a style parameter changes the geometry (not only the bounding box)."""
    t = REGISTRY[name]
    fingerprints = set()
    for _, p in _samples(name):
        parts = t.build(p)
        fingerprints.add((len(parts), sum(len(q.mesh.vertices) for q in parts)))
    assert len(fingerprints) >= 2 or name in ("vase", "tv", "picture_frame", "rug", "fridge", "whiteboard"), name


REALISTIC = {  # (axis, lo, hi) of the footprint, metres
    "sofa": [(0, 1.6, 2.6)], "wardrobe": [(2, 1.8, 2.4)], "dining_table": [(2, 0.72, 0.77)],
    "bed": [(1, 2.0, 2.25), (0, 0.9, 2.1)], "desk": [(2, 0.72, 1.3)], "kitchen_counter": [(1, 0.6, 0.66)],
    "chair": [(2, 0.75, 1.25)], "toilet": [(2, 0.4, 1.25)], "fridge": [(2, 0.8, 2.0)],
}


@pytest.mark.parametrize("name", sorted(REALISTIC))
def test_realistic_dimensions(name):
    t = REGISTRY[name]
    for _, p in _samples(name):
        fp = t.footprint(p)
        for axis, lo, hi in REALISTIC[name]:
            assert lo <= fp[axis] <= hi, (name, axis, fp)
    if name == "sofa":
        for _, p in _samples(name):
            assert 0.42 <= p["seat_height"] <= 0.48


def test_book_layout_and_plants_depend_only_on_params():
    shelf, plant = get("bookshelf"), get("plant")
    p = shelf.sample_params(np.random.default_rng(3), room_type="office")
    q = dict(p, books_seed=p["books_seed"] + 1)
    va = np.vstack([m.mesh.vertices for m in shelf.build(p)])
    vb = np.vstack([m.mesh.vertices for m in shelf.build(q)])
    assert va.shape != vb.shape or not np.array_equal(va, vb)
    p = plant.sample_params(np.random.default_rng(3), room_type="living_room")
    q = dict(p, leaf_seed=p["leaf_seed"] + 1)
    la = [m for m in plant.build(p) if m.name == "leaves"][0].mesh.vertices
    lb = [m for m in plant.build(q) if m.name == "leaves"][0].mesh.vertices
    assert not np.array_equal(la, lb)


def test_curtains_fit_window():
    c = get("curtains")
    p = c.fit(c.sample_params(np.random.default_rng(0), room_type="bedroom"), width=1.83, height=2.2, mount_z=0.05)
    np.testing.assert_allclose(c.footprint(p)[0::2], (1.83, 2.2), atol=1e-6)
    v = np.vstack([m.mesh.vertices for m in c.build(p)])
    np.testing.assert_allclose(v.max(0)[0::2] - v.min(0)[0::2], (1.83, 2.2), atol=1e-6)


#: defines ``registry_hash()``: sha256 of every part of two samples of every category (run here and in subprocesses)
_HASH_CODE = """
import hashlib, numpy as np
from lenscope.generator.furniture import REGISTRY
def registry_hash():
    h = hashlib.sha256()
    for name, t in REGISTRY.items():
        for s in range(2):
            p = t.sample_params(np.random.default_rng(s), room_type=t.rooms[s % len(t.rooms)])
            for part in t.build(p):
                for data in (part.name.encode(), part.mesh.vertices.tobytes(), part.mesh.faces.tobytes()):
                    h.update(data)
    return h.hexdigest()
"""


@pytest.mark.slow
def test_bit_identical_across_processes_and_hash_seeds():
    script = _HASH_CODE + "print(registry_hash())"
    procs = [subprocess.Popen([sys.executable, "-c", script], env=dict(os.environ, PYTHONHASHSEED=seed),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for seed in ("0", "12345")]
    outs = []
    for proc in procs:
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        outs.append(out.strip())
    assert outs[0] == outs[1] and len(outs[0]) == 64
    # and equal to this process's build
    code: dict = {}
    exec(_HASH_CODE, code)
    assert code["registry_hash"]() == outs[0]


@pytest.mark.parametrize("name", ["dining_table", "meeting_table", "desk", "coffee_table"])
def test_chair_slots_face_the_table_from_outside(name):
    t = REGISTRY[name]
    n_total = 0
    for _, p in _samples(name):
        w, d, _ = t.footprint(p)
        for x, y, yaw in t.chair_slots(p):
            front = np.array([-np.sin(np.radians(yaw)), np.cos(np.radians(yaw))])
            assert abs(x) > w / 2 or abs(y) > d / 2, (name, x, y)  # outside the top
            ahead = np.array([x, y]) + front * 0.32  # one step forward is over the top
            assert abs(ahead[0]) < w / 2 and abs(ahead[1]) < d / 2, (name, x, y, yaw)
            n_total += 1
    assert n_total >= len(SEEDS)
    assert REGISTRY["sofa"].chair_slots({}) == []


def test_sofa_chaise_extends_the_seat_forward():
    t = get("sofa")
    found = 0
    for s in range(60):
        p = t.sample_params(np.random.default_rng(s), room_type="living_room")
        if p["chaise"] == "none":
            continue
        found += 1
        w, d, _ = t.footprint(p)
        assert d == p["chaise_depth"] > p["depth"]
        mesh = _union(t.build(p))
        side = 1.0 if p["chaise"] == "right" else -1.0
        # a ray down near the front edge hits the seat on the chaise side and the floor elsewhere
        origins = np.array([[side * (w / 2 - 0.3), d / 2 - 0.05, 2.0], [-side * (w / 2 - 0.3), d / 2 - 0.05, 2.0]])
        locs, idx, _ = mesh.ray.intersects_location(origins, np.tile([0.0, 0.0, -1.0], (2, 1)), multiple_hits=False)
        hit = {int(i): z for i, z in zip(idx, locs[:, 2])}
        assert abs(hit[0] - p["seat_height"]) < 0.02
        assert 1 not in hit or hit[1] < 0.2
    assert found >= 3


def test_every_connected_piece_is_wound_outwards():
    """Per connected component (not only per part): positive enclosed volume, i.e. outward normals."""
    for name, t in REGISTRY.items():
        p = t.sample_params(np.random.default_rng(7), room_type=t.rooms[0])
        for part in t.build(p):
            for piece in part.mesh.split(only_watertight=False):
                assert piece.volume > 0, (name, part.name)


@pytest.mark.parametrize("name", NAMES)
def test_part_semantics_are_known_classes(name):
    """A part's own class (a sink in a counter, a monitor on a desk) is a canonical class."""
    from lenscope.generator.semantics import CLASSES

    t = REGISTRY[name]
    for _, p in _samples(name)[:4]:
        for q in t.build(p):
            assert q.semantic is None or q.semantic in CLASSES, (name, q.name, q.semantic)


def test_room_vocabulary_is_the_configs_and_fitted_pieces_have_their_classes():
    from lenscope.generator.furniture.clutter import CLUTTER
    from lenscope.generator.furniture.fitted import FITTED_ONLY
    from lenscope.generator.vocabulary import ROOM_TYPES as VOCABULARY_ROOM_TYPES

    assert ROOM_TYPES is VOCABULARY_ROOM_TYPES
    assert {"open_office", "lobby", "wc"} <= set(ROOM_TYPES)
    assert (FITTED_ONLY | CLUTTER) <= set(REGISTRY)
    assert all(REGISTRY[c].placement == "on_surface" for c in CLUTTER)
    counter = REGISTRY["kitchen_counter"]
    p = dict(counter.sample_params(np.random.default_rng(3), room_type="kitchen"), modules=4, width=2.4, sink=True,
             hob=True, oven=True, dishwasher=True, sink_module=0, hob_module=2)
    sems = {q.semantic for q in counter.build(p)}
    assert {"sink", "appliance", "cabinet"} <= sems
    desk = REGISTRY["desk"]
    p = dict(desk.sample_params(np.random.default_rng(0), room_type="open_office"), monitors=1, width=1.4, keyboard=True)
    assert {"monitor", "otherprop"} <= {q.semantic for q in desk.build(p)}
