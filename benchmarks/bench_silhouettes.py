"""Depth of tuple pixels against an independent cast, with and without the mixed-depth mask.

A dense furnished scene is made as ``make scene PRESET=preview`` makes it (768x384 panoramas,
Cycles) unless ``--scene`` names a rendered scene folder. The tuple engine draws tuples from its
shard twice with the same seeds: with the default ``mixed_depth`` tolerance and with it off (the
draws are the same; only the masks differ). Every valid pixel's depth is compared with the first hit
along the pixel's world ray, cast by trimesh's own Embree intersector on the scene's mesh. Each view's
rays are cast from its world pose (``world_c2w``). Target: at least 99.5% of the valid pixels
within 2 cm + 2% of the cast, at most 3% of the otherwise valid pixels masked as mixed.

    python benchmarks/bench_silhouettes.py [--seed 3] [--tuples 24] [--scene DIR] [--write]
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from _perf import machine, table, write_section


def view_errors(views: list[dict], caster) -> list[np.ndarray]:
    """Per view, |depth - cast| - (2 cm + 2% cast) of every valid pixel (<= 0: within); the rays are
    cast from the view's world pose (``world_c2w``)."""
    out = []
    for v in views:
        m = v["mask"]
        c2w = v["world_c2w"]
        d = v["rays"][m].astype(np.float64) @ c2w[:3, :3].T
        origin = c2w[:3, 3]
        hits, index_ray, _ = caster.intersects_location(np.broadcast_to(origin, d.shape), d, multiple_hits=False)
        exact = np.full(len(d), np.inf)
        exact[index_ray] = np.linalg.norm(hits - origin, axis=1)
        out.append(np.abs(v["depth"][m] - exact) - (0.02 + 0.02 * exact))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=3, help="scene seed (dense default config)")
    ap.add_argument("--tuples", type=int, default=24)
    ap.add_argument("--k", type=int, default=2, help="views per tuple")
    ap.add_argument("--tolerance", type=float, nargs=2, default=None, metavar=("M", "REL"),
                    help="mixed_depth tolerance to measure (default: TupleConfig's)")
    ap.add_argument("--scene", default=None, help="a rendered scene folder to use instead of making one")
    ap.add_argument("--write", action="store_true", help="write docs/performance.md (make bench-silhouettes)")
    args = ap.parse_args()
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    from lenscope.generator.meshes import SceneMesh
    from lenscope.generator.pipeline import make_scene
    from lenscope.shards.reader import ShardReader
    from lenscope.shards.writer import write_shard
    from lenscope.train.engine import buckets as bk
    from lenscope.train.engine.tuples import TupleConfig, make_tuple

    with tempfile.TemporaryDirectory(prefix="lenscope-silhouettes-") as tmp:
        scene_dir = Path(args.scene) if args.scene else make_scene(args.seed, preset="preview", out=tmp, show=True)
        write_shard([scene_dir], Path(tmp) / "s.tar")
        reader = ShardReader(Path(tmp) / "s.tar")
        scene = reader.scenes()[0]
        mesh = SceneMesh.load(scene_dir / "mesh.npz")
        caster = RayMeshIntersector(trimesh.Trimesh(mesh.vertices, mesh.faces, process=False))
        buckets = bk.buckets(518)
        on_cfg = TupleConfig() if args.tolerance is None else TupleConfig(mixed_depth=tuple(args.tolerance))
        rows, totals = [], {"on": [0, 0], "off": [0, 0]}
        masked = [0, 0]
        for n in range(args.tuples):
            bucket = buckets[n % len(buckets)]
            res = {}
            for name, cfg in (("on", on_cfg), ("off", replace(on_cfg, mixed_depth=None))):
                views, rec = make_tuple(reader, scene, np.random.default_rng([args.seed, n]), cfg, K=args.k, bucket=bucket)
                res[name] = (views, rec, view_errors(views, caster))
            for name in ("on", "off"):
                err = np.concatenate(res[name][2])
                totals[name][0] += int((err <= 0).sum())
                totals[name][1] += int(err.size)
            off_valid = sum(int(v["mask"].sum()) for v in res["off"][0])
            on_valid = sum(int(v["mask"].sum()) for v in res["on"][0])
            masked[0] += off_valid - on_valid
            masked[1] += off_valid
            rows.append([n, ("fallback: " if res["on"][1]["fallback"] else "") + ", ".join(v["model"] for v in res["on"][1]["views"]),
                         f"{np.mean(np.concatenate(res['off'][2]) <= 0):.2%}",
                         f"{np.mean(np.concatenate(res['on'][2]) <= 0):.2%}",
                         f"{(off_valid - on_valid) / max(1, off_valid):.2%}"])
            print(rows[-1], flush=True)
    within_off = totals["off"][0] / max(1, totals["off"][1])
    within_on = totals["on"][0] / max(1, totals["on"][1])
    share = masked[0] / max(1, masked[1])
    print(f"within 2 cm + 2%: {within_off:.2%} without the mixed-depth mask, {within_on:.2%} with it; "
          f"masked as mixed: {share:.2%} of the valid pixels")
    if args.write:
        body = (f"Machine: {machine()}. Seed {args.seed}, dense default config, `preview` preset (768x384 "
                f"panoramas); {len(rows)} tuples of K = {args.k} at 518 px buckets, default TupleConfig, the same draws "
                f"with the mixed-depth mask (`mixed_depth = {on_cfg.mixed_depth}`) and without it. `within`: the valid "
                "pixels whose depth is within 2 cm + 2% of the first hit along their world ray (trimesh's Embree "
                "intersector on mesh.npz). Targets: at least 99.5% within, at most 3% masked.\n\n")
        body += table(["", "within 2 cm + 2%", "valid pixels"],
                      [["without the mask", f"{within_off:.2%}", totals["off"][1]],
                       ["with the mask", f"{within_on:.2%}", totals["on"][1]]])
        body += f"\n\nMasked as mixed: {share:.2%} of the otherwise valid pixels.\n\nPer tuple:\n\n"
        body += table(["tuple", "cameras", "within, no mask", "within, mask", "masked"], rows)
        write_section("silhouettes", "Depth at silhouettes (bench_silhouettes)", body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
