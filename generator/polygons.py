"""Plan polygons of rooms: simple polygons in world XY (metres), counter-clockwise seen from above.

Rooms are rectilinear polygons (every edge parallel to x or y). Everything here is plain Python and
numpy (the spec side never needs shapely for it): the canonical vertex order, orientation, area,
point-in-polygon, corner convexity and an ear-clipping triangulation.

Canonical order: counter-clockwise, starting at the lowest vertex (smallest y, then smallest x), no
repeated closing vertex and no collinear vertices. For a rectangle that is (x0, y0), (x1, y0),
(x1, y1), (x0, y1): its edges run south, east, north, west.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

EPS = 1e-9

Point = tuple[float, float]


def signed_area(poly: Sequence[Sequence[float]]) -> float:
    """Shoelace area, positive for counter-clockwise polygons, square metres."""
    n = len(poly)
    return 0.5 * sum(poly[i][0] * poly[(i + 1) % n][1] - poly[(i + 1) % n][0] * poly[i][1] for i in range(n))


def rect_polygon(rect: Sequence[float]) -> list[Point]:
    """The canonical polygon of an axis-aligned rectangle (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = (float(v) for v in rect)
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def bounds(poly: Sequence[Sequence[float]]) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1) bounding box."""
    xs = [p[0] for p in poly]
    ys = [p[1] for p in poly]
    return (min(xs), min(ys), max(xs), max(ys))


def _cross(o: Sequence[float], a: Sequence[float], b: Sequence[float]) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def canonical(poly: Sequence[Sequence[float]], nd: int = 6) -> list[Point]:
    """Rounded to ``nd`` decimals, counter-clockwise, without repeated or collinear vertices,
    starting at the lowest (then leftmost) vertex."""
    pts = [(round(float(p[0]), nd) + 0.0, round(float(p[1]), nd) + 0.0) for p in poly]
    if len(pts) > 1 and pts[0] == pts[-1]:
        pts = pts[:-1]
    dedup: list[Point] = []
    for p in pts:
        if not dedup or p != dedup[-1]:
            dedup.append(p)
    if len(dedup) > 1 and dedup[0] == dedup[-1]:
        dedup.pop()
    changed = True
    while changed and len(dedup) > 3:
        changed = False
        for i in range(len(dedup)):
            a, b, c = dedup[i - 1], dedup[i], dedup[(i + 1) % len(dedup)]
            if abs(_cross(a, b, c)) < 1e-10:
                del dedup[i]
                changed = True
                break
    if signed_area(dedup) < 0:
        dedup.reverse()
    k = min(range(len(dedup)), key=lambda i: (dedup[i][1], dedup[i][0]))
    return dedup[k:] + dedup[:k]


def is_ccw(poly: Sequence[Sequence[float]]) -> bool:
    """True when the polygon winds counter-clockwise (seen from above, +Z)."""
    return signed_area(poly) > 0


def is_rectilinear(poly: Sequence[Sequence[float]], allow_diagonal: bool = False) -> bool:
    """Every edge parallel to x or y (``allow_diagonal``: or at 45 degrees)."""
    n = len(poly)
    for i in range(n):
        dx = poly[(i + 1) % n][0] - poly[i][0]
        dy = poly[(i + 1) % n][1] - poly[i][1]
        if abs(dx) > 1e-6 and abs(dy) > 1e-6 and not (allow_diagonal and abs(abs(dx) - abs(dy)) < 1e-6):
            return False
    return True


def _segments_cross(p1, p2, p3, p4) -> bool:
    """Proper or touching intersection of segments p1p2 and p3p4."""
    d1, d2 = _cross(p3, p4, p1), _cross(p3, p4, p2)
    d3, d4 = _cross(p1, p2, p3), _cross(p1, p2, p4)
    if ((d1 > EPS and d2 < -EPS) or (d1 < -EPS and d2 > EPS)) and ((d3 > EPS and d4 < -EPS) or (d3 < -EPS and d4 > EPS)):
        return True

    def on(a, b, c) -> bool:
        return abs(_cross(a, b, c)) <= EPS and min(a[0], b[0]) - EPS <= c[0] <= max(a[0], b[0]) + EPS \
            and min(a[1], b[1]) - EPS <= c[1] <= max(a[1], b[1]) + EPS

    return on(p3, p4, p1) or on(p3, p4, p2) or on(p1, p2, p3) or on(p1, p2, p4)


def is_simple(poly: Sequence[Sequence[float]]) -> bool:
    """No two non-adjacent edges meet, at least 3 vertices and a non-zero area."""
    n = len(poly)
    if n < 3 or abs(signed_area(poly)) < EPS:
        return False
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        for j in range(i + 1, n):
            if j == i or (j + 1) % n == i or j == (i + 1) % n:
                continue
            if _segments_cross(a, b, poly[j], poly[(j + 1) % n]):
                return False
    return True


def contains(poly: Sequence[Sequence[float]], x: float, y: float) -> bool:
    """Point in polygon (even-odd rule; points on the boundary may go either way)."""
    inside = False
    n = len(poly)
    for i in range(n):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            xi = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if x < xi:
                inside = not inside
    return inside


def contains_xy(poly: Sequence[Sequence[float]], x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Vectorised :func:`contains` over arrays of points."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    inside = np.zeros(x.shape, dtype=bool)
    n = len(poly)
    for i in range(n):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % n]
        if y1 == y2:
            continue
        crosses = (y1 > y) != (y2 > y)
        xi = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
        inside ^= crosses & (x < xi)
    return inside


def convex_corners(poly: Sequence[Sequence[float]]) -> list[bool]:
    """Per vertex of a counter-clockwise polygon: True where the interior angle is below 180 degrees."""
    n = len(poly)
    return [_cross(poly[i - 1], poly[i], poly[(i + 1) % n]) > 0 for i in range(n)]


def triangulate(poly: Sequence[Sequence[float]]) -> np.ndarray:
    """Ear-clipping triangulation of a simple counter-clockwise polygon: (n - 2, 3) vertex indices,
    each triangle counter-clockwise. Deterministic (the first ear in vertex order is cut)."""
    idx = list(range(len(poly)))
    tris: list[list[int]] = []
    guard = 0
    while len(idx) > 3 and guard < 10000:
        guard += 1
        m = len(idx)
        for k in range(m):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % m]
            a, b, c = poly[i0], poly[i1], poly[i2]
            if _cross(a, b, c) <= EPS:
                continue
            if any(_in_triangle(poly[j], a, b, c) for j in idx if j not in (i0, i1, i2)):
                continue
            tris.append([i0, i1, i2])
            del idx[k]
            break
        else:  # numerically degenerate remainder: fan it
            break
    for k in range(1, len(idx) - 1):
        tris.append([idx[0], idx[k], idx[k + 1]])
    return np.array(tris, dtype=np.int64).reshape(-1, 3)


def _in_triangle(p, a, b, c) -> bool:
    return _cross(a, b, p) >= -EPS and _cross(b, c, p) >= -EPS and _cross(c, a, p) >= -EPS


def edges(poly: Sequence[Sequence[float]]) -> list[tuple[Point, Point]]:
    """Consecutive (start, end) vertex pairs, the last closing the ring."""
    n = len(poly)
    return [(tuple(poly[i]), tuple(poly[(i + 1) % n])) for i in range(n)]


def subtract_intervals(lo: float, hi: float, cuts) -> list[tuple[float, float]]:
    """The parts of ``[lo, hi]`` outside every ``(c0, c1)`` of ``cuts``, in order (metres along a wall)."""
    segs = [(lo, hi)]
    for c0, c1 in sorted(cuts):
        nxt = []
        for a, b in segs:
            if c1 <= a or c0 >= b:
                nxt.append((a, b))
                continue
            if c0 > a:
                nxt.append((a, c0))
            if c1 < b:
                nxt.append((c1, b))
        segs = nxt
    return segs
