"""CC0 texture library: inventory verification, licence refusal, deterministic picks, provenance."""

import json

import numpy as np
import pytest

from lenscope.errors import IntegrityError, UserError
from lenscope.generator.assets import default_library
from lenscope.generator.textures import INVENTORY, TextureLibrary, licence_ok, make_test_library


def test_make_open_pick_and_provenance(tmp_path):
    root = make_test_library(tmp_path / "lib")
    lib = TextureLibrary.open(root)
    assert set(lib.sets) == {"LenscopeTestTiles001", "LenscopeTestWood001"}
    wood = lib.sets["LenscopeTestWood001"]
    assert {"color", "roughness", "normal", "displacement"} <= set(wood.maps)
    for rel in wood.maps.values():
        assert (root / rel).is_file() and rel.startswith("LenscopeTestWood001/LenscopeTestWood001_")
    a = lib.pick("parquet", np.random.default_rng(4))
    b = lib.pick("parquet", np.random.default_rng(4))
    assert a == b and a["set"] == "LenscopeTestWood001" and a["kind"] == "photo"
    assert lib.pick("glass", np.random.default_rng(0)) is None and lib.pick("fabric", np.random.default_rng(0)) is None
    prov = lib.provenance(a)
    assert len(prov) == len(a["maps"]) and all(p["licence"] == "CC0-1.0" and len(p["sha256"]) == 64 for p in prov)
    # the generated library is byte-stable
    again = make_test_library(tmp_path / "lib2")
    assert (again / INVENTORY).read_bytes() == (root / INVENTORY).read_bytes()


def test_tampered_file_is_refused(tmp_path):
    root = make_test_library(tmp_path / "lib")
    victim = root / "LenscopeTestTiles001" / "LenscopeTestTiles001_Roughness.png"
    victim.write_bytes(victim.read_bytes() + b"x")
    with pytest.raises(IntegrityError, match="LenscopeTestTiles001_Roughness.png"):
        TextureLibrary.open(root)


def test_non_cc0_licence_is_refused_naming_the_file(tmp_path):
    root = make_test_library(tmp_path / "lib")
    inv = json.loads((root / INVENTORY).read_text())
    inv["files"][2]["licence"] = "CC-BY-4.0"
    (root / INVENTORY).write_text(json.dumps(inv))
    with pytest.raises(UserError, match=inv["files"][2]["path"].split("/")[-1]) as e:
        TextureLibrary.open(root)
    assert "CC-BY-4.0" in str(e.value) and "\n" not in str(e.value)


def test_missing_inventory_and_licence_names(tmp_path):
    with pytest.raises(UserError, match="inventory"):
        TextureLibrary.open(tmp_path)
    assert licence_ok("CC0-1.0") and licence_ok("cc0") and licence_ok("Public Domain")
    assert not licence_ok("CC-BY-SA-4.0") and not licence_ok("")


# ------------------------------------------------------------------------------------ the asset catalog
def _png(rgb, size=(16, 16)) -> bytes:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", size, tuple(int(c) for c in rgb)).save(buf, format="PNG")
    return buf.getvalue()


def _model(groups) -> bytes:
    """mesh.npz of unit quads, one per (material name, texture file, uv span)."""
    from lenscope.generator.assets.convert import npz_bytes

    arrays, mats = {}, []
    for i, (name, tex, span) in enumerate(groups):
        arrays[f"g{i:03d}_vertices"] = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]], np.float32) + [2 * i, 0, 0]
        arrays[f"g{i:03d}_faces"] = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
        arrays[f"g{i:03d}_uvs"] = np.array([[0, 0], [span, 0], [span, span], [0, span]], np.float32)
        mats.append({"name": name, "diffuse": [0.5, 0.5, 0.5], "texture": tex, "texture_mean": None, "opacity": 1.0})
    arrays["materials"] = np.array(json.dumps(mats))
    arrays["footprint"] = np.array([[0, 0], [1, 0], [1, 1]], np.float32)
    arrays["bounds"] = np.array([[0, 0, 0], [1, 1, 1]], np.float32)
    return npz_bytes(arrays)


def fake_catalog(root):
    """An asset library of three models: a CC0 chair (a repeated light wood, a repeated fabric named by
    its material, a one-off label), a CC0 cabinet (the same wood bytes, a dark wood with a texture-library
    file name but no repeat) and a CC-BY sofa (a repeated fabric that must be left out)."""
    from lenscope.atomic import sha256_bytes, write_bytes
    from lenscope.generator.assets import AssetLibrary
    from lenscope.generator.assets.ledger import write_ledger

    light, dark, cloth, label = _png((220, 180, 120)), _png((60, 35, 20)), _png((90, 90, 160)), _png((250, 250, 250))
    models = {
        "chair": ("CC0-1.0", "Ann", {"oak_wood.png": light, "tessuto.png": cloth, "label.png": label},
                  [("Frame", "oak_wood.png", 4.0), ("Seat_Cloth", "tessuto.png", 2.0), ("Sticker", "label.png", 1.0)]),
        "cabinet": ("CC0-1.0", "Bob", {"pine.png": light, "Wood_013_COLOR.png": dark},
                    [("Body_wood", "pine.png", 3.0), ("Doors", "Wood_013_COLOR.png", 1.0)]),
        "sofa": ("CC-BY-3.0", "Cy", {"fabric.png": cloth}, [("Fabric", "fabric.png", 5.0)]),
    }
    entries = []
    for mid, (licence, creator, images, groups) in models.items():
        files = {f"furniture/{mid}/{name}": data for name, data in images.items()}
        files[f"furniture/{mid}/mesh.npz"] = _model(groups)
        for rel, data in files.items():
            write_bytes(root / rel, data)
        entries.append({"id": mid, "kind": "furniture", "name": mid, "title": mid, "creator": creator,
                        "licence": licence, "source": f"https://example.org/{mid}", "category": "Living room",
                        "size_m": [1.0, 1.0, 1.0],
                        "files": [{"path": p, "sha256": sha256_bytes(b), "bytes": len(b)} for p, b in sorted(files.items())]})
    write_ledger(root, {"converter": 1, "sources": {}, "excluded": [], "failed": [], "assets": entries})
    return AssetLibrary.open(root)


