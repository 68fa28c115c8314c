"""Shard benchmarks (`make bench-shards`): EXR compression, covisibility, write/read throughput, decode.

Runs on ONE core (the process pins itself with sched_setaffinity). Test data: real renders under
out/scenes/*/ when there are any, else synthetic 3072x1536 panoramas (ray-cast depth of a furnished
two-room space, Lambert-shaded HDR RGB with sensor noise; tests/fixtures/synthetic_scenes.py), written with
zstd EXRs (the shard's codec, so the writer copies them) and, for the re-encode row, a copy with zip EXRs.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from lenscope import scene_folder as sf

from _perf import machine, table, write_section

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "fixtures"))  # the synthetic test scenes


def _best(fn, repeat: int = 3, clock=time.perf_counter) -> float:
    """Best of ``repeat`` runs; ``clock=time.process_time`` measures CPU time (robust to a shared machine)."""
    times = []
    for _ in range(repeat):
        t = clock()
        fn()
        times.append(clock() - t)
    return min(times)


CPU = time.process_time


def _scene_dirs(work: Path, width: int, height: int, n_poses: int) -> tuple[list[Path], str]:
    real = sorted(p for p in (ROOT / "out" / "scenes").glob("*") if (p / sf.POSES).exists()
                  and (p / sf.RENDERS).exists()) if (ROOT / "out" / "scenes").exists() else []
    if real:
        return real[:2], f"real renders: {', '.join(p.name for p in real[:2])}"
    from synthetic_scenes import make_scene_dir

    t = time.perf_counter()
    d = make_scene_dir(work, "bench", width=width, height=height, n_poses=n_poses, seed=11, two_rooms=True,
                       exr_compression="zstd")
    print(f"synthetic scene {width}x{height} x {n_poses} poses in {time.perf_counter() - t:.1f} s", flush=True)
    return [d], f"synthetic {width}x{height} panoramas (tests/fixtures/synthetic_scenes.py, {n_poses} poses)"


def exr_table(scene_dir: Path) -> tuple[str, list[list]]:
    from lenscope.shards.exr import encode_exr, read_exr

    r = sorted((scene_dir / "renders").iterdir())[0]
    rgb = {k: v.astype(np.float16) for k, v in read_exr(r / "rgb.exr", ["R", "G", "B"]).items()}
    depth = {"Z": read_exr(r / "depth.exr", ["Z"])["Z"].astype(np.float32)}
    rows = []
    for name, ch in (("rgb half", rgb), ("depth float32", depth)):
        raw = sum(v.nbytes for v in ch.values())
        for comp in ("none", "zip", "piz", "zstd", "htj2k"):
            enc_s = _best(lambda: encode_exr(ch, comp), 2, CPU)
            data = encode_exr(ch, comp)
            dec_s = _best(lambda: read_exr(data), 3, CPU)
            back = read_exr(data)
            lossless = all(np.array_equal(back[k], ch[k]) for k in ch)
            rows.append([name, comp, f"{len(data) / 1e6:.2f}", f"{raw / len(data):.2f}", f"{enc_s * 1e3:.0f}",
                         f"{dec_s * 1e3:.0f}", "yes" if lossless else "NO"])
            print(rows[-1], flush=True)
    return table(["image", "compression", "MB", "ratio", "encode ms", "decode ms", "lossless"], rows), rows


def covisibility_timing() -> list[list]:
    from lenscope.shards.covisibility import offline_covisibility

    from synthetic_scenes import _free_centres, rooms_mesh

    mesh = rooms_mesh(8.0, 4.0, 2.6, wall_x=4.0, door=1.2, furniture=True)
    rows = []
    for k in (25, 100, 200):
        rng = np.random.default_rng(k)
        centres = _free_centres(rng, k, 8.0, 4.0, 4.0, [])
        offline_covisibility(*mesh, centres[:4])
        s = _best(lambda: offline_covisibility(*mesh, centres), 3, CPU)
        rows.append([k, 96, f"{k * (k - 1) * 96 + k * 96:,}", f"{s:.3f}"])
        print(rows[-1], flush=True)
    return rows


def raw_copy_write(src: Path, dst: Path) -> None:
    with open(src, "rb") as f, open(dst, "wb") as g:
        while block := f.read(1 << 22):
            g.write(block)
        g.flush()
        os.fsync(g.fileno())


def recompressed_copy(scene_dirs: list[Path], work: Path, compression: str) -> list[Path]:
    """Copies of the scene directories whose EXRs are re-written with ``compression`` (same arrays)."""
    import shutil

    from lenscope.shards.exr import read_exr, write_exr

    out = []
    for d in scene_dirs:
        dst = work / compression / d.name
        shutil.copytree(d, dst)
        for exr in sorted(dst.glob("renders/*/*.exr")):
            write_exr(exr, read_exr(exr), compression)
        out.append(dst)
    return out


def raw_read_ranges(path: Path, ranges: list[tuple[int, int]]) -> int:
    """Plain file reads (seek + read) of the given byte ranges: no hashing, no decoding."""
    n = 0
    with open(path, "rb") as f:
        for off, length in ranges:
            f.seek(off)
            n += len(f.read(length))
    return n


def raw_read(path: Path) -> int:
    n = 0
    with open(path, "rb") as f:
        while block := f.read(1 << 22):
            n += len(block)
    return n


def raw_read_hash(path: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(1 << 22):
            h.update(block)
    return h.hexdigest()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=3072)
    ap.add_argument("--height", type=int, default=1536)
    ap.add_argument("--poses", type=int, default=4)
    ap.add_argument("--no-write-docs", action="store_true")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    from lenscope.shards import format as fmt
    from lenscope.shards.reader import ShardReader
    from lenscope.shards.writer import write_shard

    with tempfile.TemporaryDirectory(prefix="bench-shards-") as tmp:
        work = Path(tmp)
        dirs, source = _scene_dirs(work, args.width, args.height, args.poses)
        exr_md, exr_rows = exr_table(dirs[0])
        fastest = ", ".join(f"`{min((r for r in exr_rows if r[0] == img and r[1] != 'none' and r[6] == 'yes'), key=lambda r: float(r[5]))[1]}` for {img}"
                            for img in ("rgb half", "depth float32"))
        cov_rows = covisibility_timing()

        shard = work / "bench.tar"
        infos = []
        write_s = _best(lambda: infos.append(write_shard(dirs, shard)), 2)
        size = shard.stat().st_size
        zip_dirs = recompressed_copy(dirs, work, "zip")
        zip_shard = work / "bench-zip.tar"
        zinfos = []
        write_zip_s = _best(lambda: zinfos.append(write_shard(zip_dirs, zip_shard)), 2)
        same_bytes = zip_shard.read_bytes() == shard.read_bytes()
        raw_w = _best(lambda: raw_copy_write(shard, work / "copy.tar"), 3)

        reader = ShardReader(shard, cache_bytes=0)
        scenes = reader.scenes()
        members = reader.members()
        # the byte ranges the verified read fetches: each member with its tar header
        ranges = [(e["offset"] - 512, e["length"] + 512) for e in members]
        range_bytes = sum(n for _, n in ranges)

        def verified_read():
            for s in scenes:
                ms = reader.members(s)
                for e in ms:  # member by member, as a reader of chosen poses does
                    reader.fetch_bytes([e])

        mreader = ShardReader(shard, cache_bytes=0, mmap=True)

        def verified_read_mmap():
            for s in scenes:
                for e in mreader.members(s):
                    mreader.fetch_bytes([e])

        # interleaved repeats, so that the shared machine's neighbours hit every path alike
        times: dict[str, list[float]] = {"raw": [], "ranges": [], "hash": [], "verified": [], "mmap": []}
        raw_read(shard)
        verified_read_mmap()
        for _ in range(9):
            for name, fn in (("raw", lambda: raw_read(shard)), ("ranges", lambda: raw_read_ranges(shard, ranges)),
                             ("verified", verified_read), ("hash", lambda: raw_read_hash(shard)),
                             ("mmap", verified_read_mmap)):
                t = CPU()
                fn()
                times[name].append(CPU() - t)
        raw_r, raw_rr, raw_h, ver_r, ver_m = (min(times[k]) for k in ("raw", "ranges", "hash", "verified", "mmap"))
        med = {k: float(np.median(v)) for k, v in times.items()}
        k_total = sum(len(reader.metadata(s)["poses"]) for s in scenes)

        def decode_all():
            for s in scenes:
                k = len(reader.metadata(s)["poses"])
                for p in range(k):
                    reader.read(s, [p], ("rgb", "depth", "mask"))

        dec_all = _best(decode_all, 2, CPU)
        per_mod = {}
        k0 = len(reader.metadata(scenes[0])["poses"])
        for m in ("rgb", "depth", "mask"):
            per_mod[m] = min(_best(lambda: reader.read(scenes[0], [p], (m,)), 2, CPU) for p in range(k0))
        low_ts = {lv: _best(lambda: reader.read(scenes[0], list(range(k0)), ("rgb", "depth", "mask"), level=lv), 3, CPU) / k0
                  for lv in (1, 2)}

        by = {}
        for e in members:
            key = (e["kind"], e["level"])
            by[key] = by.get(key, 0) + e["length"]
        w, h = reader.metadata(scenes[0])["width"], reader.metadata(scenes[0])["height"]

    mb = size / 1e6
    bytes0 = sum(by.get((k, 0), 0) for k in ("rgb", "depth", "mask"))
    rmb = range_bytes / 1e6
    info, zinfo = infos[-1], zinfos[-1]
    thr = [
        [f"write_shard, zstd sources ({info.copied} EXRs copied as they are; decode for levels, hash, fsync)",
         f"{mb / write_s:.0f}", f"{mb / raw_w:.0f}", f"{raw_w / write_s:.2f}"],
        [f"write_shard, zip sources ({zinfo.encoded} EXRs decoded and re-encoded)", f"{mb / write_zip_s:.0f}",
         f"{mb / raw_w:.0f}", f"{raw_w / write_zip_s:.2f}"],
        ["verified read (range read + tar header + xxh3_128 per member), vs sequential 4 MiB reads of the file",
         f"{mb / ver_r:.0f}", f"{mb / raw_r:.0f}", f"{raw_r / ver_r:.2f}"],
        ["  the same, vs plain reads of the same byte ranges (header + member)", f"{rmb / ver_r:.0f}",
         f"{rmb / raw_rr:.0f}", f"{raw_rr / ver_r:.2f}"],
        ["  the same, medians of the 9 interleaved runs (vs sequential / vs ranges)", f"{rmb / med['verified']:.0f}",
         f"{mb / med['raw']:.0f} / {rmb / med['ranges']:.0f}",
         f"{med['raw'] / med['verified']:.2f} / {med['ranges'] / med['verified']:.2f}"],
        ["  the same, vs sequential read + sha256 of the whole file (the v1 cost)", f"{mb / ver_r:.0f}", f"{mb / raw_h:.0f}",
         f"{raw_h / ver_r:.2f}"],
        ["verified read with `ShardReader(..., mmap=True)` (checked in place, no copy), vs sequential / vs ranges",
         f"{rmb / ver_m:.0f}", f"{mb / raw_r:.0f} / {rmb / raw_rr:.0f}", f"{raw_r / ver_m:.2f} / {raw_rr / ver_m:.2f}"],
        ["read + decode rgb/depth/mask (level 0)", f"{bytes0 / 1e6 / dec_all:.0f}", f"{mb / raw_r:.0f}",
         f"{(bytes0 / dec_all) / (size / raw_r):.2f}"],
    ]
    poses_md = table(["member", "bytes per pose"], [
        [f"{k} level {lv} (1/{fmt.LEVEL_FACTORS[lv]})", f"{v / k_total / 1e6:.3f} MB"] for (k, lv), v in sorted(by.items()) if k in fmt.MODALITIES
    ] + [["whole shard / poses", f"{size / k_total / 1e6:.3f} MB"]])
    body = f"""Machine: {machine()}; load average {os.getloadavg()[0]:.1f} when it ran (shared machine); one core
