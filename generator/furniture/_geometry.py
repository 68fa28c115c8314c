"""Mesh primitives for the furniture library, in object-local metres (+Y front, +Z up).

Every helper returns a closed, consistently wound ``trimesh.Trimesh`` with outward normals, built
deterministically from its arguments (no randomness, no dependence on global state).
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

SECTIONS = 16  # circle resolution: a multiple of 4 so a circle's bounds are exactly its radius


def box(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float) -> trimesh.Trimesh:
    """Axis-aligned box spanning [x0, x1] x [y0, y1] x [z0, z1]."""
    if not (x1 > x0 and y1 > y0 and z1 > z0):
        raise ValueError(f"box: empty extent {(x0, x1, y0, y1, z0, z1)}")
    return trimesh.creation.box(bounds=[[x0, y0, z0], [x1, y1, z1]])


def cbox(cx: float, cy: float, z0: float, sx: float, sy: float, sz: float) -> trimesh.Trimesh:
    """Box of size (sx, sy, sz) centred at (cx, cy) in plan, standing on z0."""
    return box(cx - sx / 2, cx + sx / 2, cy - sy / 2, cy + sy / 2, z0, z0 + sz)


def cylinder(x: float, y: float, z0: float, z1: float, r: float, sections: int = SECTIONS) -> trimesh.Trimesh:
    """Vertical cylinder of radius r about (x, y) from z0 to z1."""
    if not (z1 > z0 and r > 0):
        raise ValueError(f"cylinder: bad extent z0={z0} z1={z1} r={r}")
    m = trimesh.creation.cylinder(radius=r, height=z1 - z0, sections=sections)
    m.apply_translation([x, y, (z0 + z1) / 2])
    return m


def rod(p0, p1, r: float, sections: int = 8) -> trimesh.Trimesh:
    """Cylinder of radius r between points p0 and p1 (tilted legs, rails, stems)."""
    return trimesh.creation.cylinder(radius=r, segment=np.array([p0, p1], dtype=float), sections=sections)


def _rounded_rect(a0: float, a1: float, b0: float, b1: float, r: float, seg: int) -> np.ndarray:
    """Counter-clockwise outline of a rectangle with rounded corners, (N, 2)."""
    r = min(r, (a1 - a0) / 2 * 0.999, (b1 - b0) / 2 * 0.999)
    if r <= 1e-9:
        return np.array([[a0, b0], [a1, b0], [a1, b1], [a0, b1]], dtype=float)
    pts = []
    corners = [(a1 - r, b0 + r, -math.pi / 2), (a1 - r, b1 - r, 0.0), (a0 + r, b1 - r, math.pi / 2),
               (a0 + r, b0 + r, math.pi)]
    for ca, cb, start in corners:
        for k in range(seg + 1):
            t = start + (math.pi / 2) * k / seg
            pts.append((ca + r * math.cos(t), cb + r * math.sin(t)))
    out = np.array(pts, dtype=float)
    # snap the extreme points exactly onto the rectangle so bounds are exact
    out[:, 0] = np.clip(out[:, 0], a0, a1)
    out[:, 1] = np.clip(out[:, 1], b0, b1)
    for i, (ca, cb, start) in enumerate(corners):
        base = i * (seg + 1)
        if start == -math.pi / 2:
            out[base, 1] = b0
            out[base + seg, 0] = a1
        elif start == 0.0:
            out[base, 0] = a1
            out[base + seg, 1] = b1
        elif start == math.pi / 2:
            out[base, 1] = b1
            out[base + seg, 0] = a0
        else:
            out[base, 0] = a0
            out[base + seg, 1] = b0
    return out


def prism(profile: np.ndarray, w0: float, w1: float, axis: str = "z") -> trimesh.Trimesh:
    """Extrude a convex counter-clockwise 2-D profile (N, 2) from w0 to w1 along ``axis``.

    The profile coordinates (a, b) are (x, y) for axis "z", (z, x) for axis "y" and (y, z) for
    axis "x" (cyclic permutations, so the winding stays outward).
    """
    p = np.asarray(profile, dtype=float)
    n = len(p)
    if n < 3 or not w1 > w0:
        raise ValueError(f"prism: need >= 3 profile points and w1 > w0, got n={n} w0={w0} w1={w1}")
    abw = np.vstack([np.column_stack([p, np.full(n, w0)]), np.column_stack([p, np.full(n, w1)])])
    faces = []
    for i in range(1, n - 1):
        faces.append((0, i + 1, i))
        faces.append((n, n + i, n + i + 1))
    for i in range(n):
        j = (i + 1) % n
        faces.append((i, j, n + j))
        faces.append((i, n + j, n + i))
    if axis == "z":
        xyz = abw
    elif axis == "y":
        xyz = abw[:, [1, 2, 0]]
    elif axis == "x":
        xyz = abw[:, [2, 0, 1]]
    else:
        raise ValueError(f"prism: axis must be x, y or z, got {axis!r}")
    return trimesh.Trimesh(vertices=xyz, faces=np.array(faces, dtype=np.int64), process=False)


def rounded_box(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float, r: float,
                axis: str = "y", seg: int = 3) -> trimesh.Trimesh:
    """Box with its edges parallel to ``axis`` rounded with radius r (cushions, mattresses, tops)."""
    if axis == "z":
        return prism(_rounded_rect(x0, x1, y0, y1, r, seg), z0, z1, "z")
    if axis == "y":
        return prism(_rounded_rect(z0, z1, x0, x1, r, seg), y0, y1, "y")
    if axis == "x":
        return prism(_rounded_rect(y0, y1, z0, z1, r, seg), x0, x1, "x")
    raise ValueError(f"rounded_box: axis must be x, y or z, got {axis!r}")


def lathe(profile, sections: int = SECTIONS) -> trimesh.Trimesh:
    """Surface of revolution about +Z of a (radius, z) profile that starts and ends on the axis."""
    return trimesh.creation.revolve(np.asarray(profile, dtype=float), sections=sections)


def frustum_shell(r0: float, r1: float, z0: float, z1: float, t: float, sections: int = SECTIONS) -> trimesh.Trimesh:
    """Thin conical shell (lamp shade) from radius r0 at z0 to r1 at z1, wall thickness t, open ends."""
    prof = [(r0 - t, z0), (r0, z0), (r1, z1), (r1 - t, z1), (r0 - t, z0)]
    return trimesh.creation.revolve(np.array(prof, dtype=float), sections=sections)


def rotate_z(mesh: trimesh.Trimesh, angle: float, about=(0.0, 0.0)) -> trimesh.Trimesh:
    """Rotate a mesh in place about the vertical axis through ``about`` (radians); returns it."""
    m = trimesh.transformations.rotation_matrix(angle, [0, 0, 1], [about[0], about[1], 0.0])
    mesh.apply_transform(m)
    return mesh


def merge(meshes) -> trimesh.Trimesh:
    """Concatenate meshes into one (order preserved)."""
    meshes = list(meshes)
    if len(meshes) == 1:
        return meshes[0]
    return trimesh.util.concatenate(meshes)
