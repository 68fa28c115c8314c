"""Typed generator records: to_dict/from_dict round trips, the spec's JSON records, field checks."""

import json

import pytest

from lenscope.errors import UserError
from lenscope.generator.config import SceneConfig
from lenscope.generator.layout import opening_side, plan_floor, room_walls
from lenscope.generator.records import Building, FloorPlan, Leaf, Opening, Room, SceneObject, Wall, as_opening, as_room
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


def test_key_order_is_the_builders(spec):
    room, opening, ob = spec.room_records()[0], spec.opening_records()[0], spec.object_records()[0]
    assert list(room.to_dict()) == ["id", "type", "rect", "floor_z", "height", "materials"]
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
    walls = room_walls(room.to_dict())
    assert walls == room.walls() and all(isinstance(w, Wall) for w in walls)
    assert [w.to_tuple() for w in walls] == [("y", 0.0, 0.0, 4.0, 1), ("x", 4.0, 0.0, 3.0, -1),
                                             ("y", 3.0, 0.0, 4.0, -1), ("x", 0.0, 0.0, 3.0, 1)]
    door = Opening(kind="door", rooms=(0, 1), axis="x", coord=4.05, lo=1.0, hi=1.9, sill=0.0, top=2.1,
                   leaf=Leaf(open_deg=90.0, hinge="start", swing=1), id=0)
    assert door.side_of(room) == -1 and opening_side(door.to_dict(), room.to_dict()) == -1
    assert as_opening(door.to_dict()) == door and as_room(room) is room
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
