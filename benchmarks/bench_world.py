"""How rich the generated world is: what each panorama sees, room shapes and finishes, over many seeds.

Per seed (default config, dense and sparse): the spec, its meshes and the final preset's poses are made
as ``make scene`` makes them (with the installed CC0 library, if any), then every pose casts an
equirectangular grid of rays through trimesh's own Embree intersector (not the project's ray caster)
and weighs each hit by its pixel's solid angle (cos latitude). A hit counts as *objects* when the face's
class (``face_semantic``) is not architecture (wall, floor, ceiling, door, window, frame, skirting,
other structure, unlabelled); a miss (the sky through a window) counts as architecture.

Also per seed: rooms whose ``polygon`` is not a rectangle, rooms with a textured floor, wall and
ceiling (a material whose ``texture`` is recorded). With ``--write`` (``make bench-world``) the numbers
replace the ``world`` section of docs/performance.md.

    python benchmarks/bench_world.py [--seeds 0-11] [--no-cast] [--write] [--density dense]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from _perf import machine, table, write_section  # noqa: E402

#: classes that are the building, not what furnishes it
ARCHITECTURE = ("unlabelled", "wall", "floor", "ceiling", "door", "window", "frame", "skirting", "otherstructure")
#: equirectangular grid of the cast (width; height is half)
GRID_W = 128


def equirect_dirs(width: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit rays (H*W, 3) of an equirectangular grid in the OpenCV camera frame and their solid-angle weights."""
    h = width // 2
    x, y = np.meshgrid(np.arange(width), np.arange(h))
    lon = 2 * np.pi * ((x + 0.5) / width - 0.5)
    lat = np.pi * (0.5 - (y + 0.5) / h)
    rays = np.stack([np.cos(lat) * np.sin(lon), -np.sin(lat), np.cos(lat) * np.cos(lon)], axis=-1).reshape(-1, 3)
    w = np.cos(lat).reshape(-1)
    return rays, w / w.sum()


def object_share(mesh, c2w: np.ndarray, width: int = GRID_W) -> np.ndarray:
    """Per pose, the solid-angle share of the panorama whose first hit is not architecture."""
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    from lenscope.generator.semantics import semantic_id

    tm = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces, process=False)
    caster = RayMeshIntersector(tm)
    arch = np.isin(mesh.face_semantic, [semantic_id(n) for n in ARCHITECTURE])
    rays, w = equirect_dirs(width)
    out = []
    for pose in c2w:
        d = rays @ pose[:3, :3].T
        o = np.broadcast_to(pose[:3, 3], d.shape)
        tri = caster.intersects_first(o, d)
        hit_object = (tri >= 0) & ~arch[np.maximum(tri, 0)]
        out.append(float(w[hit_object].sum()))
    return np.asarray(out)


def textured(spec, room, slot: str) -> bool:
    """Whether the room's ``slot`` material records a texture (photo or procedural)."""
    mid = (room.materials or {}).get(slot)
    return mid is not None and spec.materials[mid].texture is not None


