"""A small CC0 asset library written by the tests themselves (no network, no .deb): a folder with a
ledger and converted models in the furniture frame, laid out as ``lenscope assets fetch`` writes it.

Models use ids of the pinned catalog so they map as the real ones do: a round table (its footprint
hull is no box), a chair with an image texture and UVs, a sofa, a low sideboard, a nightstand, a
desk lamp with a see-through shade and a light source, a wall light, a kitchen prop, plus an
exterior bench and a door that must never be placed.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from lenscope.generator.assets.convert import convex_hull_2d, npz_bytes
from lenscope.generator.assets.ledger import file_record, write_ledger


def _box(x0, x1, y0, y1, z0, z1) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=(x1 - x0, y1 - y0, z1 - z0))
    m.apply_translation(((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2))
    return m


def _cylinder(r: float, z0: float, z1: float, sections: int = 32) -> trimesh.Trimesh:
    m = trimesh.creation.cylinder(radius=r, height=z1 - z0, sections=sections)
    m.apply_translation((0.0, 0.0, (z0 + z1) / 2))
    return m


def _png(rgb=((200, 40, 40), (40, 200, 40))) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.array([list(rgb), list(rgb)[::-1]], np.uint8)).save(buf, "PNG")
    return buf.getvalue()


# (id, name, catalog category, groups [(material name, Kd, opacity, texture file or None, meshes)],
#  extra ledger fields)
MODELS = (
    ("oakTable", "Oak table", "Living room",
     [("Wood", (0.55, 0.35, 0.2), 1.0, None, [_cylinder(0.6, 0.71, 0.74, 48), _cylinder(0.06, 0.0, 0.71)])], {}),
    ("chair", "Chair", "Living room",
     [("Seat", (1.0, 1.0, 1.0), 1.0, "fabric.png", [_box(-0.22, 0.22, -0.22, 0.22, 0.42, 0.46)]),
      ("Frame", (0.1, 0.1, 0.1), 1.0, None, [_box(-0.22, -0.18, -0.22, -0.18, 0.0, 0.42),
                                              _box(0.18, 0.22, -0.22, -0.18, 0.0, 0.42),
                                              _box(-0.22, -0.18, 0.18, 0.22, 0.0, 0.42),
                                              _box(0.18, 0.22, 0.18, 0.22, 0.0, 0.42),
                                              _box(-0.22, 0.22, -0.22, -0.19, 0.46, 0.85)])], {"drop_on_top_m": 0.46}),
    ("sofa2", "Sofa", "Living room",
     [("Cloth", (0.3, 0.35, 0.6), 1.0, None, [_box(-0.85, 0.85, -0.4, 0.4, 0.1, 0.45),
                                               _box(-0.85, 0.85, -0.4, -0.2, 0.45, 0.85)]),
      ("Legs", (0.05, 0.05, 0.05), 1.0, None, [_box(-0.8, -0.75, -0.35, -0.3, 0.0, 0.1),
                                                _box(0.75, 0.8, 0.3, 0.35, 0.0, 0.1)])], {"drop_on_top_m": 0.44}),
    ("shelves", "Shelves", "Living room",
     [("White", (0.9, 0.9, 0.9), 1.0, None, [_box(-0.4, 0.4, -0.2, 0.2, 0.0, 0.78)])], {}),
    ("bedsideTable2", "Bedside table", "Bedroom",
     [("Oak", (0.6, 0.45, 0.3), 1.0, None, [_box(-0.24, 0.24, -0.24, 0.24, 0.0, 0.45)])], {}),
    ("desklamp", "Desk lamp", "Lights",
     [("Brass", (0.7, 0.55, 0.2), 1.0, None, [_cylinder(0.08, 0.0, 0.02), _cylinder(0.01, 0.02, 0.3)]),
      ("Glass", (0.95, 0.95, 0.9), 0.4, None, [_cylinder(0.12, 0.25, 0.4)])],
     {"light_sources_m": [[0.0, 0.0, 0.3]], "drop_on_top_m": -0.01}),
    ("wallLight", "Wall light", "Lights",
     [("Shade", (0.9, 0.9, 0.85), 1.0, None, [_box(-0.1, 0.1, -0.12, 0.12, 0.0, 0.3)])],
     {"elevation_m": 1.4, "light_sources_m": [[0.0, 0.0, 0.15]]}),
    ("cupcake", "Cup cake", "Kitchen",
     [("Cake", (0.9, 0.7, 0.6), 1.0, None, [_cylinder(0.03, 0.0, 0.08, 16)])], {}),
    ("bench", "Bench", "Exterior",
     [("Wood", (0.5, 0.4, 0.3), 1.0, None, [_box(-0.8, 0.8, -0.2, 0.2, 0.0, 0.45)])], {}),
    ("doorFrame", "Door", "Living room",
     [("Wood", (0.5, 0.4, 0.3), 1.0, None, [_box(-0.45, 0.45, -0.05, 0.05, 0.0, 2.0)])], {"door_or_window": True}),
)


def _convert(groups) -> tuple[dict[str, bytes], list[float], int]:
    """mesh.npz and textures of one model, its size and triangle count (groups sorted by name)."""
    files: dict[str, bytes] = {}
    arrays: dict[str, np.ndarray] = {}
    materials = []
    all_v = []
    tris = 0
    for i, (name, kd, opacity, texture, meshes) in enumerate(sorted(groups, key=lambda g: g[0])):
        m = trimesh.util.concatenate(meshes)
        v = np.asarray(m.vertices, dtype=np.float32)
        f = np.asarray(m.faces, dtype=np.int32)
        arrays[f"g{i:03d}_vertices"] = v
        arrays[f"g{i:03d}_faces"] = f
        arrays[f"g{i:03d}_uvs"] = np.stack([v[:, 0] + v[:, 2], v[:, 1] + v[:, 2]], axis=1).astype(np.float32)
        mean = None
        if texture is not None:
            files[texture] = _png()
            mean = (0.470588, 0.470588, 0.156863)
        materials.append({"name": name, "diffuse": list(kd), "texture": texture, "texture_mean": mean,
                          "opacity": opacity})
        all_v.append(v)
        tris += len(f)
    v = np.concatenate(all_v)
    arrays["materials"] = np.array(json.dumps(materials, sort_keys=True))
    arrays["footprint"] = convex_hull_2d(v[:, :2].astype(np.float64)).astype(np.float32)
    arrays["bounds"] = np.stack([v.min(axis=0), v.max(axis=0)]).astype(np.float32)
    files["mesh.npz"] = npz_bytes(arrays)
    lo, hi = arrays["bounds"].astype(np.float64)
    return files, [round(float(x), 6) for x in hi - lo], tris


def make_asset_library(root: str | Path) -> Path:
    """Write the small library into ``root`` (created) and return it."""
    root = Path(root)
    assets = []
    for asset_id, name, category, groups, extra in MODELS:
        files, size, tris = _convert(groups)
        files["LICENSE.txt"] = f"Released under Creative Commons Zero ({name} by test)\n".encode()
        folder = root / "furniture" / asset_id
        folder.mkdir(parents=True, exist_ok=True)
        for n, data in files.items():
            (folder / n).write_bytes(data)
        entry = {"id": asset_id, "kind": "furniture", "name": name, "title": name, "creator": "test",
                 "catalog_creator": "test", "licence": "CC0-1.0", "licence_text": "Creative Commons Zero",
                 "source": f"https://example.invalid/{asset_id}", "category": category,
                 "catalog_id": f"Test#{asset_id}", "size_m": size, "elevation_m": 0.0, "drop_on_top_m": None,
                 "door_or_window": False, "movable": True, "light_sources_m": [], "scale": [1.0, 1.0, 1.0],
                 "anisotropy": 0.0, "size_error_m": 0.0, "triangles": tris, "warnings": [],
                 "files": [file_record(f"furniture/{asset_id}/{n}", files[n]) for n in sorted(files)]}
        entry.update(extra)
        assets.append(entry)
    write_ledger(root, {"converter": 1, "sources": {"test": {"source": "tests/generator/asset_library.py"}},
                        "excluded": [], "failed": [], "assets": assets})
    return root
