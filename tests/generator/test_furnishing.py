"""Fitted rooms and lived-in clutter on real specs and meshes: kitchens, open offices, lobbies, WCs,
bathrooms; clutter on its supports without interpenetration, on its own stream; the density switch."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lenscope.errors import UserError
from lenscope.generator.clutter import SOFT_HOSTS, top_under
from lenscope.generator.config import DEFAULT_DENSITIES, SceneConfig
from lenscope.generator.footprints import footprint_polygon
from lenscope.generator.furniture import REGISTRY
from lenscope.generator.furniture.clutter import CLUTTER
from lenscope.generator.meshes import build_meshes, furniture_size
from lenscope.generator.semantics import semantic_id
from lenscope.generator.spec import generate_spec


def _room_objects(spec, room_id: int) -> list[dict]:
    return [o.to_dict() for o in spec.objects if o.room == room_id]


@pytest.fixture(scope="module")
def kitchens():
    out = []
    for density in ("dense", "sparse"):
        cfg = SceneConfig(density=density, assets="none", room_types=("kitchen",), rooms=(1, 1))
        for seed in range(4):
            out.append(generate_spec(seed, cfg))
    return out


def test_every_kitchen_is_fitted(kitchens):
    n = 0
    for spec in kitchens:
        doc = spec.to_dict()
        for r in doc["rooms"]:
            if r["type"] != "kitchen":
                continue
            n += 1
            obs = _room_objects(spec, r["id"])
            counters = [o for o in obs if o["category"] == "kitchen_counter"]
            assert any(o["params"]["sink"] and o["params"]["hob"] for o in counters), (spec.seed, r["id"])
            assert any(o["category"] == "kitchen_wall_cabinet" for o in obs), (spec.seed, r["id"])
            for sb in (o for o in obs if o["category"] == "splashback"):
                parent = doc["objects"][sb["parent"]]
                assert parent["category"] == "kitchen_counter"
                assert sb["position"][2] == pytest.approx(parent["position"][2] + parent["params"]["height"], abs=1e-5)
    assert n == len(kitchens)


def test_kitchen_parts_carry_their_own_classes(kitchens):
    spec = next(s for s in kitchens if any(r.type == "kitchen" for r in s.rooms))
    mesh = build_meshes(spec)
    row = next(i for i, o in enumerate(mesh.objects) if o["category"] == "kitchen_counter")
    o = mesh.objects[row]
    sem = set(mesh.face_semantic[o["face_start"]:o["face_start"] + o["face_count"]].tolist())
    assert {semantic_id("sink"), semantic_id("appliance"), semantic_id("counter"), semantic_id("cabinet")} <= sem


def test_open_office_has_desk_rows_with_chairs_and_monitors():
    cfg = SceneConfig(assets="none", room_types=("open_office",), rooms=(1, 1))
    for seed in range(3):
        spec = generate_spec(seed, cfg)
        doc = spec.to_dict()
        room = doc["rooms"][0]
        x0, y0, x1, y1 = room["rect"]
        assert min(x1 - x0, y1 - y0) >= 4.5
        desks = [o for o in doc["objects"] if o["category"] == "desk"]
        chairs = [o for o in doc["objects"] if o["category"] == "chair"]
        assert len(desks) >= 4, seed
        assert len(chairs) >= len(desks) // 2
        assert all(d["params"]["monitors"] >= 1 for d in desks)
        yaws = {round(d["yaw_deg"]) % 360 for d in desks}
        assert len(yaws) >= 2  # back to back: two facing directions


@pytest.mark.slow
def test_lobby_wc_and_bathroom_pieces():
    cfg = SceneConfig(assets="none", room_types=("lobby", "wc", "bathroom", "corridor"), rooms=(3, 4))
    seen = set()
    for seed in range(4):
        spec = generate_spec(seed, cfg)
        doc = spec.to_dict()
        for r in doc["rooms"]:
            cats = {o["category"] for o in _room_objects(spec, r["id"])}
            if r["type"] == "lobby":
                assert "reception_desk" in cats, seed
            if r["type"] == "wc":
                assert {"toilet", "sink"} <= cats, seed
            if r["type"] == "bathroom":
                assert {"toilet", "sink"} <= cats and ({"bathtub", "shower"} & cats), seed
            seen.add(r["type"])
    assert {"lobby", "wc"} <= seen


@pytest.fixture(scope="module")
def dense_specs():
    return [generate_spec(seed, SceneConfig(density="dense", assets="none", rooms=(3, 4))) for seed in range(2)]


def _box(o):
    size = furniture_size(REGISTRY, o["category"], o["params"])
    return footprint_polygon(o["position"][:2], size[:2], o["yaw_deg"]), o["position"][2], o["position"][2] + size[2]


def test_clutter_never_interpenetrates(dense_specs):
    n = 0
    for spec in dense_specs:
        doc = spec.to_dict()
        obs = doc["objects"]
        boxes = [_box(o) for o in obs]
        for i, a in enumerate(obs):
            if a["category"] not in CLUTTER:
                continue
            n += 1
            pa, za0, za1 = boxes[i]
            for j, b in enumerate(obs):
                if j == i or b["room"] != a["room"] or a["parent"] == b["id"] or b["parent"] == a["id"]:
                    continue
                pb, zb0, zb1 = boxes[j]
                if min(za1, zb1) - max(za0, zb0) <= 1e-6:
                    continue
                assert pa.intersection(pb).area < 1e-9, (spec.seed, a["category"], a["id"], b["category"], b["id"])
    assert n >= 40


def test_clutter_sits_on_its_parents_support(dense_specs):
    n = 0
    for spec in dense_specs:
        doc = spec.to_dict()
        for o in doc["objects"]:
            if o["category"] not in CLUTTER or o["parent"] is None:
                if o["category"] in CLUTTER:
                    room = doc["rooms"][o["room"]]
                    assert o["position"][2] == pytest.approx(room["floor_z"], abs=1e-6)
                continue
            host = doc["objects"][o["parent"]]
            rel = o["position"][2] - host["position"][2]
            if host["category"] in SOFT_HOSTS:
                # resting on the host's built parts right under its footprint (local frame of the host)
                th = np.radians(host["yaw_deg"])
                c, s = np.cos(th), np.sin(th)
                poly, _z0, _z1 = _box(o)
                pts = np.asarray(poly.exterior.coords) - np.asarray(host["position"][:2])
                local = pts @ np.array([[c, -s], [s, c]])
                rect = (*local.min(axis=0), *local.max(axis=0))
                assert rel == pytest.approx(top_under(REGISTRY, host["category"], host["params"], rect), abs=1e-5)
            else:
                zs = [sf.z for sf in REGISTRY[host["category"]].surfaces(host["params"])]
                assert any(abs(rel - z) < 1e-5 for z in zs), (spec.seed, o["category"], host["category"], rel, zs)
            n += 1
    assert n >= 40


@pytest.mark.slow
def test_clutter_has_its_own_stream():
    """Without clutter the furniture of every room is the same, piece for piece."""
    base = SceneConfig(density="dense", assets="none")
    dens = dict(base.densities)
    dens["dense"] = dataclasses.replace(dens["dense"], clutter=(0, 0))
    bare = base.replace(densities=dens)
    for seed in (1,):
        a = generate_spec(seed, base)
        b = generate_spec(seed, bare)
        for r in a.rooms:  # clutter comes last in each room: the furniture before it is unchanged
            full = [(o["category"], o["position"], o["params"]) for o in _room_objects(a, r.id)]
            plain = [(o["category"], o["position"], o["params"]) for o in _room_objects(b, r.id)]
            assert full[:len(plain)] == plain
            assert all(c in CLUTTER or REGISTRY[c].placement == "on_surface" for c, _p, _q in full[len(plain):])
        assert len(a.objects) > len(b.objects) + 20


def test_sparse_has_far_fewer_objects_than_dense(dense_specs):
    sparse = [len(generate_spec(seed, SceneConfig(density="sparse", assets="none", rooms=(3, 4))).objects) for seed in range(2)]
    dense = [len(s.objects) for s in dense_specs]
    assert np.mean(dense) > 4 * np.mean(sparse)
    assert DEFAULT_DENSITIES["sparse"].clutter[1] <= 2 < DEFAULT_DENSITIES["dense"].clutter[0]


def test_bad_clutter_density_is_a_user_error():
    with pytest.raises(UserError, match="densities.dense.clutter"):
        SceneConfig.from_dict({"densities": {"dense": {"clutter": [9, 3]}}})
    with pytest.raises(UserError, match="densities.sparse.window_dressing"):
        SceneConfig.from_dict({"densities": {"sparse": {"window_dressing": 2}}})
    cfg = SceneConfig.from_dict({"densities": {"dense": {"clutter": [2, 4]}}})
    assert cfg.furnishing.clutter == (2, 4)
    assert SceneConfig.from_dict(cfg.to_dict()) == cfg


@pytest.mark.slow
def test_corridors_are_lined_between_their_doors():
    """A corridor's walking path runs down its middle, so storage lines its walls between the doors:
    lockers, cabinets and benches on office floors, shoe cabinets, benches and wardrobes in homes."""
    from lenscope.generator.fitted import OFFICE_WALL_FILL, WALL_FILL

    for building, seeds in (("office", (0, 1)), ("home", (2, 3))):
        fill = set(OFFICE_WALL_FILL["corridor"] if building == "office" else WALL_FILL["corridor"])
        for seed in seeds:
            spec = generate_spec(seed, SceneConfig(density="dense", assets="none", building=building))
            doc = spec.to_dict()
            corridors = [r for r in doc["rooms"] if r["type"] == "corridor"]
            assert corridors, (building, seed)
            for r in corridors:
                doors = [o for o in doc["openings"] if o["kind"] == "door" and r["id"] in o["rooms"]]
                cats = [o["category"] for o in _room_objects(spec, r["id"]) if o.get("parent") is None]
                lining = [c for c in cats if c in fill and REGISTRY[c].placement == "wall"]
                assert len(doors) >= 2 and len(lining) >= 2, (building, seed, len(doors), cats)
                if building == "office":
                    assert cats.count("shoe_cabinet") == 0, (seed, cats)  # an office's essentials are its own