def measure(seed: int, density: str, cast: bool) -> dict:
    """One seed's numbers (see the module docstring)."""
    from lenscope.generator.asset_furniture import resolve_library
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.meshes import build_meshes
    from lenscope.generator.poses import PoseConfig, place_poses
    from lenscope.generator.seeding import stage_rng
    from lenscope.generator.spec import generate_spec
    from lenscope.generator.textures import scene_textures

    config = SceneConfig(density=density)
    library = resolve_library(config.assets)
    t0 = time.perf_counter()
    spec = generate_spec(seed, config, library=library, textures=scene_textures(None, library))
    mesh = build_meshes(spec, library=library)
    rooms = spec.rooms
    row = {"seed": seed, "density": density, "kind": spec.building.kind,
           "rooms": len(rooms), "objects": len(spec.objects), "faces": mesh.n_faces,
           "non_rect": sum(not r.is_rectangle for r in rooms),
           "floor_tex": sum(textured(spec, r, "floor") for r in rooms),
           "wall_tex": sum(textured(spec, r, "wall") for r in rooms),
           "ceiling_tex": sum(textured(spec, r, "ceiling") for r in rooms), "share": None, "poses": 0}
    if cast:
        c2w = place_poses(spec, mesh, PoseConfig(), stage_rng(seed, "poses"))
        shares = object_share(mesh, c2w)
        row["share"], row["poses"] = float(shares.mean()), int(len(c2w))
    row["seconds"] = time.perf_counter() - t0
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-11")
    ap.add_argument("--density", choices=("dense", "sparse", "both"), default="both")
    ap.add_argument("--no-cast", action="store_true", help="skip the panorama casts (room shapes and finishes only)")
    ap.add_argument("--write", action="store_true", help="write the numbers into docs/performance.md (make bench-world)")
    args = ap.parse_args()
    from lenscope.generator.farm import parse_seeds

    seeds = parse_seeds(args.seeds)
    densities = ("dense", "sparse") if args.density == "both" else (args.density,)
    rows = []
    for density in densities:
        for seed in seeds:
            r = measure(seed, density, not args.no_cast)
            rows.append(r)
            share = "-" if r["share"] is None else f"{r['share']:.1%}"
            print(f"{density} seed {seed} ({r['kind']}): {r['rooms']} rooms, {r['objects']} objects, objects "
                  f"{share} of the sphere over {r['poses']} poses; non-rectangular {r['non_rect']}; textured floors "
                  f"{r['floor_tex']}, walls {r['wall_tex']}, ceilings {r['ceiling_tex']} ({r['seconds']:.1f} s)",
                  flush=True)
    summary = []
    for density in densities:
        rs = [r for r in rows if r["density"] == density]
        n_rooms = sum(r["rooms"] for r in rs)
        shares = [r["share"] for r in rs if r["share"] is not None]
        poses = sum(r["poses"] for r in rs)
        # the mean over poses and seeds: every pose counts once
        mean = (sum(r["share"] * r["poses"] for r in rs if r["share"] is not None) / poses) if poses else None
        summary.append([density, len(rs), n_rooms, "-" if mean is None else f"{mean:.1%}",
                        "-" if not shares else f"{min(shares):.1%}-{max(shares):.1%}",
                        f"{sum(r['non_rect'] for r in rs) / n_rooms:.0%}",
                        f"{sum(r['floor_tex'] for r in rs) / n_rooms:.0%}",
                        f"{sum(r['wall_tex'] for r in rs) / n_rooms:.0%}",
                        f"{sum(r['ceiling_tex'] for r in rs) / n_rooms:.0%}"])
        print(summary[-1])
    if not args.write:
        return 0
    body = (f"Machine: {machine()}. Default config, seeds {args.seeds}, the installed CC0 library; poses of the "
            f"final preset (1.5 per m² of free floor). Each pose casts a {GRID_W}x{GRID_W // 2} equirectangular "
            "grid through trimesh's Embree intersector; `objects` is the solid-angle share of first hits that are "
            "not architecture (wall, floor, ceiling, door, window, frame, skirting, other structure; sky "
            "included), the mean over all poses of all seeds, then the range of the per-seed means. Targets "
            "for dense scenes: objects at least 25%, non-rectangular rooms at least 30%, textured floors at "
            "least 50%, textured walls at least 33%.\n\n")
    body += table(["density", "seeds", "rooms", "objects", "per-seed range", "non-rectangular rooms",
                   "textured floors", "textured walls", "textured ceilings"], summary)
    body += "\n\nPer seed:\n\n" + table(
        ["density", "seed", "building", "rooms", "objects", "faces", "poses", "objects' share", "non-rect",
         "floor tex", "wall tex"],
        [[r["density"], r["seed"], r["kind"], r["rooms"], r["objects"], r["faces"], r["poses"],
          "-" if r["share"] is None else f"{r['share']:.1%}", r["non_rect"], r["floor_tex"], r["wall_tex"]]
         for r in rows])
    write_section("world", "The generated world (bench_world)", body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
