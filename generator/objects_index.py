"""``objects.json``: the scene's instance table, the key of ``instance.png`` (docs/architecture.md).

One record per furniture or object row of the SceneMesh (rows named ``obj<id>_<category>``), sorted
by instance id::

    {"format": "lenscope-objects/1", "objects": [{"id": <instance id = scene.json object id + 1>,
     "object": <scene.json object id>, "class": <NYU-40 id>, "class_name": str, "category": str,
     "asset": <catalog asset id> | null, "bbox_min": [x, y, z], "bbox_max": [x, y, z]}]}

``class`` is the object's own class (the mesh row's ``semantic``); a part of it may carry another
class in ``semantic.png`` (a lamp's shade, a monitor's screen). The box is axis-aligned in the world
frame (Z up, metres) over the object's triangles, the triangles the ray caster sees.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np

from lenscope.atomic import write_json
from lenscope.generator.semantics import CLASSES, semantic_id

if TYPE_CHECKING:
    from lenscope.generator.spec import SceneSpec

OBJECTS_FORMAT = "lenscope-objects/1"
#: the largest instance id a 16-bit instance.png holds
MAX_INSTANCE = 65535


def object_id_of_row(name: str) -> int | None:
    """The scene.json object id of a mesh row called ``obj<id>_<category>``; None for architecture."""
    if not name.startswith("obj"):
        return None
    return int(name[3:].split("_", 1)[0])


def objects_index(spec: SceneSpec, mesh: Any) -> dict:
    """The ``objects.json`` document of a scene.

    Args:
        spec: the SceneSpec: its ``objects`` give the category and catalog asset.
        mesh: the SceneMesh built from ``spec`` (vertices world metres, faces, objects rows).

    Returns:
        ``{"format": OBJECTS_FORMAT, "objects": [...]}`` sorted by instance id.
    """
    by_id = {ob.id: ob for ob in spec.objects}
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    records = []
    for row in mesh.objects:
        oid = object_id_of_row(row["name"])
        if oid is None:
            continue
        if oid + 1 > MAX_INSTANCE:
            raise ValueError(f"objects[{oid}]: instance id {oid + 1} does not fit instance.png's 16 bits")
        start, count = int(row["face_start"]), int(row["face_count"])
        used = vertices[faces[start : start + count].ravel()]
        cls = semantic_id(row["semantic"])
        ob = by_id.get(oid)
        records.append({"id": oid + 1, "object": oid, "class": cls, "class_name": CLASSES[cls],
                        "category": str(row["category"] if ob is None else ob.category),
                        "asset": None if ob is None else ob.asset,
                        "bbox_min": [float(x) for x in used.min(axis=0)],
                        "bbox_max": [float(x) for x in used.max(axis=0)]})
    records.sort(key=lambda r: r["id"])
    return {"format": OBJECTS_FORMAT, "objects": records}


def write_objects(path: str | os.PathLike, spec: SceneSpec, mesh: Any) -> dict:
    """Write :func:`objects_index` of ``spec`` and ``mesh`` to ``path`` atomically; returns it."""
    doc = objects_index(spec, mesh)
    write_json(path, doc)
    return doc
