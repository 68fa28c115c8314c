"""Procedural finishes (pure numpy): byte-identical per seed, tileable, in range; their spec records
and the shares of textured floors and walls in generated scenes."""

import json

import numpy as np
import pytest

from lenscope.errors import UserError
from lenscope.generator.materials import ARCHITECTURE_SLOTS, sample_material
from lenscope.generator.procedural_textures import (
    FAMILY_PATTERN,
    PATTERNS,
    _noise,
    maps_of,
    render_texture,
    texture_record,
)

FINISHES = ("tiles", "brick", "parquet", "wood_panel", "wallpaper", "concrete", "carpet", "vinyl", "ceiling_panels",
            "marble")


def _record(family, seed, size=128):
    params = sample_material(family, np.random.default_rng([seed, 11]))["params"]
    return texture_record(family, params, np.random.default_rng([seed, 12]), size=size)


def _render(rec):
    return render_texture(rec["pattern"], rec["params"], rec["seed"], rec["size_px"], scale_m=rec["scale_m"])


def test_every_pattern_has_a_family_and_finishes_are_allowed_on_architecture():
    assert set(FAMILY_PATTERN.values()) == set(PATTERNS)
    for fam in ("brick", "wood_panel", "tiles", "wallpaper", "concrete"):
        assert fam in ARCHITECTURE_SLOTS["wall"]
    assert {"carpet", "vinyl", "tiles", "parquet"} <= set(ARCHITECTURE_SLOTS["floor"])
    assert {"painted_plaster", "ceiling_panels", "wood_panel"} <= set(ARCHITECTURE_SLOTS["ceiling"])


@pytest.mark.parametrize("family", FINISHES)
def test_same_seed_same_bytes_other_seed_differs(family):
    rec = _record(family, 3)
    a, b = _render(rec), _render(json.loads(json.dumps(rec)))  # the JSON round trip of scene.json too
    for x, y in ((a.color, b.color), (a.roughness, b.roughness), (a.normal, b.normal)):
        assert x.tobytes() == y.tobytes()
    c = render_texture(rec["pattern"], rec["params"], rec["seed"] + 1, rec["size_px"], scale_m=rec["scale_m"])
    assert a.color.tobytes() != c.color.tobytes() and a.normal.tobytes() != c.normal.tobytes()
    assert maps_of(rec).color.tobytes() == a.color.tobytes() and not maps_of(rec).color.flags.writeable


def _seam_ratio(a: np.ndarray, axis: int) -> float:
    """Mean difference across the wrap-around pair (last row/column -> first) over the largest mean
    difference of any adjacent interior pair: <= ~1 when the edges continue."""
    a = a.astype(np.float64).reshape(a.shape[0], a.shape[1], -1)
    other = (1 - axis, 2)
    adjacent = np.abs(np.diff(a, axis=axis)).mean(axis=other)
    wrap = np.abs(np.take(a, 0, axis) - np.take(a, -1, axis)).mean()
    return float(wrap / max(adjacent.max(), 1e-9))


@pytest.mark.parametrize("family", FINISHES)
def test_maps_tile_left_right_and_top_bottom(family):
    for seed in range(3):
        m = _render(_record(family, seed))
        for arr in (m.color, m.roughness, m.normal):
            assert _seam_ratio(arr, 0) < 1.5 and _seam_ratio(arr, 1) < 1.5, (family, seed)


def test_noise_is_periodic_and_a_cut_noise_is_not():
    n = _noise(np.random.default_rng(0), 256, 12.0)
    tiled = np.tile(n, (2, 2))
    step = np.abs(np.diff(tiled, axis=1))
    assert step[:, 255].mean() < 2.0 * step.mean()  # the seam is an ordinary step
    cut = np.tile(n[:, :180], (1, 2))  # a repeat that is not one: a visible seam
    assert np.abs(np.diff(cut, axis=1))[:, 179].mean() > 5.0 * step.mean()


@pytest.mark.parametrize("family", FINISHES)
def test_value_ranges_and_never_flat(family):
    m = _render(_record(family, 5, size=256))
    s = m.color.shape[0]
    assert m.color.shape == (s, s, 3) and m.roughness.shape == (s, s) and m.normal.shape == (s, s, 3)
    assert m.color.dtype == m.roughness.dtype == m.normal.dtype == np.uint8
    n = m.normal.astype(np.float64) / 255.0 * 2.0 - 1.0
    assert np.allclose(np.linalg.norm(n, axis=-1), 1.0, atol=0.02) and n[..., 2].min() > 0.2  # unit, facing out
    assert m.roughness.min() >= 0.02 * 255 and m.color.std(axis=(0, 1)).max() > 1.0  # a texture, not a flat colour
    assert np.abs(n[..., :2]).max() > 0.02  # relief in the normal map