@pytest.mark.timeout(60)
def test_from_assets_makes_sets_of_the_catalogs_cc0_photo_textures(tmp_path):
    lib = TextureLibrary.from_assets(fake_catalog(tmp_path / "assets"))
    # the label does not repeat, the sofa is not CC0, the chair's oak has the cabinet's pine bytes:
    # one set, owned by the first entry in id order
    assert set(lib.sets) == {"cabinet/Wood_013_COLOR", "cabinet/pine", "chair/tessuto"}
    assert lib.sets["cabinet/pine"].families == ("parquet", "wood_oak")
    assert lib.sets["cabinet/Wood_013_COLOR"].families == ("parquet", "wood_walnut")  # dark: walnut
    assert lib.sets["chair/tessuto"].families == ("fabric",)  # named by its material, Seat_Cloth
    # one repeat covers 1 m / span of the unit quads: the median of 1/4 and 1/3 m, and 1/2 m
    assert lib.sets["cabinet/pine"].scale_m == 0.29 and lib.sets["chair/tessuto"].scale_m == 0.5
    assert lib.sets["cabinet/Wood_013_COLOR"].scale_m == 1.0
    assert lib.candidates("wood_oak") == ["cabinet/pine"] and lib.candidates("plastic") == []
    a = lib.pick("fabric", np.random.default_rng(2))
    assert a == lib.pick("fabric", np.random.default_rng(2))
    assert a["root"] == "assets" and a["maps"] == {"color": "furniture/chair/tessuto.png"}
    (prov,) = lib.provenance(a)
    assert prov["asset"] == "furniture/chair/tessuto.png" and prov["ledger_id"] == "chair" and prov["creator"] == "Ann"
    assert prov["licence"] == "CC0-1.0" and prov["source"] == "https://example.org/chair" and len(prov["sha256"]) == 64


@pytest.mark.timeout(60)
def test_from_assets_checks_the_images_and_may_find_none(tmp_path):
    from lenscope.generator.textures import scene_textures

    lib = fake_catalog(tmp_path / "assets")
    (tmp_path / "assets" / "furniture" / "chair" / "tessuto.png").write_bytes(b"not the ledger's bytes")
    with pytest.raises(IntegrityError, match="tessuto.png"):
        TextureLibrary.from_assets(lib)
    (tmp_path / "assets" / "furniture" / "chair" / "tessuto.png").unlink()
    with pytest.raises(IntegrityError, match="tessuto.png"):
        TextureLibrary.from_assets(lib)
    assert scene_textures(None, None) is None
    assert set(scene_textures(make_test_library(tmp_path / "lib"), lib).sets) == {"LenscopeTestTiles001",
                                                                                  "LenscopeTestWood001"}


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_catalog_textures_in_a_generated_spec(tmp_path):
    """Texturable materials draw catalog sets on their own stream: the procedural parameters stay."""
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.spec import generate_spec

    lib = TextureLibrary.from_assets(fake_catalog(tmp_path / "assets"))
    cfg = SceneConfig(density="dense").replace(texture_probability=1.0)
    plain, textured = generate_spec(5, cfg).to_dict(), generate_spec(5, cfg, textures=lib).to_dict()
    used = [m for m in textured["materials"] if (m["texture"] or {}).get("kind") == "photo"]
    # the rest are the project's procedural finishes, on their own stream: the same with or without photos
    assert [m["texture"] for m in textured["materials"] if m["texture"] and m not in used] == \
        [m["texture"] for m in plain["materials"] if m["texture"] and m["id"] not in {u["id"] for u in used}]
    assert used and all(m["texture"]["root"] == "assets" and m["family"] in lib.sets[m["texture"]["set"]].families
                        for m in used)
    assert [(m["family"], m["params"]) for m in plain["materials"]] == \
        [(m["family"], m["params"]) for m in textured["materials"]]
    assert {p["asset"] for p in textured["provenance"]} >= {m["texture"]["maps"]["color"] for m in used}


@pytest.mark.timeout(120)
def test_from_assets_on_the_installed_library():
    assets = default_library()
    assert assets is not None, "no CC0 asset library installed: make assets (part of make setup)"
    lib = TextureLibrary.from_assets(assets)
    fams = {f for s in lib.sets.values() for f in s.families}
    assert {"wood_oak", "wood_walnut", "parquet", "fabric", "metal_brushed", "concrete"} <= fams
    for name, s in lib.sets.items():
        entry = assets.entry(name.split("/")[0])
        assert entry.licence == "CC0-1.0" and s.maps["color"] in {f.path for f in entry.files}
        assert 0.25 <= s.scale_m <= 2.0