(sched_setaffinity). Data: {source}.
Reads, EXR, covisibility and decode rows are best-of-n **CPU time** (user + system) of the pinned
process, because the machine is shared (wall time there mostly measures the neighbours); the page cache
is warm, so a read is CPU-bound either way. The two write rows are wall time (they include fsync).

### EXR compression ({w}x{h}, one pose; best of 2-3, one core)
{exr_md}

Chosen: RGB `{fmt.EXR_COMPRESSION['rgb']}`, depth `{fmt.EXR_COMPRESSION['depth']}` (shards/format.py `EXR_COMPRESSION`).
Rule: the fastest lossless decode, since every training tuple decodes its poses while storage is
paid once; measured here the fastest decode is {fastest}. All candidates are lossless.

### Offline covisibility (one core, Embree, two-room furnished scene)
{table(["poses K", "directions", "rays", "seconds"], cov_rows)}

### Throughput ({mb:.1f} MB shard, {k_total} poses; page cache warm)
{table(["path", "MB/s", "raw MB/s (same bytes)", "ratio"], thr)}

Raw write: copy of the same bytes with fsync. Raw reads: sequential 4 MiB reads of the same file, and
plain `seek` + `read` of exactly the byte ranges the verified read fetches (no hashing, no decoding).
Reads are best (and median) of 9 interleaved runs. The zip-source shard is byte-identical to the
zstd-source one: {"yes" if same_bytes else "NO"}.

