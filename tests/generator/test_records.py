"""Typed generator records: to_dict/from_dict round trips, the spec's JSON records, field checks."""

import json

import pytest

from lenscope.errors import UserError
from lenscope.generator import polygons as pg
from lenscope.generator.config import SceneConfig
from lenscope.generator.layout import opening_side, plan_floor, room_walls
from lenscope.generator.records import Building, FloorPlan, Leaf, Light, Material, Opening, Room, SceneObject, Wall
from lenscope.generator.seeding import stage_rng
from lenscope.generator.spec import SceneSpec, generate_spec


@pytest.fixture(scope="module")
def spec():
    return generate_spec(3, SceneConfig(density="sparse"))


def test_round_trip_of_every_spec_record(spec):
    data = json.loads(spec.to_json())
    assert FloorPlan.from_dict(data).to_dict() == {k: data[k] for k in ("building", "rooms", "openings")}
    for r in data["rooms"]:
        assert Room.from_dict(r).to_dict() == r
    for o in data["openings"]:
        assert Opening.from_dict(o).to_dict() == o
    for ob in data["objects"]:
        assert SceneObject.from_dict(ob).to_dict() == ob
    assert Building.from_dict(data["building"]).to_dict() == data["building"]
    for m in data["materials"]:
        assert Material.from_dict(m).to_dict() == m
    for li in data["lights"]:
        assert Light.from_dict(li).to_dict() == li
    assert SceneSpec.from_dict(data).to_dict() == data


def test_spec_holds_records(spec):
    assert isinstance(spec.building, Building) and all(isinstance(r, Room) for r in spec.rooms)
    assert all(isinstance(o, Opening) for o in spec.openings) and all(isinstance(ob, SceneObject) for ob in spec.objects)
    assert all(isinstance(m, Material) for m in spec.materials) and all(isinstance(li, Light) for li in spec.lights)
    assert spec.plan() == FloorPlan(spec.building, spec.rooms, spec.openings)


def test_key_order_is_the_builders(spec):
    room, opening, ob = spec.rooms[0], spec.openings[0], spec.objects[0]
    assert list(room.to_dict()) == ["id", "type", "rect", "polygon", "floor_z", "height", "materials"]
    assert list(opening.to_dict()) == ["kind", "rooms", "axis", "coord", "from", "to", "sill", "top", "leaf", "id",
                                       "materials"]
    assert list(ob.to_dict())[:8] == ["id", "category", "room", "position", "yaw_deg", "params", "materials",
                                      "parent"]


def test_catalog_object_fields():
    d = {"id": 0, "category": "chair", "room": 0, "position": [1.0, 2.0, 0.0], "yaw_deg": 90.0,
         "params": {"asset": "x", "scale": 1.0, "size": [0.5, 0.5, 0.9]}, "materials": {"g000": 0}, "parent": None,
         "asset": "x", "asset_sha256": "0" * 64, "scale": [1.0, 1.0, 1.0]}
    ob = SceneObject.from_dict(d)
    assert ob.is_catalog and ob.scale == (1.0, 1.0, 1.0) and ob.to_dict() == d
    plain = SceneObject(id=1, category="bed", room=0, position=(0, 0, 0), yaw_deg=0.0, params={})
    assert not plain.is_catalog and "asset" not in plain.to_dict()


def test_plan_floor_gives_records():
    plan = plan_floor(stage_rng(5, "floorplan"), SceneConfig())
    assert isinstance(plan, FloorPlan) and isinstance(plan.building, Building)
    assert all(isinstance(r, Room) for r in plan.rooms) and all(isinstance(o, Opening) for o in plan.openings)
    assert [o.id for o in plan.openings] == list(range(len(plan.openings)))
    assert FloorPlan.from_dict(plan.to_dict()) == plan


def test_walls_and_sides():
    room = Room(id=0, type="office", rect=(0.0, 0.0, 4.0, 3.0), floor_z=0.0, height=2.6)
    walls = room_walls(room)
    assert walls == room.walls() and all(isinstance(w, Wall) for w in walls)
    assert [w.to_tuple() for w in walls] == [("y", 0.0, 0.0, 4.0, 1), ("x", 4.0, 0.0, 3.0, -1),
                                             ("y", 3.0, 0.0, 4.0, -1), ("x", 0.0, 0.0, 3.0, 1)]
    door = Opening(kind="door", rooms=(0, 1), axis="x", coord=4.05, lo=1.0, hi=1.9, sill=0.0, top=2.1,
                   leaf=Leaf(open_deg=90.0, hinge="start", swing=1), id=0)
    assert door.side_of(room) == -1 and opening_side(door, room) == -1
    assert Opening.from_dict(door.to_dict()) == door
    assert door.width == pytest.approx(0.9) and room.area == 12.0


