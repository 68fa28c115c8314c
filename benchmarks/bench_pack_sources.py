"""First-generation tuples: how many views come from the pinhole packs, and how many are still finer than their source.

A first-generation scene is made as ``make scene GENERATION=1 PRESET=preview`` makes it (one room,
``configs/scene_one_room.toml``) unless ``--scene`` names one. The tuple engine draws Algorithm-1
tuples (``direct_tuples = 0``: manifold views) from its shard with the default ``pack_sources`` and
with it off, the same seeds. Per run: the share of views resampled from a pinhole render (the log's
``source: "pack"``), the share of draws lowered by the source-resolution floor, and the mean px/deg
of the rectilinear views. Writes the ``pack_sources`` section of docs/performance.md with ``--write``.

    python benchmarks/bench_pack_sources.py [--scene DIR] [--tuples 64] [--write]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from _perf import machine, table, write_section

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "scene_one_room.toml"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=None, help="a rendered first-generation scene folder")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tuples", type=int, default=64)
    ap.add_argument("--write", action="store_true", help="write docs/performance.md (make bench-pack-sources)")
    args = ap.parse_args()
    from lenscope.camera_models import camera_from_dict
    from lenscope.camera_models.manifold import angular_resolution
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.pipeline import make_scene
    from lenscope.shards.reader import ShardReader
    from lenscope.shards.writer import write_shard
    from lenscope.train.engine import buckets as bk
    from lenscope.train.engine.tuples import TupleConfig, make_tuple

    rows = []
    with tempfile.TemporaryDirectory(prefix="lenscope-packs-") as tmp:
        scene_dir = Path(args.scene) if args.scene else make_scene(
            args.seed, preset="preview", out=tmp, generation=1, config=SceneConfig.from_file(CONFIG), show=True)
        write_shard([scene_dir], Path(tmp) / "s.tar")
        reader = ShardReader(Path(tmp) / "s.tar")
        scene = reader.scenes()[0]
        pano = reader.metadata(scene)["width"] / 360.0
        packs = [angular_resolution(camera_from_dict(v["camera"])) for v in reader.views(scene) if v["kind"] == "pinhole"]
        buckets = bk.buckets(518)
        for name, cfg in (("panorama only", TupleConfig(pack_sources=False)), ("pack sources", TupleConfig())):
            n = pack = floored = 0
            ppd = []
            for t in range(args.tuples):
                rec = make_tuple(reader, scene, np.random.default_rng([args.seed, t]), cfg, K=2,
                                 bucket=buckets[t % len(buckets)])[1]
                for v in rec["views"]:
                    if v["source"] == "fallback":
                        continue
                    n += 1
                    pack += v["source"] == "pack"
                    floored += v["resolution_floor"] is not None
                    if v["model"] in ("pinhole", "opencv"):
                        ppd.append(v["width"] / max(1e-9, v["fov_deg"]))
            rows.append([name, n, f"{pack / max(1, n):.1%}", f"{floored / max(1, n):.1%}",
                         f"{np.mean(ppd):.2f}" if ppd else "-"])
            print(rows[-1], flush=True)
    if args.write:
        body = (f"Machine: {machine()}. A first-generation `preview` scene (seed {args.seed}, one room): panoramas "
                f"at {pano:.2f} px/deg, pinhole renders at {min(packs):.1f}-{max(packs):.1f} px/deg. {args.tuples} "
                "Algorithm-1 tuples of K = 2 at 518 px buckets per run, the same seeds. `from a pack`: views "
                "resampled from a pinhole render (`source: \"pack\"`); `floored`: draws lowered by the "
                "source-resolution floor; `px per FoV degree`: the mean width / FoV of the rectilinear views.\n\n")
        body += table(["sources", "views", "from a pack", "floored", "px per FoV degree (rectilinear)"], rows)
        write_section("pack_sources", "First-generation pack sources (bench_pack_sources)", body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
