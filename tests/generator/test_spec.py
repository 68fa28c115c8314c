"""SceneSpec and SceneConfig: determinism per seed, stage independence, validation, bad input."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from lenscope.errors import UserError
from lenscope.generator.config import SceneConfig
from lenscope.generator.seeding import STAGES, stage_rng
from lenscope.generator.spec import SCHEMA, SceneSpec, generate_spec


@pytest.mark.slow
def test_same_seed_same_bytes_different_seed_different_scene():
    a = generate_spec(21).to_json()
    b = generate_spec(21).to_json()
    c = generate_spec(22).to_json()
    assert a == b
    assert a != c
    d = json.loads(a)
    assert d["schema"] == SCHEMA and d["seed"] == 21 and d["density"] == "dense"


def test_json_roundtrip_and_canonical_floats(tmp_path):
    spec = generate_spec(4)
    path = tmp_path / "scene.json"
    spec.save(path)
    again = SceneSpec.load(path)
    assert again.to_json() == spec.to_json() == path.read_text()
    assert again == spec  # in-memory spec already equals its JSON form

    def floats(x):
        if isinstance(x, float):
            yield x
        elif isinstance(x, dict):
            for v in x.values():
                yield from floats(v)
        elif isinstance(x, list):
            for v in x:
                yield from floats(v)

    assert all(round(v, 6) == v for v in floats(spec.to_dict()))


def test_stages_are_independent():
    """The floor plan does not depend on the furnishing density; materials do not move furniture."""
    sparse = generate_spec(9, SceneConfig(density="sparse"))
    dense = generate_spec(9, SceneConfig(density="dense"))
    strip = lambda records: [dataclasses.replace(r, materials=None) for r in records]  # noqa: E731
    assert strip(sparse.rooms) == strip(dense.rooms)
    assert strip(sparse.openings) == strip(dense.openings)
    assert len(dense.objects) > len(sparse.objects)
    assert sparse.environment == dense.environment


def test_stage_rngs_are_distinct_and_stable():
    draws = {s: stage_rng(5, s).integers(0, 2**62, size=4).tolist() for s in STAGES}
    assert len({tuple(v) for v in draws.values()}) == len(STAGES)
    assert stage_rng(5, "floorplan").integers(0, 2**62, size=4).tolist() == draws["floorplan"]
    assert stage_rng(5, "furniture", 1).random() != stage_rng(5, "furniture", 2).random()
    with pytest.raises(ValueError, match="stage"):
        stage_rng(5, "nonsense")


@pytest.mark.parametrize("seed", [-1, "3", 2.5, True, None, 2**64])
def test_bad_seed_is_a_user_error(seed):
    with pytest.raises(UserError, match="seed"):
        generate_spec(seed)


@pytest.mark.slow
def test_numpy_integer_seed_accepted():
    assert generate_spec(np.int64(3)).to_json() == generate_spec(3).to_json()


def test_config_validation_names_the_field():
    with pytest.raises(UserError, match="room_types.*garage"):
        SceneConfig(room_types=("kitchen", "garage"))
    with pytest.raises(UserError, match="rooms"):
        SceneConfig(rooms=(3, 9))
    with pytest.raises(UserError, match="ceiling_height"):
        SceneConfig(ceiling_height=(3.0, 2.5))
    with pytest.raises(UserError, match="density"):
        SceneConfig(density="crowded")
    with pytest.raises(UserError, match="door_height"):
        SceneConfig(ceiling_height=(2.2, 2.4), door_height=(2.1, 2.2))
    with pytest.raises(UserError, match="window_probability"):
        SceneConfig(window_probability=1.5)
    with pytest.raises(UserError, match="unknown field 'colour'"):
        SceneConfig.from_dict({"colour": "red"})


def test_rooms_too_small_for_their_furniture_is_reported():
    sizes = dict(SceneConfig().room_sizes)
    sizes["bedroom"] = (1.5, 1.9, 2.2, 3.6)
    cfg = SceneConfig(room_types=("bedroom",), room_sizes=sizes)
    with pytest.raises(UserError, match="room_sizes.bedroom.*too small"):
        generate_spec(0, cfg)


def test_config_roundtrip_and_files(tmp_path):
    cfg = SceneConfig(density="sparse", rooms=(2, 3), room_types=("kitchen", "bedroom", "bathroom"))
    assert SceneConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    toml = tmp_path / "scene.toml"
    toml.write_text('density = "sparse"\nrooms = [2, 3]\nroom_types = ["kitchen", "bedroom", "bathroom"]\n'
                    '[room_sizes]\nkitchen = [2.4, 5.0, 7.0, 16.0]\n')
    loaded = SceneConfig.from_file(toml)
    assert loaded.rooms == (2, 3) and loaded.room_sizes["kitchen"] == (2.4, 5.0, 7.0, 16.0)
    spec = generate_spec(1, loaded)
    assert 2 <= len(spec.rooms) <= 3 and {r.type for r in spec.rooms} <= {"kitchen", "bedroom", "bathroom"}
    yml = tmp_path / "scene.yaml"
    yml.write_text("density: dense\nrooms: [1, 2]\n")
    assert SceneConfig.from_file(yml).rooms == (1, 2)
    bad = tmp_path / "bad.toml"
    bad.write_text("rooms = [1, \n")
    with pytest.raises(UserError, match="bad.toml"):
        SceneConfig.from_file(bad)
    with pytest.raises(UserError, match="not found"):
        SceneConfig.from_file(tmp_path / "missing.toml")


def test_validate_catches_broken_references():
    spec = generate_spec(2)
    data = spec.to_dict()
    data["objects"][0]["room"] = 99
    with pytest.raises(UserError, match=r"objects\[0\]\.room"):
        SceneSpec.from_dict(data)
    data = spec.to_dict()
    data["rooms"][0]["materials"]["floor"] = 10_000
    with pytest.raises(UserError, match=r"rooms\[0\]\.materials\.floor"):
        SceneSpec.from_dict(data)
    data = spec.to_dict()
    data["schema"] = "other/9"
    with pytest.raises(UserError, match="schema"):
        SceneSpec.from_json(json.dumps(data))
    with pytest.raises(UserError, match="not valid JSON"):
        SceneSpec.from_json("{nope")


def test_materials_reference_known_families_and_slots():
    from lenscope.generator.furniture import REGISTRY
    from lenscope.generator.materials import FAMILIES

    spec = generate_spec(6)
    for m in spec.materials:
        assert m.family in FAMILIES
    for ob in spec.objects:
        t = REGISTRY[ob.category]
        assert set(ob.materials) == set(t.slots)
        for slot, mid in ob.materials.items():
            assert spec.materials[mid].family in t.slots[slot]
    glass = {o.materials["glass"] for o in spec.openings if o.kind == "window"}
    assert all(spec.materials[g].family == "glass" for g in glass)


@pytest.mark.slow
def test_texture_library_used_with_provenance(tmp_path):
    from lenscope.generator.textures import TextureLibrary, make_test_library

    lib = TextureLibrary.open(make_test_library(tmp_path / "tex"))
    plain = generate_spec(3)
    textured = generate_spec(3, textures=lib)
    used = [m for m in textured.materials if m.texture is not None]
    assert used, "no material took a texture set"
    assert textured.provenance and all(p["licence"] for p in textured.provenance)
    assert plain.provenance == []
    # the texture draw has its own stream: procedural parameters are unchanged
    assert [m.params for m in plain.materials] == [m.params for m in textured.materials]
