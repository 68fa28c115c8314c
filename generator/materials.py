"""Material families and their per-seed parameter draws (pure Python, no Blender).

A material is ``{"family": str, "params": dict}``: the family names a procedural node graph built by
``lenscope.generator.blender.materials``; the params are drawn here from an explicit numpy Generator.
Colours are drawn in CIELAB (L*, C*, h, D65) with palettes per family (muted walls, wood hues,
accent fabrics) and converted with colour-science to **linear Rec.709** (sRGB primaries, no transfer
function), clipped to [0, 1]. Lengths are metres in UV space (architecture UVs are 1 unit = 1 m).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from lenscope.errors import UserError

from .records import Material
from .vocabulary import MATERIAL_FAMILIES, MaterialFamily

#: Rec.709 luminance weights of linear RGB.
LUMA_709 = (0.2126, 0.7152, 0.0722)


# ----------------------------------------------------------------------------------------------
# colour helpers
# ----------------------------------------------------------------------------------------------
def _r(x: float, nd: int = 4) -> float:
    return round(float(x), nd)


def lab_to_linear_rgb(lab: tuple[float, float, float]) -> list[float]:
    """CIELAB (D65, 2 deg) -> linear Rec.709 RGB in [0, 1], rounded to 6 decimals."""
    import colour

    xyz = colour.Lab_to_XYZ(np.asarray(lab, dtype=np.float64))
    rgb = colour.XYZ_to_sRGB(xyz, apply_cctf_encoding=False)
    rgb = np.clip(np.asarray(rgb, dtype=np.float64), 0.0, 1.0)
    return [round(float(c), 6) for c in rgb]


def lch(rng: np.random.Generator, L: tuple[float, float], C: tuple[float, float],
        h: tuple[float, float]) -> list[float]:
    """Draw a colour uniformly in a CIE LCh(ab) box (L*, chroma, hue in degrees) -> linear Rec.709.

    A hue range with ``h[0] > h[1]`` wraps through 360.
    """
    L_ = rng.uniform(*L)
    C_ = rng.uniform(*C)
    lo, hi = h
    span = (hi - lo) % 360.0 if hi != lo else 0.0
    if hi == lo + 360.0:
        span = 360.0
    h_ = (lo + rng.uniform(0.0, span)) % 360.0
    rad = np.deg2rad(h_)
    return lab_to_linear_rgb((L_, C_ * np.cos(rad), C_ * np.sin(rad)))


def darken(rgb: list[float], factor: float) -> list[float]:
    """Scale a linear colour (keeps chromaticity)."""
    return [round(float(np.clip(c * factor, 0.0, 1.0)), 6) for c in rgb]


def luminance(rgb) -> float:
    """Rec.709 luminance of a linear RGB triple."""
    return float(np.dot(np.asarray(rgb, dtype=np.float64), LUMA_709))


@functools.lru_cache(maxsize=512)
def _blackbody_cached(temperature_k: float) -> tuple[float, float, float]:
    import colour

    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    sd = colour.sd_blackbody(temperature_k, cmfs.shape)
    xyz = colour.sd_to_XYZ(sd, cmfs=cmfs, method="Integration")
    rgb = np.asarray(colour.XYZ_to_sRGB(xyz / max(xyz[1], 1e-30), apply_cctf_encoding=False), dtype=np.float64)
    rgb = np.clip(rgb, 0.0, None)
    rgb = rgb / float(np.dot(rgb, LUMA_709))
    return tuple(round(float(c), 6) for c in rgb)


def blackbody_rgb(temperature_k: float) -> list[float]:
    """Colour of a blackbody radiator at ``temperature_k`` kelvin as linear Rec.709, luminance 1.

    Planck spectrum (colour-science ``sd_blackbody``) integrated against the CIE 1931 2 deg observer,
    converted to linear sRGB primaries, negative components clipped, normalised to Rec.709 luminance 1.
    """
    t = float(temperature_k)
    if not np.isfinite(t) or t < 1000.0 or t > 40000.0:
        raise ValueError(f"temperature_k: expected 1000-40000 K, got {temperature_k!r}")
    return list(_blackbody_cached(round(t, 3)))


# ----------------------------------------------------------------------------------------------
# palettes (CIELCh boxes) shared by families
# ----------------------------------------------------------------------------------------------
#: Wall paints: light, low chroma, mostly warm neutrals with the occasional muted colour.
WALL_PAINT = [((78, 94), (0, 6), (40, 100)), ((70, 90), (4, 14), (50, 110)),
              ((65, 88), (4, 12), (180, 260)), ((70, 88), (6, 16), (110, 160)),
              ((60, 80), (8, 22), (20, 60))]
#: Accent fabrics: any hue, medium lightness, moderate chroma.
ACCENT = [((25, 70), (10, 45), (0, 360)), ((35, 80), (2, 10), (0, 360)), ((20, 45), (20, 40), (200, 290))]
#: Neutral greys for concrete, stone, metal paints.
NEUTRAL = [((35, 75), (0, 4), (0, 360))]


def _palette(rng: np.random.Generator, boxes) -> list[float]:
    box = boxes[int(rng.integers(len(boxes)))]
    return lch(rng, *box)


# ----------------------------------------------------------------------------------------------
# families
# ----------------------------------------------------------------------------------------------
def _painted_plaster(rng):
    return {"base_color": _palette(rng, WALL_PAINT), "roughness": _r(rng.uniform(0.6, 0.9)),
            "bump": _r(rng.uniform(0.05, 0.25)), "noise_scale": _r(rng.uniform(4.0, 20.0))}


def _wood(rng, L, C, h):
    base = lch(rng, L, C, h)
    return {"base_color": base, "grain_color": darken(base, rng.uniform(0.35, 0.65)),
            "roughness": _r(rng.uniform(0.3, 0.65)), "grain_scale": _r(rng.uniform(2.0, 6.0)),
            "grain_stretch": _r(rng.uniform(8.0, 20.0)), "distortion": _r(rng.uniform(2.0, 6.0)),
            "coat": _r(rng.uniform(0.0, 0.5)), "bump": _r(rng.uniform(0.05, 0.2))}


def _wood_oak(rng):
    return _wood(rng, (48, 68), (18, 32), (62, 80))


def _wood_walnut(rng):
    return _wood(rng, (24, 40), (10, 22), (45, 70))


def _wood_painted(rng):
    return {"base_color": _palette(rng, WALL_PAINT + [((20, 60), (5, 30), (0, 360))]),
            "roughness": _r(rng.uniform(0.25, 0.55)), "grain_scale": _r(rng.uniform(2.0, 6.0)),
            "bump": _r(rng.uniform(0.01, 0.06))}


def _parquet(rng):
    p = _wood(rng, (32, 68), (12, 32), (50, 80))
    p.update({"plank_length": _r(rng.uniform(0.4, 1.2)), "plank_width": _r(rng.uniform(0.07, 0.2)),
              "variation": _r(rng.uniform(0.1, 0.4)), "gap_width": _r(rng.uniform(0.0005, 0.002), 5),
              "offset": _r(rng.choice([0.5, 0.33, 0.25]))})
    return p


def _tiles(rng):
    tile = _palette(rng, [((70, 95), (0, 6), (0, 360)), ((30, 70), (5, 30), (0, 360)), ((50, 80), (10, 25), (180, 240))])
    return {"base_color": tile, "color2": darken(tile, rng.uniform(0.85, 1.0)),
            "grout_color": lch(rng, (40, 85), (0, 5), (40, 100)), "tile_size": _r(rng.uniform(0.1, 0.6)),
            "aspect": _r(rng.choice([1.0, 1.0, 2.0, 3.0])), "grout_width": _r(rng.uniform(0.002, 0.008), 5),
            "roughness": _r(rng.uniform(0.05, 0.35)), "offset": _r(rng.choice([0.0, 0.0, 0.5]))}


def _marble(rng):
    base = _palette(rng, [((80, 95), (0, 5), (40, 100)), ((20, 35), (0, 6), (0, 360)), ((65, 85), (5, 15), (40, 80))])
    return {"base_color": base, "vein_color": darken(base, rng.uniform(0.2, 0.6)) if luminance(base) > 0.3
            else lch(rng, (70, 90), (0, 6), (40, 100)), "vein_scale": _r(rng.uniform(1.0, 4.0)),
            "vein_sharpness": _r(rng.uniform(0.5, 0.95)), "roughness": _r(rng.uniform(0.04, 0.2))}


def _concrete(rng):
    base = lch(rng, (45, 72), (0, 5), (40, 110))
    return {"base_color": base, "color2": darken(base, rng.uniform(0.7, 0.9)),
            "roughness": _r(rng.uniform(0.7, 0.95)), "noise_scale": _r(rng.uniform(2.0, 12.0)),
            "bump": _r(rng.uniform(0.1, 0.4))}


def _fabric(rng):
    return {"base_color": _palette(rng, ACCENT), "roughness": _r(rng.uniform(0.8, 1.0)),
            "sheen": _r(rng.uniform(0.2, 0.8)), "weave_scale": _r(rng.uniform(150.0, 600.0)),
            "bump": _r(rng.uniform(0.05, 0.2))}


def _velvet(rng):
    return {"base_color": lch(rng, (18, 50), (20, 50), (0, 360)), "roughness": _r(rng.uniform(0.85, 1.0)),
            "sheen": _r(rng.uniform(0.7, 1.0)), "sheen_roughness": _r(rng.uniform(0.2, 0.5))}


def _leather(rng):
    base = _palette(rng, [((20, 45), (15, 35), (40, 70)), ((10, 25), (0, 5), (0, 360)), ((55, 80), (5, 20), (50, 90)),
                          ((25, 45), (15, 35), (15, 40))])
    return {"base_color": base, "roughness": _r(rng.uniform(0.35, 0.6)), "grain_scale": _r(rng.uniform(80.0, 300.0)),
            "bump": _r(rng.uniform(0.05, 0.2)), "coat": _r(rng.uniform(0.0, 0.3))}


def _carpet(rng):
    base = _palette(rng, ACCENT + [((35, 70), (2, 12), (40, 100))])
    return {"base_color": base, "color2": darken(base, rng.uniform(0.6, 0.9)), "roughness": _r(rng.uniform(0.9, 1.0)),
            "noise_scale": _r(rng.uniform(100.0, 400.0)), "bump": _r(rng.uniform(0.1, 0.4)),
            "sheen": _r(rng.uniform(0.2, 0.6))}


#: F0 colours of common metals (linear Rec.709): steel, aluminium, brass, copper, bronze-ish.
METAL_F0 = {"steel": [0.56, 0.57, 0.58], "aluminium": [0.91, 0.92, 0.92], "brass": [0.91, 0.78, 0.42],
            "copper": [0.95, 0.64, 0.54], "bronze": [0.71, 0.51, 0.35], "black": [0.08, 0.08, 0.08]}
METALS = tuple(sorted(METAL_F0))


def _metal_brushed(rng):
    kind = METALS[int(rng.integers(len(METALS)))]
    return {"metal": kind, "base_color": list(METAL_F0[kind]), "metallic": 1.0,
            "roughness": _r(rng.uniform(0.25, 0.45)), "anisotropic": _r(rng.uniform(0.5, 0.9)),
            "brush_scale": _r(rng.uniform(200.0, 800.0))}


def _metal_chrome(rng):
    kind = ("steel", "aluminium")[int(rng.integers(2))]
    return {"metal": kind, "base_color": [round(min(1.0, c * 1.05), 6) for c in METAL_F0[kind]], "metallic": 1.0,
            "roughness": _r(rng.uniform(0.02, 0.08))}


def _metal_painted(rng):
    return {"base_color": _palette(rng, ACCENT + NEUTRAL + [((8, 20), (0, 3), (0, 360))]), "metallic": 0.0,
            "roughness": _r(rng.uniform(0.25, 0.6)), "coat": _r(rng.uniform(0.0, 0.6))}


def _plastic(rng):
    return {"base_color": _palette(rng, ACCENT + [((85, 96), (0, 3), (0, 360)), ((10, 25), (0, 3), (0, 360))]),
            "roughness": _r(rng.uniform(0.15, 0.6)), "bump": _r(rng.uniform(0.0, 0.05))}


def _glass(rng):
    return {"base_color": lch(rng, (94, 99), (0, 4), (120, 220)), "roughness": _r(rng.uniform(0.0, 0.03)),
            "ior": _r(rng.uniform(1.45, 1.52)), "transmission": 1.0}


def _ceramic(rng):
    return {"base_color": _palette(rng, [((88, 97), (0, 4), (40, 110)), ((40, 80), (10, 35), (0, 360))]),
            "roughness": _r(rng.uniform(0.03, 0.2)), "coat": _r(rng.uniform(0.3, 1.0))}


WALLPAPER_PATTERNS = ("stripes", "dots", "damask", "checker", "noise")


def _wallpaper(rng):
    base = _palette(rng, WALL_PAINT)
    second = _palette(rng, ACCENT + WALL_PAINT)
    return {"base_color": base, "color2": second, "pattern": WALLPAPER_PATTERNS[int(rng.integers(len(WALLPAPER_PATTERNS)))],
            "pattern_scale": _r(rng.uniform(4.0, 20.0)), "contrast": _r(rng.uniform(0.15, 0.6)),
            "roughness": _r(rng.uniform(0.5, 0.85))}


def _rubber(rng):
    return {"base_color": _palette(rng, [((5, 25), (0, 4), (0, 360)), ((25, 55), (10, 35), (0, 360))]),
            "roughness": _r(rng.uniform(0.6, 0.9)), "bump": _r(rng.uniform(0.0, 0.1))}


def _paper(rng):
    return {"base_color": _palette(rng, [((85, 96), (0, 8), (60, 100)), ((25, 75), (10, 50), (0, 360))]),
            "roughness": _r(rng.uniform(0.75, 0.95)), "noise_scale": _r(rng.uniform(50.0, 200.0))}


def _plant_leaf(rng):
    base = lch(rng, (25, 55), (20, 50), (105, 145))
    return {"base_color": base, "color2": darken(base, rng.uniform(0.5, 0.8)),
            "roughness": _r(rng.uniform(0.35, 0.6)), "subsurface": _r(rng.uniform(0.05, 0.2)),
            "vein_scale": _r(rng.uniform(10.0, 40.0))}


def _screen(rng):
    on = bool(rng.uniform() < 0.3)
    return {"base_color": lch(rng, (2, 8), (0, 2), (200, 260)), "roughness": _r(rng.uniform(0.03, 0.12)),
            "on": on, "emission_color": lch(rng, (50, 85), (0, 30), (0, 360)) if on else [0.0, 0.0, 0.0],
            "emission_strength": _r(rng.uniform(2.0, 8.0)) if on else 0.0}


def _emission(rng):
    t = _r(rng.uniform(2700.0, 6500.0), 1)
    return {"temperature_k": t, "color": blackbody_rgb(t), "strength": _r(rng.uniform(5.0, 30.0)),
            "base_color": [0.8, 0.8, 0.8]}


def _asset(rng):
    """A stand-in for a catalog model's material (its records are built from the model's MTL, not
    drawn): a neutral opaque colour, image-free."""
    return {"base_color": _palette(rng, NEUTRAL + ACCENT), "opacity": 1.0, "roughness": 0.5}


def _brick(rng):
    """Fired clay bricks: red-brown, buff or dark stock; lengths of a brick without its joint."""
    base = _palette(rng, [((30, 48), (22, 38), (25, 45)), ((55, 72), (14, 28), (60, 80)), ((22, 35), (5, 15), (20, 50))])
    return {"base_color": base, "color2": darken(lch(rng, (30, 55), (15, 35), (20, 60)), rng.uniform(0.8, 1.0)),
            "mortar_color": lch(rng, (55, 82), (0, 8), (50, 100)), "brick_length": _r(rng.uniform(0.21, 0.29)),
            "brick_height": _r(rng.uniform(0.05, 0.075)), "mortar_width": _r(rng.uniform(0.008, 0.013), 5),
            "variation": _r(rng.uniform(0.15, 0.4)), "roughness": _r(rng.uniform(0.8, 0.95))}


def _vinyl(rng):
    """Sheet / tile vinyl (LVT) with flecks; ``tile_size`` metres, ``fleck`` 0-1 coverage."""
    base = _palette(rng, [((45, 85), (0, 8), (0, 360)), ((35, 70), (8, 25), (30, 240))])
    return {"base_color": base, "color2": lch(rng, (20, 95), (0, 10), (0, 360)),
            "tile_size": _r(rng.choice([0.3, 0.5, 0.6])), "fleck": _r(rng.uniform(0.05, 0.35)),
            "roughness": _r(rng.uniform(0.3, 0.55))}


def _ceiling_panels(rng):
    """Suspended ceiling: mineral-fibre panels (``panel_size`` metres, 1:1 or 1:2) in a T-bar grid."""
    return {"base_color": lch(rng, (86, 95), (0, 3), (60, 110)), "grid_color": lch(rng, (88, 97), (0, 2), (60, 110)),
            "panel_size": 0.6, "aspect": int(rng.choice([1, 1, 2])), "grid_width": _r(rng.choice([0.015, 0.024]), 5),
            "roughness": _r(rng.uniform(0.85, 0.95))}


def _wood_panel(rng):
    """Tongue-and-groove wood panelling: boards ``board_width`` metres wide, V-grooves between."""
    p = _wood(rng, (30, 70), (12, 32), (50, 80))
    p.update({"board_width": _r(rng.uniform(0.08, 0.2)), "groove_width": _r(rng.uniform(0.002, 0.006), 5),
              "variation": _r(rng.uniform(0.05, 0.25))})
    return p


_SAMPLERS: dict[MaterialFamily, Callable[[np.random.Generator], dict]] = {
    MaterialFamily.PAINTED_PLASTER: _painted_plaster, MaterialFamily.WOOD_OAK: _wood_oak, MaterialFamily.WOOD_WALNUT: _wood_walnut,
    MaterialFamily.WOOD_PAINTED: _wood_painted, MaterialFamily.PARQUET: _parquet, MaterialFamily.TILES: _tiles, MaterialFamily.MARBLE: _marble,
    MaterialFamily.CONCRETE: _concrete, MaterialFamily.FABRIC: _fabric, MaterialFamily.VELVET: _velvet, MaterialFamily.LEATHER: _leather, MaterialFamily.CARPET: _carpet,
    MaterialFamily.METAL_BRUSHED: _metal_brushed, MaterialFamily.METAL_CHROME: _metal_chrome, MaterialFamily.METAL_PAINTED: _metal_painted,
    MaterialFamily.PLASTIC: _plastic, MaterialFamily.GLASS: _glass, MaterialFamily.CERAMIC: _ceramic, MaterialFamily.WALLPAPER: _wallpaper, MaterialFamily.RUBBER: _rubber,
    MaterialFamily.PAPER: _paper, MaterialFamily.PLANT_LEAF: _plant_leaf, MaterialFamily.SCREEN: _screen, MaterialFamily.EMISSION: _emission, MaterialFamily.ASSET: _asset,
    MaterialFamily.BRICK: _brick, MaterialFamily.VINYL: _vinyl, MaterialFamily.CEILING_PANELS: _ceiling_panels, MaterialFamily.WOOD_PANEL: _wood_panel,
}

#: The material families, in a fixed order (vocabulary.MaterialFamily).
FAMILIES: tuple[str, ...] = MATERIAL_FAMILIES

#: Families whose surfaces are not opaque solids (invalid depth: glass, emitters).
NON_SOLID: frozenset[str] = frozenset({"glass", "emission"})

#: The family of a catalog model's materials (``spec["materials"]`` records made from the asset
#: library's MTL data: ``params`` base_color, opacity, roughness; ``texture`` null or an
#: ``asset_image`` record on the model's own UVs).
ASSET_FAMILY = "asset"

#: Families that a CC0 texture set may replace (their node graph can take image textures). Catalog
#: materials keep their own images: their UVs are the model's 0..1 coordinates, not metres.
TEXTURABLE: frozenset[str] = frozenset(FAMILIES) - {"glass", "emission", "screen", "metal_chrome", ASSET_FAMILY}

#: Allowed families for each architectural slot (the layout helper picks one per room/opening).
ARCHITECTURE_SLOTS: dict[str, tuple[str, ...]] = {
    "floor": ("parquet", "wood_oak", "wood_walnut", "tiles", "marble", "concrete", "carpet", "vinyl"),
    "wall": ("painted_plaster", "painted_plaster", "wallpaper", "tiles", "concrete", "brick", "wood_panel"),
    "ceiling": ("painted_plaster", "painted_plaster", "ceiling_panels", "wood_panel"),
    "skirting": ("wood_painted", "wood_oak", "wood_walnut", "painted_plaster"),
    "door_frame": ("wood_painted", "wood_oak", "wood_walnut", "metal_painted"),
    "door_leaf": ("wood_painted", "wood_oak", "wood_walnut"),
    "window_frame": ("metal_painted", "wood_painted", "plastic", "metal_brushed"),
    "glass": ("glass",),
}


def check_family(family: str) -> str:
    """Return ``family`` if known, else raise a UserError naming it."""
    if family not in _SAMPLERS:
        raise UserError(f"material family: unknown {family!r}, expected one of {', '.join(FAMILIES)}")
    return family


def sample_material(family: str, rng: np.random.Generator) -> dict:
    """Draw one material of ``family``: ``{"family": family, "params": {...}}`` (JSON-safe).

    Colours in params are linear Rec.709 triples in [0, 1]; the same rng state gives the same dict.
    """
    check_family(family)
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    return {"family": family, "params": _SAMPLERS[family](rng)}


def is_solid(family: str) -> bool:
    """Whether surfaces of ``family`` are opaque solids (False for glass and emitters)."""
    return check_family(family) not in NON_SOLID


def is_solid_material(material: Material) -> bool:
    """Whether the surfaces of one spec material are opaque solids: False for glass and emitters,
    and for see-through catalog materials (``params.opacity`` below 1)."""
    return is_solid(material.family) and float(material.params.get("opacity", 1.0)) >= 1.0
