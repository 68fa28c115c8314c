"""Seconds to generate a dense 4-room scene: spec + meshes (pure Python) and build + save in Blender,
with procedural furniture only and with the installed CC0 asset library (catalog furniture).

One core (BLAS/OpenMP threads pinned to 1 and Blender's build in a fresh worker process). Writes the
``scene`` section of docs/performance.md: times per seed and library, and the share of each scene's
pieces that come from the catalog. Target: at most 20 s in total.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import json  # noqa: E402
import resource  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from _perf import machine, table, write_section  # noqa: E402

SEEDS = (0, 1, 2)
#: dense scenes (default room count) whose catalog share is reported
SHARE_SEEDS = tuple(range(60, 66))


def catalog_shares(library) -> list[list[object]]:
    """Per seed of SHARE_SEEDS: rooms, pieces, catalog pieces and their share (default dense config)."""
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.spec import generate_spec

    rows = []
    for seed in SHARE_SEEDS:
        spec = generate_spec(seed, SceneConfig(density="dense"), library=library)
        n, k = len(spec.objects), sum(ob.is_catalog for ob in spec.objects)
        rows.append([seed, len(spec.rooms), n, k, f"{k / n:.0%}"])
        print(rows[-1], flush=True)
    return rows


def main() -> int:
    from lenscope.generator.assets import default_library
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.meshes import build_meshes
    from lenscope.generator.plan_picture import save_plan
    from lenscope.generator.spec import generate_spec

    cfg = SceneConfig(density="dense", rooms=(4, 4))
    installed = default_library()
    generate_spec(999, cfg)  # warm imports (colour-science, shapely, the furniture library)
    rows = []
    worker = Path(__file__).resolve().parent.parent / "generator" / "blender" / "worker.py"
    runs = [(seed, None) for seed in SEEDS] + ([(seed, installed) for seed in SEEDS] if installed else [])
    for seed, library in runs:
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            c0 = time.process_time()
            t0 = time.perf_counter()
            spec = generate_spec(seed, cfg, library=library)
            t1, c1 = time.perf_counter(), time.process_time()
            mesh = build_meshes(spec, library=library)
            t2, c2 = time.perf_counter(), time.process_time()
            spec.save(tmp / "scene.json")
            mesh.save(tmp / "mesh.npz")
            t3, c3 = time.perf_counter(), time.process_time()
            save_plan(spec, tmp / "plan.png")
            t4, c4 = time.perf_counter(), time.process_time()
            blender = blender_cpu = float("nan")
            if worker.exists():
                job = {"kind": "build", "spec": str(tmp / "scene.json"), "mesh": str(tmp / "mesh.npz"),
                       "out": str(tmp / "scene.blend"), "texture_root": None, "exposure": True,
                       "asset_root": None if library is None else str(library.root),
                       "result": str(tmp / "build.json")}
                (tmp / "job.json").write_text(json.dumps(job))
                ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                tb = time.perf_counter()
                proc = subprocess.run([sys.executable, "-m", "lenscope.generator.blender.worker", str(tmp / "job.json")],
                                      env=dict(os.environ), capture_output=True, text=True, timeout=600)
                ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                if proc.returncode == 0 and (tmp / "scene.blend").exists():
                    blender = time.perf_counter() - tb
                    blender_cpu = (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime)
                else:
                    print(f"blender build failed: {proc.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
            wall = (t4 - t0) + (blender if blender == blender else 0.0)
            cpu = (c4 - c0) + (blender_cpu if blender_cpu == blender_cpu else 0.0)
            catalog = sum(ob.is_catalog for ob in spec.objects)
            rows.append([seed, "catalog" if library is not None else "procedural", len(spec.objects),
                         f"{catalog} ({catalog / len(spec.objects):.0%})", mesh.n_faces,
                         f"{(tmp / 'mesh.npz').stat().st_size / 1e6:.1f}", f"{t1 - t0:.2f} ({c1 - c0:.2f})",
                         f"{t2 - t1:.2f} ({c2 - c1:.2f})", f"{t3 - t2:.2f} ({c3 - c2:.2f})",
                         f"{t4 - t3:.2f} ({c4 - c3:.2f})", f"{blender:.2f} ({blender_cpu:.2f})",
                         f"{wall:.2f} ({cpu:.2f})"])
            print(rows[-1], flush=True)
    body = (f"Machine: {machine()}, no GPU; one core (BLAS threads 1), Blender build in a fresh worker process "
            f"(process start and `import bpy` included). Dense 4-room scenes, seeds {', '.join(map(str, SEEDS))}, "
            "with procedural furniture only (`assets = \"none\"`) and with the installed CC0 asset library "
            "(`catalog`, asset_share 0.8). Target: spec + meshes + Blender build and save at most 20 s. Cells: wall "
            "seconds (CPU seconds); the machine is shared, so wall time includes waiting for a core. `meshes` "
            "reuses the furniture parts built while placing (cached per category and params); from a reloaded "
            "scene.json in a fresh process build_meshes costs about 0.2 s CPU more. `catalog` counts the pieces "
            "drawn from the asset library.\n\n")
    body += table(["seed", "furniture", "objects", "catalog", "faces", "mesh.npz MB", "spec s", "meshes s",
                   "save json+npz s", "plan.png s", "blender build+save s", "total s"], rows)
    if installed is not None:
        body += (f"\n\nCatalog share of dense scenes (default config, 1-6 rooms), seeds {SHARE_SEEDS[0]}-"
                 f"{SHARE_SEEDS[-1]}, with the installed library:\n\n")
        body += table(["seed", "rooms", "pieces", "catalog pieces", "share"], catalog_shares(installed))
        body += ("\n\nThe share follows the rooms: the catalog has no kitchen counters, wall cabinets, wall shelves, "
                 "pictures or curtains, so a kitchen draws fewer of its pieces from it than a living room or an "
                 "office; each covered piece is a catalog one with probability 0.8.")
    write_section("scene", "Scene generation (bench_scene)", body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
