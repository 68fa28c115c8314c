"""CC0 texture library: inventory verification, licence refusal, deterministic picks, provenance."""

import json

import numpy as np
import pytest

from lenscope.errors import IntegrityError, UserError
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
    assert a == b and a["set"] == "LenscopeTestWood001"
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
