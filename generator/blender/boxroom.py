"""A hand-made box room (spec + SceneMesh-like dict), pure numpy: for tests and render calibration.

The room spans ``[x0, x1] x [y0, y1] x [0, height]`` (world, metres). Object rows: ``room0_floor``,
``room0_walls`` (the four walls, one material each: +X, -X, +Y, -Y) and ``room0_ceiling``, plus an
optional furniture box ``obj0_box``. ``emissive=True`` gives each of the six faces its own emission
colour (see ``FACE_COLOURS``), for the render-convention test.
"""

from __future__ import annotations

import json

import numpy as np

from lenscope.camera_models import Equirectangular
from lenscope.camera_models.rotations import look_at
from lenscope.generator.materials import sample_material

#: Emission colours of the six faces (linear RGB) when emissive.
FACE_COLOURS = {"+x": [1.0, 0.0, 0.0], "-x": [0.0, 1.0, 0.0], "+y": [0.0, 0.0, 1.0], "-y": [1.0, 1.0, 0.0],
                "floor": [1.0, 0.0, 1.0], "ceiling": [0.0, 1.0, 1.0]}
FACE_ORDER = ("floor", "+x", "-x", "+y", "-y", "ceiling")


def _quad(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two triangles of a quad (4 corners, counter-clockwise seen from the front) and planar UVs in metres."""
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    e1, e2 = corners[1] - corners[0], corners[3] - corners[0]
    u = (corners - corners[0]) @ (e1 / np.linalg.norm(e1))
    v = (corners - corners[0]) @ (e2 / np.linalg.norm(e2))
    uv = np.stack([u, v], -1)[faces]
    return corners, faces, uv


def _cube_quads(cx: float, cy: float, cz: float, h: float) -> list[list[list[float]]]:
    a, b = np.array([cx - h, cy - h, cz - h]), np.array([cx + h, cy + h, cz + h])
    X0, Y0, Z0 = a
    X1, Y1, Z1 = b
    return [[[X0, Y0, Z1], [X1, Y0, Z1], [X1, Y1, Z1], [X0, Y1, Z1]], [[X0, Y0, Z0], [X0, Y1, Z0], [X1, Y1, Z0], [X1, Y0, Z0]],
            [[X1, Y0, Z0], [X1, Y1, Z0], [X1, Y1, Z1], [X1, Y0, Z1]], [[X0, Y0, Z0], [X0, Y0, Z1], [X0, Y1, Z1], [X0, Y1, Z0]],
            [[X0, Y1, Z0], [X0, Y1, Z1], [X1, Y1, Z1], [X1, Y1, Z0]], [[X0, Y0, Z0], [X1, Y0, Z0], [X1, Y0, Z1], [X0, Y0, Z1]]]


def box_room(x0: float = -2.0, x1: float = 3.0, y0: float = -1.5, y1: float = 2.5, height: float = 2.6, *,
             emissive: bool = False, furniture_box: bool = False, swatches: tuple[str, ...] = (),
             seed: int = 0) -> tuple[dict, dict]:
    """Spec dict and mesh dict (SceneMesh fields) of an inward-facing box room."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 101]))
    X0, X1, Y0, Y1, Z1 = x0, x1, y0, y1, height
    quads = {  # corners counter-clockwise seen from inside the room (normals point inwards)
        "floor": [[X0, Y0, 0], [X1, Y0, 0], [X1, Y1, 0], [X0, Y1, 0]],
        "ceiling": [[X0, Y0, Z1], [X0, Y1, Z1], [X1, Y1, Z1], [X1, Y0, Z1]],
        "+x": [[X1, Y0, 0], [X1, Y0, Z1], [X1, Y1, Z1], [X1, Y1, 0]],
        "-x": [[X0, Y0, 0], [X0, Y1, 0], [X0, Y1, Z1], [X0, Y0, Z1]],
        "+y": [[X0, Y1, 0], [X1, Y1, 0], [X1, Y1, Z1], [X0, Y1, Z1]],
        "-y": [[X0, Y0, 0], [X0, Y0, Z1], [X1, Y0, Z1], [X1, Y0, 0]],
    }
    materials = []
    if emissive:
        for i, name in enumerate(FACE_ORDER):
            materials.append({"id": i, "family": "emission", "params": {"color": FACE_COLOURS[name], "strength": 1.0,
                                                                        "temperature_k": 6500.0}, "texture": None})
        mat_of = {name: i for i, name in enumerate(FACE_ORDER)}
    else:
        fams = {"floor": "parquet", "+x": "painted_plaster", "-x": "painted_plaster", "+y": "wallpaper",
                "-y": "painted_plaster", "ceiling": "painted_plaster"}
        mat_of = {}
        for i, name in enumerate(FACE_ORDER):
            rec = sample_material(fams[name], rng)
            materials.append({"id": i, **rec, "texture": None})
            mat_of[name] = i
    rows = [("room0_floor", "floor", ["floor"]), ("room0_walls", "wall", ["+x", "-x", "+y", "-y"]),
            ("room0_ceiling", "ceiling", ["ceiling"])]
    verts, faces, uvs, fmat, fobj, objects = [], [], [], [], [], []
    nv = nf = 0
    for r, (name, cat, parts) in enumerate(rows):
        start = nf
        for part in parts:
            c, f, uv = _quad(np.asarray(quads[part], dtype=np.float64))
            verts.append(c); faces.append(f + nv); uvs.append(uv)
            fmat += [mat_of[part]] * 2; fobj += [r] * 2
            nv += 4; nf += 2
        objects.append({"name": name, "category": cat, "semantic": cat, "face_start": start, "face_count": nf - start,
                        "material_ids": sorted({mat_of[p] for p in parts})})
    if furniture_box:
        mid = len(materials)
        materials.append({"id": mid, **sample_material("wood_oak", rng), "texture": None})
        bx0, by0, bx1, by1, bz = x0 + 0.5, y0 + 0.5, x0 + 1.3, y0 + 1.1, 0.7
        box = {"top": [[bx0, by0, bz], [bx1, by0, bz], [bx1, by1, bz], [bx0, by1, bz]],
               "sx1": [[bx1, by0, 0], [bx1, by1, 0], [bx1, by1, bz], [bx1, by0, bz]],
               "sx0": [[bx0, by0, 0], [bx0, by0, bz], [bx0, by1, bz], [bx0, by1, 0]],
               "sy1": [[bx0, by1, 0], [bx0, by1, bz], [bx1, by1, bz], [bx1, by1, 0]],
               "sy0": [[bx0, by0, 0], [bx1, by0, 0], [bx1, by0, bz], [bx0, by0, bz]]}
        start = nf
        for q in box.values():
            c, f, uv = _quad(np.asarray(q, dtype=np.float64))
            verts.append(c); faces.append(f + nv); uvs.append(uv)
            fmat += [mid] * 2; fobj += [len(objects)] * 2
            nv += 4; nf += 2
        objects.append({"name": "obj0_box", "category": "cabinet", "semantic": "cabinet", "face_start": start,
                        "face_count": nf - start, "material_ids": [mid]})
    for k, fam in enumerate(swatches):  # a row of 0.2 m cubes along the -Y wall, one family each
        mid = len(materials)
        materials.append({"id": mid, **sample_material(fam, rng), "texture": None})
        n_per = max(1, int((x1 - x0 - 0.4) // 0.3))
        cx, cy, cz = x0 + 0.3 + 0.3 * (k % n_per), y0 + 0.3 + 0.3 * (k // n_per), 0.1
        start = nf
        for q in _cube_quads(cx, cy, cz, 0.1):
            c, f, uv = _quad(np.asarray(q, dtype=np.float64))
            verts.append(c); faces.append(f + nv); uvs.append(uv)
            fmat += [mid] * 2; fobj += [len(objects)] * 2
            nv += 4; nf += 2
        objects.append({"name": f"obj{len(objects)}_swatch", "category": "swatch", "semantic": "object",
                        "face_start": start, "face_count": nf - start, "material_ids": [mid]})
    lights = []
    if not emissive:
        lights.append({"id": 0, "kind": "area", "room": 0, "position": [(x0 + x1) / 2, (y0 + y1) / 2, height - 0.02],
                       "direction": [0.0, 0.0, -1.0], "size": [0.6, 0.6], "power_w": 150.0, "temperature_k": 3000.0,
                       "color": None, "object": None})
        lights.append({"id": 1, "kind": "point", "room": 0, "position": [x1 - 0.5, y1 - 0.5, 1.6],
                       "direction": [0.0, 0.0, -1.0], "size": [0.1, 0.1], "power_w": 40.0, "temperature_k": 2700.0,
                       "color": None, "object": None})
    spec = {"schema": "lenscope.scene/1", "generator_version": "test", "seed": int(seed), "density": "sparse",
            "rooms": [{"id": 0, "type": "living_room", "rect": [x0, y0, x1, y1], "floor_z": 0.0, "height": height,
                       "materials": {}}],
            "openings": [], "objects": [], "materials": materials, "lights": lights,
            "environment": {"kind": "sky", "sun_elevation_deg": 40.0, "sun_azimuth_deg": 30.0, "sun_strength": 0.0,
                            "sky_strength": 0.0 if emissive else 1.0, "air": 1.0, "dust": 1.0},
            "provenance": []}
    F = np.concatenate(faces).astype(np.int32)
    mesh = {"vertices": np.concatenate(verts), "faces": F, "uv": np.concatenate(uvs).astype(np.float32),
            "face_object": np.asarray(fobj, dtype=np.int32), "face_material": np.asarray(fmat, dtype=np.int32),
            "face_semantic": np.zeros(len(F), dtype=np.int16), "face_solid": np.ones(len(F), dtype=bool),
            "objects": json.dumps(objects)}
    return spec, mesh


def save_inputs(directory, spec: dict, mesh: dict) -> tuple[str, str]:
    """Write ``scene.json`` and ``mesh.npz`` (SceneMesh layout) of a box room into ``directory``."""
    import io
    from pathlib import Path

    from lenscope.atomic import write_bytes, write_json

    directory = Path(directory)
    buf = io.BytesIO()
    np.savez(buf, **{k: (np.asarray(v) if k != "objects" else np.asarray(v, dtype=str)) for k, v in mesh.items()})
    write_bytes(directory / "mesh.npz", buf.getvalue())
    write_json(directory / "scene.json", spec)
    return str(directory / "scene.json"), str(directory / "mesh.npz")


def equirect_rays(width: int, height: int) -> np.ndarray:
    """Unit rays (H, W, 3) in the OpenCV camera frame at pixel centres (docs/conventions.md): the
    ray grid of ``lenscope.camera_models.Equirectangular``."""
    return Equirectangular(width=width, height=height).ray_grid()[0]


def look_pose(position, yaw_deg: float) -> np.ndarray:
    """Gravity-aligned OpenCV camera-to-world pose at ``position`` looking along azimuth ``yaw_deg`` (from +X to +Y)."""
    th = np.deg2rad(yaw_deg)
    c2w = np.eye(4)
    c2w[:3, :3] = look_at(np.array([np.cos(th), np.sin(th), 0.0]))
    c2w[:3, 3] = np.asarray(position, dtype=np.float64)
    return c2w