@pytest.mark.parametrize("make", [
    lambda: Wall("z", 0.0, 0.0, 1.0, 1),
    lambda: Wall("x", 0.0, 0.0, 1.0, 0),
    lambda: Leaf(open_deg=10.0, hinge="middle", swing=1),
    lambda: Leaf(open_deg=10.0, hinge="start", swing=2),
    lambda: Opening(kind="hatch", rooms=(0, 1), axis="x", coord=0.0, lo=0.0, hi=1.0, sill=0.0, top=2.0),
    lambda: Opening(kind="door", rooms=(0,), axis="x", coord=0.0, lo=0.0, hi=1.0, sill=0.0, top=2.0),
    lambda: Room(id=0, type="office", rect=(0.0, 0.0, 1.0), floor_z=0.0, height=2.5),
    lambda: Room(id=0, type="office", rect=(0.0, 0.0, 1.0, 1.0), floor_z=0.0, height=0.0),
    lambda: SceneObject(id=0, category="bed", room=0, position=(0.0, 0.0), yaw_deg=0.0, params={}),
    lambda: Building(footprint=(0.0, 0.0, 1.0, 1.0), wall_thickness=0.0, skirting_height=0.0, skirting_depth=0.0),
])
def test_field_validation(make):
    with pytest.raises(ValueError):
        make()


def test_frozen_records_are_frozen():
    w = Wall("x", 0.0, 0.0, 1.0, 1)
    with pytest.raises(AttributeError):
        w.coord = 2.0  # type: ignore[misc]


def test_from_json_reads_records_back(spec):
    data = json.loads(spec.to_json())
    data["openings"][0]["leaf"] = {"open_deg": 10.0, "hinge": "sideways", "swing": 1}
    with pytest.raises(UserError, match="leaf.hinge"):
        SceneSpec.from_json(json.dumps(data))
    again = SceneSpec.from_json(spec.to_json())
    assert again.to_json() == spec.to_json() and again.plan() == spec.plan()


L_ROOM = ((0.0, 0.0), (4.0, 0.0), (4.0, 2.0), (2.0, 2.0), (2.0, 3.0), (0.0, 3.0))


def test_polygon_room_round_trip_ccw_and_walls():
    room = Room(id=0, type="living_room", rect=(0.0, 0.0, 4.0, 3.0), floor_z=0.0, height=2.6, polygon=L_ROOM)
    d = room.to_dict()
    assert d["polygon"] == [list(p) for p in L_ROOM]
    assert json.loads(json.dumps(d)) == d and Room.from_dict(d) == room
    assert pg.is_ccw(room.polygon) and not room.is_rectangle and room.area == pytest.approx(10.0)
    walls = room.walls()
    assert len(walls) == 6  # one wall per polygon edge
    assert [w.to_tuple() for w in walls] == [("y", 0.0, 0.0, 4.0, 1), ("x", 4.0, 0.0, 2.0, -1),
                                             ("y", 2.0, 2.0, 4.0, -1), ("x", 2.0, 2.0, 3.0, -1),
                                             ("y", 3.0, 0.0, 2.0, -1), ("x", 0.0, 0.0, 3.0, 1)]
    # the reflex corner (2, 2) ends the two faces that meet there; every other end is convex
    assert (walls[2].convex_lo, walls[2].convex_hi) == (False, True)
    assert (walls[3].convex_lo, walls[3].convex_hi) == (False, True)
    assert all(w.convex_lo and w.convex_hi for k, w in enumerate(walls) if k not in (2, 3))
    # a door in the inner wall of the notch: the room lies below / left of it, not where its box centre says
    door = Opening(kind="door", rooms=(0, 1), axis="x", coord=2.05, lo=2.2, hi=2.9, sill=0.0, top=2.0)
    assert door.side_of(room) == -1
    door_y = Opening(kind="door", rooms=(0, 1), axis="y", coord=2.05, lo=2.5, hi=3.4, sill=0.0, top=2.0)
    assert door_y.side_of(room) == -1


def test_old_records_without_polygon_read_as_rectangles():
    d = {"id": 0, "type": "office", "rect": [0.0, 0.0, 4.0, 3.0], "floor_z": 0.0, "height": 2.6}
    room = Room.from_dict(d)
    assert room.polygon == ((0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (0.0, 3.0)) and room.is_rectangle


def test_polygon_helpers():
    assert pg.canonical(list(reversed(L_ROOM))) == list(L_ROOM)
    assert pg.canonical([(0, 0), (2, 0), (4, 0), (4, 3), (0, 3)]) == [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (0.0, 3.0)]
    tri = pg.triangulate(L_ROOM)
    assert len(tri) == 4
    area = sum(pg.signed_area([L_ROOM[i] for i in t]) for t in tri)
    assert area == pytest.approx(10.0) and all(pg.signed_area([L_ROOM[i] for i in t]) > 0 for t in tri)
    u = [(0, 0), (5, 0), (5, 4), (4, 4), (4, 1), (1, 1), (1, 4), (0, 4)]
    assert sum(pg.signed_area([u[i] for i in t]) for t in pg.triangulate(u)) == pytest.approx(pg.signed_area(u))
    assert pg.is_simple(u) and not pg.is_simple([(0, 0), (2, 2), (2, 0), (0, 2)])
    assert pg.contains(L_ROOM, 1.0, 2.5) and not pg.contains(L_ROOM, 3.0, 2.5)
