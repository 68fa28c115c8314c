"""Layout invariants on many seeds and both densities, without Blender.

Walls closed (ray casts from inside every room always hit the scene), every room reachable through
doors, openings in shared / exterior walls, furniture inside its room, no interpenetration (on the
built meshes), doors not blocked and walkable paths between them, floor areas, object counts and
lights in their ranges.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy import ndimage
from shapely.geometry import MultiPoint, Polygon, box

from lenscope.generator import polygons as pg
from lenscope.generator.config import SceneConfig
from lenscope.generator.meshes import build_meshes, furniture_size, outline
from lenscope.generator.records import Opening, Room
from lenscope.generator.spec import generate_spec
from lenscope.generator.vocabulary import DENSITIES

pytestmark = [pytest.mark.slow]

SEEDS = range(10)


@pytest.fixture(scope="module")
def scenes():
    out = {}
    for density in DENSITIES:
        cfg = SceneConfig(density=density)
        for seed in SEEDS:
            spec = generate_spec(seed, cfg)
            out[(seed, density)] = (spec, build_meshes(spec))
    return out


def _object_vertices(mesh, row: int) -> np.ndarray:
    o = mesh.objects[row]
    faces = mesh.faces[o["face_start"]:o["face_start"] + o["face_count"]]
    return mesh.vertices[np.unique(faces)]


def _furniture_rows(mesh) -> dict[int, int]:
    """spec object id -> object-table row."""
    return {int(o["name"].split("_", 1)[0][3:]): i for i, o in enumerate(mesh.objects) if o["name"].startswith("obj")}


def test_rooms_tile_the_footprint_with_realistic_sizes(scenes):
    cfg = SceneConfig()
    counts = set()
    for (seed, density), (spec, _mesh) in scenes.items():
        doc = spec.to_dict()
        rooms = doc["rooms"]
        counts.add(len(rooms))
        office = spec.building.kind == "office"
        assert 1 <= len(rooms) <= (24 if office else 6)
        t = spec.building.wall_thickness
        assert cfg.wall_thickness[0] <= t <= cfg.wall_thickness[1]
        fp = spec.building.footprint
        cell_area = 0.0
        for r in rooms:
            x0, y0, x1, y1 = r["rect"]
            lo, hi, amin, amax = cfg.room_sizes[r["type"]]
            w, h = x1 - x0, y1 - y0
            poly = Polygon(r["polygon"])
            assert poly.is_valid and poly.bounds == pytest.approx((x0, y0, x1, y1))
            if not (office and r["type"] == "corridor"):  # an office corridor runs the floor's length
                assert lo - 1e-6 <= min(w, h) and max(w, h) <= hi + 1e-6, (seed, r)
                assert amin * 0.85 <= poly.area <= amax * 1.15, (seed, r)
            assert cfg.ceiling_height[0] <= r["height"] <= cfg.ceiling_height[1]
            cell_area += Polygon(outline(Room.from_dict(r), t / 2)).area  # up to the wall centre lines
            for other in rooms:
                if other["id"] != r["id"]:
                    assert poly.intersection(Polygon(other["polygon"])).area < 1e-9
        full = (fp[2] - fp[0]) * (fp[3] - fp[1])
        if any(not pg.is_rectilinear(r["polygon"]) for r in rooms):  # an angled wall leaves a void behind it
            assert cell_area < full
        else:
            assert cell_area == pytest.approx(full, rel=1e-6)
    assert len(counts) >= 4, f"room counts barely vary: {counts}"


def test_every_room_reachable_through_openings(scenes):
    for (seed, _d), (spec, _mesh) in scenes.items():
        doc = spec.to_dict()
        n = len(doc["rooms"])
        adj = {i: set() for i in range(n)}
        for o in doc["openings"]:
            a, b = o["rooms"]
            if o["kind"] in ("door", "portal") and b != -1:
                assert a >= 0 and b >= 0
                adj[a].add(b)
                adj[b].add(a)
        seen, todo = {0}, [0]
        while todo:
            for j in adj[todo.pop()]:
                if j not in seen:
                    seen.add(j)
                    todo.append(j)
        assert seen == set(range(n)), f"seed {seed}: rooms {set(range(n)) - seen} unreachable"


def test_openings_lie_in_shared_or_exterior_walls(scenes):
    for (seed, _d), (spec, _mesh) in scenes.items():
        doc = spec.to_dict()
        t = spec.building.wall_thickness
        fp = spec.building.footprint
        for o in doc["openings"]:
            ax = 0 if o["axis"] == "x" else 1
            for rid in o["rooms"]:
                if rid < 0:
                    continue
                walls = Room.from_dict(doc["rooms"][rid]).walls()
                # a face of the room on the opening's wall line, holding the whole opening
                assert any(w.axis == o["axis"] and abs(w.coord - w.inward * t / 2 - o["coord"]) < 1e-5
                           and w.lo - 1e-6 <= o["from"] < o["to"] <= w.hi + 1e-6 for w in walls), (seed, o)
            if o["rooms"][1] == -1:  # windows and the front door: in an outer wall
                assert any(abs(o["coord"] - fp[k]) < 1e-6 for k in ((0, 2) if ax == 0 else (1, 3)))
            if o["kind"] == "window":
                assert o["rooms"][1] == -1
                assert 0 < o["sill"] < o["top"] < doc["rooms"][o["rooms"][0]]["height"]
            elif o["kind"] == "portal" and o["top"] == doc["rooms"][o["rooms"][0]]["height"]:
                kinds = {doc["rooms"][k]["type"] for k in o["rooms"]}
                assert kinds == {"living_room", "kitchen"}, (seed, o)  # open plan only
            else:
                assert o["sill"] == 0.0 and o["top"] < doc["rooms"][o["rooms"][0]]["height"] - 0.1


def _inside_points(r: dict) -> list[tuple[float, float]]:
    """A few points well inside a room's polygon (its bounding-box centre may lie outside an L)."""
    poly = Polygon(r["polygon"])
    core = poly.buffer(-0.3, join_style="mitre")
    pts = [core.representative_point().coords[0]]
    x0, y0, x1, y1 = r["rect"]
    for fx, fy in ((0.5, 0.5), (0.25, 0.25), (0.75, 0.75), (0.25, 0.75), (0.75, 0.25)):
        p = (x0 + fx * (x1 - x0), y0 + fy * (y1 - y0))
        if core.contains(Polygon([(p[0] - 1e-3, p[1] - 1e-3), (p[0] + 1e-3, p[1] - 1e-3), (p[0], p[1] + 1e-3)])):
            pts.append(p)
    return pts


