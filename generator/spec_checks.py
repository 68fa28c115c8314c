"""The schema checks of a scene description document (``scene.json``, schema ``lenscope.scene/1``).

``check_document(d, source)`` checks the fields and every cross-reference of the JSON dict before
:meth:`lenscope.generator.spec.SceneSpec.from_dict` reads it into records; a failure is a UserError
naming ``source`` and the field. World frame Z up, metres.
"""

from __future__ import annotations

from typing import Any

from lenscope.errors import UserError

from . import polygons as pg
from .vocabulary import LIGHT_KINDS, OPENING_KINDS, ROOM_TYPES

SCHEMA = "lenscope.scene/1"
#: most rooms a spec may hold (office floors have more rooms than homes)
MAX_SPEC_ROOMS = 24


def check_document(d: Any, source: str = "spec") -> None:
    """Check the schema and every cross-reference of a spec's JSON dict; UserError naming the field on failure."""

    def fail(msg: str) -> None:
        raise UserError(f"{source}: {msg}")

    if not isinstance(d, dict):
        fail("expected a JSON object")
    if d.get("schema") != SCHEMA:
        fail(f"schema: expected {SCHEMA!r}, got {d.get('schema')!r}")
    for key in ("generator_version", "seed", "density", "config", "building", "rooms", "openings",
                "objects", "materials", "lights", "environment", "provenance"):
        if key not in d:
            fail(f"missing field {key!r}")
    if isinstance(d["seed"], bool) or not isinstance(d["seed"], int) or d["seed"] < 0:
        fail(f"seed: expected a non-negative integer, got {d['seed']!r}")
    mats = d["materials"]
    for i, m in enumerate(mats):
        if m.get("id") != i:
            fail(f"materials[{i}].id: expected {i}, got {m.get('id')!r}")
        if not isinstance(m.get("family"), str):
            fail(f"materials[{i}].family: expected a string")
        check_texture(m.get("texture"), f"materials[{i}].texture", fail)
    n_mat = len(mats)

    def check_mats(where: str, ref: dict) -> None:
        if not isinstance(ref, dict):
            fail(f"{where}.materials: expected an object")
        for slot, mid in ref.items():
            if isinstance(mid, bool) or not isinstance(mid, int) or not 0 <= mid < n_mat:
                fail(f"{where}.materials.{slot}: unknown material id {mid!r}")

    rooms = d["rooms"]
    if not 1 <= len(rooms) <= MAX_SPEC_ROOMS:
        fail(f"rooms: expected 1-{MAX_SPEC_ROOMS} rooms, got {len(rooms)}")
    for i, r in enumerate(rooms):
        if r.get("id") != i:
            fail(f"rooms[{i}].id: expected {i}, got {r.get('id')!r}")
        if r.get("type") not in ROOM_TYPES:
            fail(f"rooms[{i}].type: unknown room type {r.get('type')!r}")
        x0, y0, x1, y1 = r["rect"]
        if not (x1 > x0 and y1 > y0):
            fail(f"rooms[{i}].rect: empty rectangle {r['rect']}")
        if "polygon" in r:
            check_polygon(r, fail, f"rooms[{i}].polygon")
        if not r.get("height", 0) > 0:
            fail(f"rooms[{i}].height: must be positive")
        check_mats(f"rooms[{i}]", r.get("materials", {}))
    for i, o in enumerate(d["openings"]):
        if o.get("id") != i:
            fail(f"openings[{i}].id: expected {i}, got {o.get('id')!r}")
        if o.get("kind") not in OPENING_KINDS:
            fail(f"openings[{i}].kind: unknown {o.get('kind')!r}")
        if o.get("axis") not in ("x", "y"):
            fail(f"openings[{i}].axis: expected 'x' or 'y', got {o.get('axis')!r}")
        for rid in o["rooms"]:
            if not -1 <= rid < len(rooms):
                fail(f"openings[{i}].rooms: unknown room {rid}")
        if not o["to"] > o["from"] or not o["top"] > o["sill"]:
            fail(f"openings[{i}]: empty extent")
        check_mats(f"openings[{i}]", o.get("materials", {}))
    objs = d["objects"]
    for i, ob in enumerate(objs):
        if ob.get("id") != i:
            fail(f"objects[{i}].id: expected {i}, got {ob.get('id')!r}")
        if not isinstance(ob.get("category"), str):
            fail(f"objects[{i}].category: expected a string")
        if not 0 <= ob.get("room", -1) < len(rooms):
            fail(f"objects[{i}].room: unknown room {ob.get('room')!r}")
        par = ob.get("parent")
        if par is not None and not (isinstance(par, int) and 0 <= par < i):
            fail(f"objects[{i}].parent: must be the id of an earlier object, got {par!r}")
        if len(ob.get("position", [])) != 3:
            fail(f"objects[{i}].position: expected [x, y, z]")
        if "asset" in ob and not (isinstance(ob["asset"], str) and isinstance(ob.get("asset_sha256"), str)
                                  and len(ob["asset_sha256"]) == 64 and len(ob.get("scale", [])) == 3):
            fail(f"objects[{i}]: a catalog object needs asset, asset_sha256 (64 hex digits) and scale [sx, sy, sz]")
        check_mats(f"objects[{i}]", ob.get("materials", {}))
    for i, li in enumerate(d["lights"]):
        if li.get("id") != i:
            fail(f"lights[{i}].id: expected {i}, got {li.get('id')!r}")
        if li.get("kind") not in LIGHT_KINDS:
            fail(f"lights[{i}].kind: unknown {li.get('kind')!r}")
        if not li.get("power_w", -1) >= 0:
            fail(f"lights[{i}].power_w: must be non-negative")
        ob = li.get("object")
        if ob is not None and not 0 <= ob < len(objs):
            fail(f"lights[{i}].object: unknown object {ob!r}")


