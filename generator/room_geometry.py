"""Plan geometry of non-rectangular rooms for furniture placement (world XY, metres, shapely)."""

from __future__ import annotations

from shapely.geometry import LineString, Polygon


def path_line(a, b, first_x: bool, interior: Polygon, half: float) -> LineString:
    """A rectilinear walking line from door point ``a`` to ``b`` (world XY) that stays in the room:
    an L (bend chosen by ``first_x``) in a rectangle; in an L- or U-shaped room the first of the Ls
    and the two-bend routes through a point of the room that keeps its band inside the polygon."""
    c1, c2 = (a[0], b[1]), (b[0], a[1])
    cands = [[a, c1, b], [a, c2, b]] if first_x else [[a, c2, b], [a, c1, b]]
    if interior.area < interior.envelope.area - 1e-9:
        p = interior.buffer(-half, join_style="mitre").representative_point() \
            if not interior.buffer(-half, join_style="mitre").is_empty else interior.representative_point()
        px, py = p.x, p.y
        cands += [[a, (a[0], py), (b[0], py), b], [a, (px, a[1]), (px, b[1]), b]]
        room = interior.buffer(1e-6, join_style="mitre")
        for pts in cands:
            line = LineString(pts)
            if line.length > 0 and room.contains(line.buffer(half * 0.5, cap_style="flat", join_style="mitre")):
                return line
    return LineString(cands[0])


def shrink(poly: Polygon, d: float) -> Polygon:
    """``poly`` shrunk by ``d`` metres (mitred: a rectilinear room stays rectilinear); the largest
    part if it falls apart."""
    out = poly.buffer(-d, join_style="mitre")
    if out.geom_type == "MultiPolygon":
        out = max(out.geoms, key=lambda g: g.area)
    return out