def test_grout_is_darker_and_rougher_than_tiles_and_planks_run_along_u():
    params = sample_material("tiles", np.random.default_rng(1))["params"]
    params.update(base_color=[0.8, 0.8, 0.8], color2=[0.75, 0.75, 0.75], grout_color=[0.2, 0.2, 0.2],
                  tile_size=0.25, aspect=1.0, grout_width=0.006, roughness=0.1, offset=0.0)
    rec = texture_record("tiles", params, np.random.default_rng(0), size=256)
    m = _render(rec)
    n = rec["params"]["cells"][0]
    assert rec["params"]["cells"] == [n, n] and abs(rec["scale_m"] / n - 0.25) < 1e-9
    edge, mid = m.color[:, 0].mean(), m.color[:, 256 // (2 * n)].mean()
    assert edge < 0.7 * mid and m.roughness[:, 0].mean() > 2 * m.roughness[:, 256 // (2 * n)].mean()
    planks = _render(_record("parquet", 2, size=256))
    c = planks.color.astype(np.float64).mean(axis=-1)
    # grain and gaps: much more change across the planks (down the image, V) than along them (U)
    assert np.abs(np.diff(c, axis=0)).mean() > 1.5 * np.abs(np.diff(c, axis=1)).mean()
    assert texture_record("parquet", sample_material("parquet", np.random.default_rng(0))["params"],
                          np.random.default_rng(0), along_u=False)["rotation_deg"] == 90.0


def test_bad_pattern_and_size():
    with pytest.raises(ValueError, match="pattern"):
        render_texture("marble_slabs", {}, 0)
    with pytest.raises(ValueError, match="size"):
        render_texture("tiles", _record("tiles", 0)["params"], 0, 100)


# ----------------------------------------------------------------------------------------------
# scenes
# ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dense_specs():
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.spec import generate_spec

    return [generate_spec(s, SceneConfig()) for s in range(3)]


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_shares_of_textured_floors_walls_and_ceilings_per_room(dense_specs):
    rooms = floors = walls = 0
    ceilings = set()
    for doc in (spec.to_dict() for spec in dense_specs):
        mats = doc["materials"]
        for r in doc["rooms"]:
            rooms += 1
            floors += mats[r["materials"]["floor"]]["texture"] is not None
            walls += mats[r["materials"]["wall"]]["texture"] is not None
            ceilings.add(r["materials"]["ceiling"])
    assert floors >= rooms / 2 and walls >= rooms / 3, (rooms, floors, walls)
    assert len(ceilings) > len(dense_specs)  # ceilings per room, not one per scene


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_procedural_records_in_the_spec(dense_specs):
    seen = set()
    for doc in (spec.to_dict() for spec in dense_specs):
        for m in doc["materials"]:
            tex = m["texture"]
            if tex is None or tex["kind"] != "procedural":
                continue
            seen.add(tex["pattern"])
            assert FAMILY_PATTERN[m["family"]] == tex["pattern"] and tex["scale_m"] > 0 and tex["seed"] >= 0
            assert tex["rotation_deg"] in (0.0, 90.0) and tex["size_px"] == 512
        for r in doc["rooms"]:
            floor = doc["materials"][r["materials"]["floor"]]
            if (floor["texture"] or {}).get("pattern") == "planks" and doc["materials"].index(floor) not in \
                    [q["materials"]["floor"] for q in doc["rooms"] if q is not r]:
                x0, y0, x1, y1 = r["rect"]  # planks run along the room's longer side
                assert floor["texture"]["rotation_deg"] == (0.0 if x1 - x0 >= y1 - y0 else 90.0)
    assert len(seen) >= 4


@pytest.mark.slow
def test_validation_names_a_bad_texture_record(dense_specs):
    from lenscope.generator.spec import SceneSpec

    spec = dense_specs[0]
    i = next(m.id for m in spec.materials if (m.texture or {}).get("kind") == "procedural")
    for field, value in (("pattern", "swirl"), ("seed", -1), ("scale_m", 0), ("size_px", 300)):
        data = spec.to_dict()
        data["materials"][i]["texture"][field] = value
        with pytest.raises(UserError, match=rf"materials\[{i}\]\.texture\.{field}"):
            SceneSpec.from_dict(data)
    data = spec.to_dict()
    data["materials"][i]["texture"]["kind"] = "painting"
    with pytest.raises(UserError, match=rf"materials\[{i}\]\.texture\.kind"):
        SceneSpec.from_dict(data)


def test_contact_sheet_has_a_row_per_family_and_is_written(tmp_path):
    from PIL import Image

    from lenscope.generator.finishes_gallery import ROWS, finishes_sheet, main

    sheet = finishes_sheet(seeds=1, size=32)
    assert sheet.shape == (len(ROWS) * 36, 3 * 36, 3) and sheet.dtype == np.uint8
    assert all(sheet[i * 36 + 2:i * 36 + 34, 2:34].std() > 1.0 for i in range(len(ROWS)))  # no flat cell
    assert main([str(tmp_path / "f.png"), "--seeds", "1", "--size", "32"]) == 0
    assert Image.open(tmp_path / "f.png").size == (3 * 36 + 110, len(ROWS) * 36)


@pytest.mark.slow
def test_a_photo_record_without_kind_still_reads(dense_specs):
    from lenscope.generator.spec import SceneSpec

    data = dense_specs[0].to_dict()
    data["materials"][0]["texture"] = {"set": "Wood049", "maps": {"color": "Wood049/Wood049_Color.jpg"},
                                       "scale_m": 1.0, "rotation_deg": 0.0}
    SceneSpec.from_dict(data)  # a scene.json written before texture kinds
    data["materials"][0]["texture"]["maps"] = {}
    with pytest.raises(UserError, match=r"materials\[0\]\.texture: a photo texture needs"):
        SceneSpec.from_dict(data)