def check_polygon(r: dict, fail, where: str) -> None:
    """A room's ``polygon``: simple, counter-clockwise, rectilinear (or with 45-degree cuts), inside ``rect``."""
    poly = r["polygon"]
    if not isinstance(poly, list) or len(poly) < 3 or any(not isinstance(p, (list, tuple)) or len(p) != 2 for p in poly):
        fail(f"{where}: expected a list of at least 3 [x, y] vertices")
    if not pg.is_simple(poly):
        fail(f"{where}: not a simple polygon")
    if not pg.is_ccw(poly):
        fail(f"{where}: expected counter-clockwise vertices (seen from above)")
    if not pg.is_rectilinear(poly, allow_diagonal=True):
        fail(f"{where}: edges must be parallel to x or y (or at 45 degrees)")
    x0, y0, x1, y1 = r["rect"]
    bx0, by0, bx1, by1 = pg.bounds(poly)
    if min(bx0 - x0, by0 - y0, x1 - bx1, y1 - by1) < -1e-6:
        fail(f"{where}: leaves rect {r['rect']}")


def check_texture(tex: Any, where: str, fail) -> None:
    """A material's ``texture``: null, or a record of kind photo, procedural or asset_image."""
    from .procedural_textures import PATTERNS, SIZES

    if tex is None:
        return
    if not isinstance(tex, dict):
        fail(f"{where}: expected an object or null")
    kind = tex.get("kind", "photo" if "set" in tex else None)  # photo records before kinds had none
    if kind == "photo":
        if not isinstance(tex.get("set"), str) or not isinstance(tex.get("maps"), dict) or "color" not in tex["maps"]:
            fail(f"{where}: a photo texture needs set and maps with a color map")
    elif kind == "procedural":
        if tex.get("pattern") not in PATTERNS:
            fail(f"{where}.pattern: unknown {tex.get('pattern')!r}, expected one of {', '.join(PATTERNS)}")
        seed = tex.get("seed")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            fail(f"{where}.seed: expected a non-negative integer, got {seed!r}")
        scale = tex.get("scale_m")
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not scale > 0:
            fail(f"{where}.scale_m: expected a positive number of metres, got {scale!r}")
        if tex.get("size_px") not in SIZES:
            fail(f"{where}.size_px: expected one of {SIZES}, got {tex.get('size_px')!r}")
        if not isinstance(tex.get("params"), dict):
            fail(f"{where}.params: expected an object")
    elif kind != "asset_image":
        fail(f"{where}.kind: expected 'photo', 'procedural' or 'asset_image', got {kind!r}")
