"""Room shapes and buildings: polygon rooms (their share over seeds, CCW records), walls closed for rays
from anywhere in an L or U, faces that stop at reflex corners, doors on shared edges only, the front
door, no lone-bathroom building, open plan, and impossible room configs as one-line errors (exit 2)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import trimesh
from shapely.geometry import Point, Polygon
from shell_areas import expected_floor_area, expected_wall_area, triangle_area

from lenscope.camera_models.equirectangular import Equirectangular
from lenscope.generator import polygons as pg
from lenscope.generator.config import SceneConfig
from lenscope.generator.groundtruth import exact_groundtruth
from lenscope.generator.layout import DOOR_MARGIN, plan_floor
from lenscope.generator.meshes import build_meshes, outline
from lenscope.generator.poses import pose_rooms, yaw_rotation
from lenscope.generator.records import Room
from lenscope.generator.seeding import stage_rng
from lenscope.generator.spec import SceneSpec, generate_spec

PLAN_SEEDS = range(40)


@pytest.fixture(scope="module")
def plans():
    cfg = SceneConfig()
    return {seed: plan_floor(stage_rng(seed, "floorplan"), cfg) for seed in PLAN_SEEDS}


@pytest.fixture(scope="module")
def shells():
    """Specs of seeds with non-rectangular rooms, stripped to the bare shell: no furniture and no
    windows (so every ray from inside a room must end on a solid face of the building)."""
    out = []
    angled = SceneConfig(density="sparse", angled_wall_probability=1.0)
    sloped = SceneConfig(density="sparse", sloped_ceiling_probability=1.0, structure_probability=0.0)
    for seed, cfg in ((0, SceneConfig(density="sparse")), (1, SceneConfig(density="sparse")),
                      (3, sloped), (2, angled)):
        spec = generate_spec(seed, cfg)
        data = spec.to_dict()
        assert any(len(r["polygon"]) > 4 for r in data["rooms"]), seed
        data["objects"] = []
        data["lights"] = [dict(li, id=k) for k, li in enumerate(li for li in data["lights"] if li["object"] is None)]
        data["openings"] = [o for o in data["openings"] if o["kind"] != "window"]
        for k, o in enumerate(data["openings"]):
            o["id"] = k
        out.append((seed, data, build_meshes(SceneSpec.from_dict(data))))
    return out


def _points_in(poly: list, rng: np.random.Generator, k: int, margin: float = 0.05) -> np.ndarray:
    """``k`` random points at least ``margin`` inside ``poly`` (world XY)."""
    core = Polygon(poly).buffer(-margin, join_style="mitre")
    x0, y0, x1, y1 = core.bounds
    pts = []
    while len(pts) < k:
        p = rng.uniform((x0, y0), (x1, y1))
        if core.contains(Point(p)):
            pts.append(p)
    return np.array(pts)


def test_non_rectangular_share_over_default_seeds():
    cfg = SceneConfig()
    rooms = [r for seed in range(12) for r in plan_floor(stage_rng(seed, "floorplan"), cfg).rooms]
    share = sum(not r.is_rectangle for r in rooms) / len(rooms)
    assert share >= 0.3, f"only {share:.0%} of {len(rooms)} rooms are not rectangles"
    assert any(len(r.polygon) >= 8 for r in rooms)  # T, U, step or notched rooms, not only Ls


def test_polygons_are_canonical_ccw_rectilinear_and_tile_the_footprint(plans):
    for seed, plan in plans.items():
        t = plan.building.wall_thickness
        fp = plan.building.footprint
        grown = 0.0
        for r in plan.rooms:
            assert pg.is_ccw(r.polygon) and pg.is_simple(r.polygon), (seed, r.id)
            assert pg.is_rectilinear(r.polygon, allow_diagonal=True), (seed, r.id)
            assert list(r.polygon) == pg.canonical(r.polygon)
            assert pg.bounds(r.polygon) == pytest.approx(r.rect)
            assert r.area == pytest.approx(Polygon(r.polygon).area)
            grown += Polygon(outline(r, t / 2)).area
        cut = any(not pg.is_rectilinear(r.polygon) for r in plan.rooms)  # an angled wall leaves a void behind it
        full = (fp[2] - fp[0]) * (fp[3] - fp[1])
        assert grown == pytest.approx(full, rel=1e-6) if not cut else grown < full, seed


def test_polygon_records_round_trip_through_scene_json():
    spec = generate_spec(0, SceneConfig(density="sparse"))
    again = SceneSpec.from_json(spec.to_json())
    assert again.to_json() == spec.to_json()
    polys = [r["polygon"] for r in again.to_dict()["rooms"]]
    assert any(len(p) > 4 for p in polys)
    assert [r.polygon for r in again.rooms] == [tuple(map(tuple, p)) for p in polys]


def test_spec_validation_rejects_bad_polygons():
    from lenscope.errors import UserError

    spec = generate_spec(4, SceneConfig(density="sparse"))
    for bad, msg in ((lambda p: p[::-1], "counter-clockwise"), (lambda p: [p[0], p[2], p[1], p[3]], "simple"),
                     (lambda p: [[x + 50.0, y] for x, y in p], "rect")):
        data = spec.to_dict()
        data["rooms"][0]["polygon"] = bad(data["rooms"][0]["polygon"])
        with pytest.raises(UserError, match=msg):
            SceneSpec.from_dict(data)


def test_doors_on_shared_edges_only_and_clear_of_corners(plans):
    for seed, plan in plans.items():
        t = plan.building.wall_thickness
        for o in plan.openings:
            for rid in o.rooms:
                if rid < 0:
                    continue
                room = plan.rooms[rid]
                face = [w for w in room.walls() if w.axis == o.axis and abs(w.coord - w.inward * t / 2 - o.coord) < 1e-5
                        and w.lo - 1e-6 <= o.lo and o.hi <= w.hi + 1e-6]
                assert face, f"seed {seed}: opening {o.id} is not on a wall of room {rid}"
                # never at a corner (reflex corners included): the opening keeps clear of its face's ends
                w = face[0]
                assert o.lo - w.lo >= DOOR_MARGIN - 1e-6 or o.kind == "window", (seed, o.id)
                assert w.hi - o.hi >= DOOR_MARGIN - 1e-6 or o.kind == "window", (seed, o.id)
            if o.kind != "window" and -1 not in o.rooms:
                a, b = (plan.rooms[i] for i in o.rooms)
                side = o.side_of(a)
                assert o.side_of(b) == -side  # the two rooms lie on either side of the wall


def test_every_building_has_a_front_door(plans):
    for seed, plan in plans.items():
        front = [o for o in plan.openings if o.kind == "door" and o.rooms[1] == -1]
        assert len(front) == 1, seed
        o = front[0]
        room = plan.rooms[o.rooms[0]]
        assert room.type not in ("bathroom", "wc") or len(plan.rooms) == 1
        preferred = [r for r in plan.rooms if r.type in ("lobby", "corridor", "living_room")]
        if preferred and room.type not in ("lobby", "corridor", "living_room"):
            # only when none of those has an outer wall long enough for a door
            from lenscope.generator.layout import exterior_edges

            assert all(e[3] - e[2] < o.width + 2 * DOOR_MARGIN + 0.1 for r in preferred
                       for e in exterior_edges(r, plan.building.footprint, plan.building.wall_thickness)), seed
        assert o.leaf is not None and o.leaf.open_deg == 0.0 and o.leaf.swing == o.side_of(room)


def test_no_lone_bathroom_or_corridor_building():
    weights = {**SceneConfig().room_weights, "bathroom": 50.0, "corridor": 50.0}
    cfg = SceneConfig(building="home", rooms=(1, 1), room_weights=weights)
    kinds = {plan_floor(stage_rng(seed, "floorplan"), cfg).rooms[0].type for seed in range(30)}
    assert kinds and not kinds & {"bathroom", "wc", "corridor"}, kinds
    cfg = SceneConfig(building="home", rooms=(2, 3), room_weights=weights)
    for seed in range(30):  # nor a building of bathrooms and corridors only
        types = {r.type for r in plan_floor(stage_rng(seed, "floorplan"), cfg).rooms}
        assert types - {"bathroom", "wc", "corridor"}, (seed, types)


def test_open_plan_living_room_and_kitchen(plans):
    """Where a home's living room and kitchen share a wall, they mostly share one open space: a
    full-height portal over the wall, short piers at either end."""
    seen = opened = 0
    for seed, plan in plans.items():
        types = [r.type for r in plan.rooms]
        if "living_room" not in types or "kitchen" not in types:
            continue
        li, ki = types.index("living_room"), types.index("kitchen")
        joined = [o for o in plan.openings if set(o.rooms) == {li, ki}]
        if not joined:
            continue
        seen += 1
        full = [o for o in joined if o.kind == "portal" and o.top == plan.rooms[li].height]
        opened += bool(full)
        for o in full:
            assert o.width >= 1.5
    assert seen >= 3 and opened >= 1


def test_shell_walls_closed_from_anywhere_in_polygon_rooms(shells):
    """Rays from random points all over every room (near reflex corners too) hit a solid face."""
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(400, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for seed, data, mesh in shells:
        tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        for r in data["rooms"]:
            for x, y in _points_in(r["polygon"], rng, 12):
                for z in (0.3, 1.5, r["height"] - 0.1):
                    origins = np.repeat(np.array([[x, y, z]]), len(dirs), axis=0)
                    tri = tm.ray.intersects_first(origins, dirs)
                    assert (tri >= 0).all(), f"seed {seed} room {r['id']}: {(tri < 0).sum()} rays escape at {x, y, z}"
                    assert mesh.face_solid[tri].all()


def test_wall_faces_never_poke_into_the_room(shells):
    """No wall vertex of a room lies inside its own polygon (faces end at reflex corners)."""
    for seed, data, mesh in shells:
        for r in data["rooms"]:
            faces = mesh.faces[mesh.object_faces(f"room{r['id']}_walls")]
            v = mesh.vertices[np.unique(faces)]
            core = Polygon(r["polygon"]).buffer(-1e-6, join_style="mitre")
            inside = [Point(p).within(core) for p in v[:, :2]]
            assert not any(inside), f"seed {seed} room {r['id']}"


def test_polygon_shell_areas(shells):
    """Floor = the polygon grown by half a wall; walls = per edge (extended at convex corners only)
    x height, minus the openings."""
    for seed, data, mesh in shells:
        t = data["building"]["wall_thickness"]
        for rd in data["rooms"]:
            r = Room.from_dict(rd)
            fl = mesh.faces[mesh.object_faces(f"room{r.id}_floor")]
            assert triangle_area(mesh.vertices, fl) == pytest.approx(expected_floor_area(r, t), rel=1e-9), (seed, r.id)
            walls = mesh.faces[mesh.object_faces(f"room{r.id}_walls")]
            assert triangle_area(mesh.vertices, walls) == pytest.approx(expected_wall_area(r, t, data["openings"]),
                                                                        rel=1e-9), (seed, r.id)


def test_exact_depth_valid_everywhere_in_polygon_rooms(shells):
    """Ground truth from mesh.npz follows the polygons: a panorama from inside an L or U room is
    valid at every pixel, its depth the distance to the first face along each ray."""
    seed, data, mesh = shells[0]
    cam = Equirectangular(width=64, height=32)
    rng = np.random.default_rng(3)
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    for r in data["rooms"]:
        if len(r["polygon"]) == 4:
            continue
        x, y = _points_in(r["polygon"], rng, 1, margin=0.3)[0]
        c2w = np.eye(4)
        c2w[:3, :3], c2w[:3, 3] = yaw_rotation(0.4), [x, y, 1.4]
        assert pose_rooms(SceneSpec.from_dict(data), c2w[None]) == [r["id"]]
        depth, rays, mask = exact_groundtruth(mesh, c2w, cam)
        assert mask.all() and (depth > 0).all()
        d = rays.reshape(-1, 3).astype(np.float64) @ c2w[:3, :3].T
        locs, idx, _ = tm.ray.intersects_location(np.repeat(c2w[None, :3, 3], len(d), axis=0), d,
                                                  multiple_hits=False)
        ref = np.zeros(len(d))
        ref[idx] = np.linalg.norm(locs - c2w[:3, 3], axis=1)
        np.testing.assert_allclose(depth.reshape(-1), ref, atol=2e-3)


def test_impossible_room_sizes_are_one_line_exit_2(tmp_path):
    (tmp_path / "bad.toml").write_text('rooms = [6, 6]\nroom_types = ["bathroom", "bedroom"]\nmax_attempts = 5\n'
                                       '[room_sizes]\nbathroom = [1.8, 1.9, 3.5, 3.6]\n'
                                       'bedroom = [4.0, 4.1, 16.0, 16.5]\n')
    (tmp_path / "badshape.toml").write_text("shape_probability = 1.5\n")
    for name, field in (("bad.toml", "room_sizes"), ("badshape.toml", "shape_probability")):
        out = subprocess.run([sys.executable, "-m", "lenscope", "scene", "--seed", "3", "--config", name,
                              "--steps", "spec", "--out", "out", "--quiet"], cwd=tmp_path, capture_output=True,
                             text=True, timeout=120)
        assert out.returncode == 2, out.stderr
        lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and field in lines[0] and "Traceback" not in out.stderr


@pytest.fixture(scope="module")
def offices():
    cfg = SceneConfig(building="office")
    return [plan_floor(stage_rng(seed, "floorplan"), cfg) for seed in range(15)]


def test_office_floors_have_a_corridor_spine(offices):
    for plan in offices:
        types = [r.type for r in plan.rooms]
        assert plan.building.kind == "office" and len(plan.rooms) > 6 or len(plan.rooms) >= 5
        assert types.count("corridor") == 1 and types.count("lobby") == 1 and "wc" in types
        assert {"office", "open_office", "meeting_room"} & set(types)
        corridor, lobby = types.index("corridor"), types.index("lobby")
        inner = [o for o in plan.openings if o.kind != "window" and -1 not in o.rooms]
        for i, r in enumerate(plan.rooms):
            if i in (corridor, lobby):
                continue
            # every other room's one door opens onto the corridor or the lobby
            mine = [o for o in inner if i in o.rooms]
            assert len(mine) == 1 and set(mine[0].rooms) - {i} <= {corridor, lobby}, (r.type, mine)
        front = [o for o in plan.openings if o.kind == "door" and o.rooms[1] == -1]
        assert len(front) == 1 and front[0].rooms[0] == lobby


def test_building_kinds_by_config():
    homes = {plan_floor(stage_rng(s, "floorplan"), SceneConfig(building="home")).building.kind for s in range(10)}
    assert homes == {"home"}
    mix = [plan_floor(stage_rng(s, "floorplan"), SceneConfig()).building.kind for s in range(40)]
    assert 0 < mix.count("office") < len(mix) // 2  # the default mix: mostly homes, some office floors
    narrowed = SceneConfig(rooms=(4, 4))  # narrowing the home fields asks for homes
    assert {plan_floor(stage_rng(s, "floorplan"), narrowed).building.kind for s in range(40)} == {"home"}
    spec = generate_spec(7, SceneConfig(density="sparse"))
    assert spec.building.kind in ("home", "office")
    for bad, field in (({"building": "castle"}, "building"), ({"office_share": 2.0}, "office_share"),
                       ({"office_length": [2.0, 3.0]}, "office_length")):
        from lenscope.errors import UserError

        with pytest.raises(UserError, match=field):
            SceneConfig.from_dict(bad)


def test_ceiling_heights_vary_and_openings_fit_the_lower_room(plans):
    cfg = SceneConfig()
    varied = 0
    for seed, plan in plans.items():
        heights = {r.height for r in plan.rooms}
        varied += len(heights) > 1
        for r in plan.rooms:
            assert cfg.ceiling_height[0] <= r.height <= cfg.ceiling_height[1]
        for o in plan.openings:
            low = min(plan.rooms[i].height for i in o.rooms if i >= 0)
            assert o.top <= low + 1e-9, (seed, o.id)
            if o.kind == "portal" and o.top == low:  # open plan: both rooms share one ceiling
                assert len({plan.rooms[i].height for i in o.rooms}) == 1
    assert varied >= 5


@pytest.mark.slow
def test_columns_and_beams_are_solid_boxes_clear_of_furniture():
    from shapely.geometry import MultiPoint, box

    from lenscope.generator.semantics import semantic_id

    cfg = SceneConfig(density="dense", structure_probability=1.0)
    kinds = set()
    coffered = 0
    for seed in (1, 2, 9):  # seed 9: a coffered ceiling
        spec = generate_spec(seed, cfg)
        mesh = build_meshes(spec)
        doc = spec.to_dict()
        for r in doc["rooms"]:
            poly = Polygon(r["polygon"]).buffer(1e-6, join_style="mitre")
            structures = r.get("structures", [])
            if not structures:
                continue
            coffered += len(structures) > 3
            rows = mesh.faces[mesh.object_faces(f"room{r['id']}_structure")]
            assert len(rows) == 12 * len(structures)
            sl = mesh.object_faces(f"room{r['id']}_structure")
            assert (mesh.face_semantic[sl] == semantic_id("otherstructure")).all() and mesh.face_solid[sl].all()
            for st in structures:
                kinds.add(st["kind"])
                x0, y0, z0, x1, y1, z1 = st["box"]
                foot = box(x0, y0, x1, y1)
                assert poly.contains(foot) and z1 == pytest.approx(r["floor_z"] + r["height"])
                for ob in doc["objects"]:
                    if ob["room"] != r["id"]:
                        continue
                    o = mesh.objects[mesh.object_index(next(m["name"] for m in mesh.objects
                                                            if m["name"].startswith(f"obj{ob['id']}_")))]
                    v = mesh.vertices[np.unique(mesh.faces[o["face_start"]:o["face_start"] + o["face_count"]])]
                    if v[:, 2].max() <= z0 + 1e-6:
                        continue
                    assert MultiPoint(v[:, :2]).convex_hull.intersection(foot).area < 1e-6, (seed, ob["category"])
                for li in doc["lights"]:
                    if li["room"] == r["id"] and li["object"] is None:  # never inside a column or beam
                        assert not foot.contains(Point(li["position"][:2])) or li["position"][2] < z0
    assert kinds == {"column", "beam"} and coffered >= 1


def test_angled_walls_are_45_degree_cuts_without_openings(shells):
    seed, data, mesh = shells[-1]
    angled = 0
    for r in data["rooms"]:
        for a, b in pg.edges(r["polygon"]):
            dx, dy = b[0] - a[0], b[1] - a[1]
            if abs(dx) > 1e-9 and abs(dy) > 1e-9:
                angled += 1
                assert abs(abs(dx) - abs(dy)) < 1e-5 and 0.6 - 1e-6 <= abs(dx) <= 1.2 + 1e-6
        assert sum(1 for a, b in pg.edges(r["polygon"]) if abs(a[0] - b[0]) > 1e-9 and abs(a[1] - b[1]) > 1e-9) <= 1
    assert angled >= 1
    # openings lie on axis-aligned walls only (the angled wall has none): every one is on a Wall record
    t = data["building"]["wall_thickness"]
    for o in data["openings"]:
        for rid in o["rooms"]:
            if rid >= 0:
                assert any(w.axis == o["axis"] and abs(w.coord - w.inward * t / 2 - o["coord"]) < 1e-5
                           and w.lo - 1e-6 <= o["from"] < o["to"] <= w.hi + 1e-6
                           for w in Room.from_dict(data["rooms"][rid]).walls())


def test_sloped_ceilings_rise_towards_one_wall(shells):
    seed, data, mesh = shells[2]
    sloped = [Room.from_dict(r) for r in data["rooms"] if r.get("slope")]
    assert sloped
    for r in sloped:
        assert r.is_rectangle and 0.3 <= r.slope["rise"] <= 1.0
        v = mesh.vertices[np.unique(mesh.faces[mesh.object_faces(f"room{r.id}_ceiling")])]
        expected = np.array([r.ceiling_z(x, y) for x, y in v[:, :2]])
        np.testing.assert_allclose(v[:, 2], expected, atol=1e-9)  # on the tilted plane
        assert v[:, 2].max() > r.floor_z + r.height + 0.3
        for o in data["openings"]:  # openings fit under the lowest point
            if r.id in o["rooms"]:
                assert o["top"] <= r.height
    for li in data["lights"]:
        r = Room.from_dict(data["rooms"][li["room"]])
        if li["object"] is None and r.slope:
            assert li["position"][2] == pytest.approx(r.ceiling_z(*li["position"][:2]) - 0.01)