def test_walls_closed_for_ray_casting(scenes):
    """From inside every room, every ray hits the scene; what lies beyond a window is seen only
    through glass (the first hit outside the building is never a solid face)."""
    rng = np.random.default_rng(0)
    dirs = rng.normal(size=(1500, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for (seed, density), (spec, mesh) in scenes.items():
        doc = spec.to_dict()
        if density != "dense":
            continue
        tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        t = spec.building.wall_thickness
        fp = np.array(spec.building.footprint)
        for r in doc["rooms"]:
            for (px, py), z in [(p, z) for p in _inside_points(r)[:3] for z in (0.25, 1.4, r["height"] - 0.2)]:
                origin = np.array([px, py, z])
                origins = np.repeat(origin[None], len(dirs), axis=0)
                tri = tm.ray.intersects_first(origins, dirs)
                assert (tri >= 0).all(), f"seed {seed} room {r['id']}: {(tri < 0).sum()} rays escape"
                locs, idx_ray, idx_tri = tm.ray.intersects_location(origins, dirs, multiple_hits=False)
                outside = ((locs[:, 0] < fp[0] - t) | (locs[:, 0] > fp[2] + t) | (locs[:, 1] < fp[1] - t)
                           | (locs[:, 1] > fp[3] + t))
                assert not outside.any(), f"seed {seed}: first hits outside the building"


def test_furniture_inside_its_room(scenes):
    for (seed, _d), (spec, mesh) in scenes.items():
        doc = spec.to_dict()
        rows = _furniture_rows(mesh)
        assert sorted(rows) == [o["id"] for o in doc["objects"]]
        for ob in doc["objects"]:
            r = doc["rooms"][ob["room"]]
            v = _object_vertices(mesh, rows[ob["id"]])
            eps = 1e-6
            hull = MultiPoint(v[:, :2]).convex_hull
            assert Polygon(r["polygon"]).buffer(eps, join_style="mitre").contains(hull), (seed, ob["category"])
            assert (v[:, 2] >= r["floor_z"] - eps).all() and (v[:, 2] <= r["floor_z"] + r["height"] + eps).all()


def test_no_interpenetration_on_meshes(scenes):
    """Pairs of objects whose height ranges overlap have disjoint plan hulls (parent/child exempt);
    no furniture reaches into a door leaf."""
    for (seed, _d), (spec, mesh) in scenes.items():
        doc = spec.to_dict()
        rows = _furniture_rows(mesh)
        info = []
        for ob in doc["objects"]:
            v = _object_vertices(mesh, rows[ob["id"]])
            info.append((ob, MultiPoint(v[:, :2]).convex_hull, v[:, 2].min(), v[:, 2].max()))
        leaves = [i for i, o in enumerate(mesh.objects) if o["category"] == "door_leaf"]
        for row in leaves:
            v = _object_vertices(mesh, row)
            info.append(({"id": -1 - row, "parent": None, "room": -1, "category": "door_leaf"},
                         MultiPoint(v[:, :2]).convex_hull, v[:, 2].min(), v[:, 2].max()))
        for i in range(len(info)):
            a, ha, za0, za1 = info[i]
            for j in range(i + 1, len(info)):
                b, hb, zb0, zb1 = info[j]
                if a.get("parent") == b["id"] or b.get("parent") == a["id"]:
                    continue
                if min(za1, zb1) - max(za0, zb0) <= 1e-6:
                    continue
                overlap = ha.intersection(hb).area
                assert overlap < 1e-6, f"seed {seed}: {a['category']} {a['id']} and {b['category']} {b['id']} overlap"


def test_doors_clear_and_paths_walkable(scenes):
    """The 0.9 m in front of every door is free of floor furniture, and all doors of a room are joined
    by free floor wide enough for a person (0.4 m)."""
    cfg = SceneConfig()
    res = 0.05
    radius = 0.2
    for (seed, _d), (spec, mesh) in scenes.items():
        doc = spec.to_dict()
        rows = _furniture_rows(mesh)
        t = spec.building.wall_thickness
        blockers = []
        for ob in doc["objects"]:
            v = _object_vertices(mesh, rows[ob["id"]])
            if v[:, 2].min() < 1.0 and v[:, 2].max() - v[:, 2].min() >= 0.03:  # rugs do not block
                blockers.append(MultiPoint(v[:, :2]).convex_hull)
        fp = spec.building.footprint
        nx, ny = int(np.ceil((fp[2] - fp[0]) / res)), int(np.ceil((fp[3] - fp[1]) / res))
        xs = fp[0] + (np.arange(nx) + 0.5) * res
        ys = fp[1] + (np.arange(ny) + 0.5) * res
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        free = np.zeros((nx, ny), bool)
        from shapely import contains_xy

        for r in doc["rooms"]:
            free |= contains_xy(Polygon(r["polygon"]), X, Y)
        doors = [o for o in doc["openings"] if o["kind"] != "window"]
        for o in doors:
            a0, a1 = o["from"], o["to"]
            c0, c1 = o["coord"] - t / 2 - 0.01, o["coord"] + t / 2 + 0.01
            if o["axis"] == "x":
                free |= (X > c0) & (X < c1) & (Y > a0) & (Y < a1)
                zone = box(o["coord"] - t / 2 - cfg.door_clearance, a0, o["coord"] + t / 2 + cfg.door_clearance, a1)
            else:
                free |= (Y > c0) & (Y < c1) & (X > a0) & (X < a1)
                zone = box(a0, o["coord"] - t / 2 - cfg.door_clearance, a1, o["coord"] + t / 2 + cfg.door_clearance)
            for hull in blockers:
                assert hull.intersection(zone).area < 1e-6, f"seed {seed}: opening {o['id']} blocked"
        occ = np.zeros_like(free)
        for hull in blockers:
            x0, y0, x1, y1 = hull.bounds
            m = (X >= x0) & (X <= x1) & (Y >= y0) & (Y <= y1)
            if m.any():
                occ |= m & contains_xy(hull, X, Y)
        walk = free & ~occ
        k = int(np.ceil(radius / res))
        disk = np.hypot(*np.mgrid[-k:k + 1, -k:k + 1]) * res <= radius
        walk = ndimage.binary_erosion(walk, structure=disk)
        labels, _ = ndimage.label(walk)
        ids = set()
        for o in doors:
            mid = (o["from"] + o["to"]) / 2
            c = o["coord"]
            if o["rooms"][1] == -1:  # the front door: probe on the room's side of the outer wall
                room = Room.from_dict(doc["rooms"][o["rooms"][0]])
                c += (t / 2 + 0.3) * Opening.from_dict(o).side_of(room)
            px, py = (c, mid) if o["axis"] == "x" else (mid, c)
            i, j = int((px - fp[0]) / res), int((py - fp[1]) / res)
            ids.add(int(labels[i, j]))
        if doors:
            assert 0 not in ids and len(ids) == 1, f"seed {seed}: doors not joined by walkable floor ({ids})"


def test_object_counts_and_fill_by_density(scenes):
    per = {d: [] for d in DENSITIES}
    fill = {d: [] for d in DENSITIES}
    for (seed, density), (spec, _mesh) in scenes.items():
        doc = spec.to_dict()
        per[density].append(len(doc["objects"]))
        from lenscope.generator.furniture import REGISTRY

        for r in doc["rooms"]:
            area = Polygon(r["polygon"]).area
            cover = 0.0
            for ob in doc["objects"]:
                if ob["room"] == r["id"] and ob["parent"] is None and ob["position"][2] < 0.5:
                    sx, sy, _ = furniture_size(REGISTRY, ob["category"], ob["params"])
                    cover += sx * sy
            fill[density].append(cover / area)
    assert np.mean(per["dense"]) > 2.5 * np.mean(per["sparse"])
    assert max(per["sparse"]) <= 40 and max(per["dense"]) <= 400  # dense: furniture, clutter and all
    assert np.median(fill["dense"]) > 0.12 and max(fill["dense"]) < 0.75
    assert np.median(fill["sparse"]) < np.median(fill["dense"])
    assert np.mean(per["dense"]) >= 60


def test_lights_in_rooms_with_plausible_power(scenes):
    cfg = SceneConfig()
    for (seed, _d), (spec, _mesh) in scenes.items():
        doc = spec.to_dict()
        for r in doc["rooms"]:
            poly = Polygon(r["polygon"])
            area_lights = [li for li in doc["lights"] if li["kind"] == "area" and li["room"] == r["id"]
                           and li["object"] is None]
            assert area_lights, f"seed {seed}: room {r['id']} has no ceiling light"
            total = sum(li["power_w"] for li in area_lights)
            lo, hi = cfg.light_power_density
            assert lo - 1e-3 <= total / poly.area <= hi + 1e-3
            for li in area_lights:
                x, y, z = li["position"]
                # at the ceiling, or hung just below a beam of a coffered ceiling
                low = min([r["height"] - 0.05] + [st["box"][2] - 0.02 for st in r.get("structures", [])])
                high = r["height"] + (r["slope"]["rise"] if r.get("slope") else 0.0)  # under a sloped ceiling
                assert poly.buffer(1e-6).contains(MultiPoint([(x, y)])) and low < z < high
        for li in doc["lights"]:
            assert 2700 <= li["temperature_k"] <= 6500
            assert abs(np.dot(li["color"], [0.2126, 0.7152, 0.0722]) - 1.0) < 1e-3
        env = doc["environment"]
        assert env["kind"] == "sky" and cfg.sun_elevation_deg[0] <= env["sun_elevation_deg"] <= cfg.sun_elevation_deg[1]


def test_plan_png_labels_and_poses(scenes, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    from lenscope.generator.plan_picture import draw_plan, plan_png_bytes, save_plan

    spec, _mesh = scenes[(3, "dense")]
    doc = spec.to_dict()
    path = tmp_path / "plan.png"
    save_plan(spec, path)
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 300 and img.std() > 0.05
    assert plan_png_bytes(spec) == path.read_bytes()  # no timestamps in the PNG
    r = doc["rooms"][0]
    c2w = np.eye(4)
    c2w[:3, 3] = [(r["rect"][0] + r["rect"][2]) / 2, (r["rect"][1] + r["rect"][3]) / 2, 1.5]
    ax = draw_plan(spec, poses=np.stack([c2w, c2w]))
    texts = [t.get_text() for t in ax.texts]
    assert any(r["type"].replace("_", " ") in t and "m²" in t for t in texts)
    assert any(doc["objects"][0]["category"].replace("_", " ") == t for t in texts)
    assert sum(1 for t in texts if t in ("0", "1")) == 2  # the two pose labels
    plt.close(ax.figure)
