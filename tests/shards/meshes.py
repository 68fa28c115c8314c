"""Known-answer scene meshes for the shard tests, built with trimesh (walls are 10 cm slabs)."""

from __future__ import annotations

import numpy as np
import trimesh

WALL = 0.10


def slab(lo, hi) -> trimesh.Trimesh:
    """An axis-aligned box from corner ``lo`` to corner ``hi`` (world metres)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    box = trimesh.creation.box(extents=hi - lo)
    box.apply_translation(0.5 * (lo + hi))
    return box


def rooms_mesh(
    length: float = 8.0, depth: float = 4.0, height: float = 2.5, wall_x: float | None = None,
    door: float = 0.0, glass: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed box room ``[0, length] x [0, depth] x [0, height]`` (inner faces), optionally split by
    an internal wall at ``x = wall_x`` with a centred doorway ``door`` metres wide and 2.1 m high.
    With ``glass`` the doorway is closed by a non-solid pane. Returns vertices, faces, face_solid."""
    t = WALL
    parts = [
        slab((-t, -t, -t), (length + t, depth + t, 0)),  # floor
        slab((-t, -t, height), (length + t, depth + t, height + t)),  # ceiling
        slab((-t, -t, 0), (0, depth + t, height)),
        slab((length, -t, 0), (length + t, depth + t, height)),
        slab((0, -t, 0), (length, 0, height)),
        slab((0, depth, 0), (length, depth + t, height)),
    ]
    solid = [True] * len(parts)
    if wall_x is not None:
        x0, x1 = wall_x - t / 2, wall_x + t / 2
        if door <= 0:
            parts.append(slab((x0, 0, 0), (x1, depth, height)))
            solid.append(True)
        else:
            y0, y1 = depth / 2 - door / 2, depth / 2 + door / 2
            parts += [slab((x0, 0, 0), (x1, y0, height)), slab((x0, y1, 0), (x1, depth, height)),
                      slab((x0, y0, 2.1), (x1, y1, height))]
            solid += [True, True, True]
            if glass:
                parts.append(slab((wall_x - 0.005, y0, 0), (wall_x + 0.005, y1, 2.1)))
                solid.append(False)
    vertices, faces, face_solid = [], [], []
    offset = 0
    for part, s in zip(parts, solid):
        vertices.append(part.vertices)
        faces.append(part.faces + offset)
        face_solid.append(np.full(len(part.faces), s))
        offset += len(part.vertices)
    return np.concatenate(vertices), np.concatenate(faces).astype(np.int32), np.concatenate(face_solid)


def furniture_room(length=6.0, depth=4.0, height=2.6):
    """A box room with a few furniture boxes (for realistic depth panoramas)."""
    v, f, s = rooms_mesh(length, depth, height)
    boxes = [slab((0.5, 0.3, 0), (2.0, 1.2, 0.8)), slab((4.0, 2.5, 0), (5.5, 3.8, 1.9)),
             slab((2.5, 1.8, 0), (3.3, 2.6, 0.45)), slab((0.2, 3.0, 1.2), (1.4, 3.9, 1.5))]
    vs, fs, ss = [v], [f], [s]
    off = len(v)
    for b in boxes:
        vs.append(b.vertices); fs.append(b.faces + off); ss.append(np.ones(len(b.faces), bool)); off += len(b.vertices)
    return np.concatenate(vs), np.concatenate(fs).astype(np.int32), np.concatenate(ss)