Target: a verified read at >= 0.8 of a raw read of the same bytes. The default reader copies each
range once (kernel to `bytes`, the same copy a raw read makes) and then hashes it: xxh3_128 runs at
20-50 GB/s in cache but reads the freshly copied bytes back from memory, so on this memory-bound shared
machine it reaches {raw_r / ver_r:.2f} of a sequential read and {raw_rr / ver_r:.2f} of reads of the same
ranges. `mmap=True` hashes the page cache in place and reaches {raw_r / ver_m:.2f} (it trusts the file
not to change while open; docs/shard_format.md). Either way the check is small next to decoding:
{sum(per_mod.values()) * 1e3:.0f} ms per full pose against {(ver_r / max(k_total, 1)) * 1e3:.1f} ms to fetch and check all of a pose's members (every level).

### Decode per pose (one core, level 0, {w}x{h}; fetch + xxh3_128 + EXR/PNG decode + float32 output)
{table(["modality", "ms"], [[m, f"{v * 1e3:.1f}"] for m, v in per_mod.items()] + [["rgb + depth + mask", f"{sum(per_mod.values()) * 1e3:.1f}"]])}

Low levels (rgb + depth + mask per pose): level 1 {low_ts[1] * 1e3:.1f} ms, level 2 {low_ts[2] * 1e3:.1f} ms.

### Bytes per pose
{poses_md}
"""
    print(body)
    if not args.no_write_docs:
        write_section("shards", "Shards (bench_shards.py)", body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
