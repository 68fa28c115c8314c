"""Tuple-engine throughput: views per second per CPU core at 518x392, against py360convert.e2p.

One run, one core (torch and OpenCV at one thread): a real shard of synthetic 3072x1536 box-room
panoramas (the test scenes, ray-cast analytically), then
- the engine: whole tuples (K = 4, bucket 518x392) from ``make_tuple``: plan, 96 px covisibility
  check from level 1 and repair, final 2x supersampled views (RGB + depth + mask + rays), optics,
  bucket resize, weights and poses; views/s = 4 * tuples / seconds;
- its parts per view (final resample 2x + rays, optics, bucket resize);
- the reference: ``py360convert.e2p`` producing one 518x392 bilinear RGB view (80 deg x 63 deg)
  from the same panorama, at 1x and at 2x supersampling (render 1036x784, area-downsample).
``--labels`` (``make bench-tuples-labels``) measures what the per-pixel labels add to a view.
``bench_cuda()`` times the torch path (``resample_torch``) on a GPU; ``make bench-gpu``
(benchmarks/bench_gpu.py) runs it.

Over 500 lines on purpose: the engine's benchmarks share one setup (shard, cameras, timers).
"""

from __future__ import annotations

import os

# one core means one BLAS thread too: OpenBLAS otherwise spreads small products over every core
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "train"))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "fixtures"))  # the shared scene helpers

from _perf import machine, table, write_section  # noqa: E402

PANO_W = 3072
N_TUPLES = 12


def _shard(root: Path, n_poses: int = 4) -> Path:
    from tuple_scenes import make_shard

    return make_shard(root, n_scenes=1, n_poses=n_poses, width=PANO_W)


def reference_pinhole():
    """The pinhole view both the engine and e2p render: 518x392, 80 x 63 deg, and its e2p FoV (deg)."""
    from lenscope.camera_models import Pinhole

    pin = Pinhole.from_fov(100.0, 518, 392)  # 80 x 63 deg horizontal x vertical
    return pin, (2 * np.degrees(np.arctan(259 / pin.fx)), 2 * np.degrees(np.arctan(196 / pin.fy)))


CPU: dict[str, float] = {}  #: CPU seconds per call (time.process_time) of the last _time of each label


def _time(fn, n: int, label: str | None = None) -> float:
    """Wall seconds per call (after one warm-up call); CPU seconds per call go to ``CPU[label]``."""
    fn()
    c = time.process_time()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    wall = (time.perf_counter() - t) / n
    if label:
        CPU[label] = (time.process_time() - c) / n
    return wall


def bench_cpu(root: Path) -> tuple[list[list[object]], dict]:
    import py360convert
    import torch

    from lenscope.camera_models.manifold import sample_camera
    from lenscope.shards.reader import ShardReader
    from lenscope.train.engine import resample as rs
    from lenscope.train.engine.buckets import resize_view
    from lenscope.train.engine.optics import apply_optics
    from lenscope.train.engine.tuples import PanoramaCache, TupleConfig, make_tuple, solid_angle_weights

    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    shard = _shard(root)
    reader = ShardReader(shard)
    scene = reader.scenes()[0]
    cfg = TupleConfig()
    cache = PanoramaCache(2 << 30)
    make_tuple(reader, scene, np.random.default_rng(0), cfg, K=4, bucket=(392, 518), cache=cache)  # warm caches
    arr = reader.read(scene, [0], level=0)
    pano_np = arr["rgb"][0]
    pin, (hf, vf) = reference_pinhole()

    def e2p_view():
        return py360convert.e2p(pano_np, (hf, vf), 0.0, 0.0, (392, 518))

    e2p_view()
    # the engine's tuples and e2p interleaved (two e2p views after each tuple), so that both meet the
    # same load on this shared machine and their ratio is steadier than two separate runs'
    recs = []
    parts = _instrument()
    sums = {"engine_wall": 0.0, "engine_cpu": 0.0, "e2p_wall": 0.0, "e2p_cpu": 0.0}
    for i in range(N_TUPLES):
        c, t = time.process_time(), time.perf_counter()
        _, rec = make_tuple(reader, scene, np.random.default_rng(1000 + i), cfg, K=4, bucket=(392, 518), cache=cache)
        sums["engine_wall"] += time.perf_counter() - t
        sums["engine_cpu"] += time.process_time() - c
        recs.append(rec)
        c, t = time.process_time(), time.perf_counter()
        e2p_view()
        e2p_view()
        sums["e2p_wall"] += time.perf_counter() - t
        sums["e2p_cpu"] += time.process_time() - c
    engine = 4 * N_TUPLES / sums["engine_wall"]
    CPU["engine"] = sums["engine_cpu"] / (4 * N_TUPLES)
    t_e2p = sums["e2p_wall"] / (2 * N_TUPLES)
    CPU["e2p"] = sums["e2p_cpu"] / (2 * N_TUPLES)
    _instrument(restore=parts)
    inside = {k: v / (4 * N_TUPLES) for k, v in parts["cpu"].items()}
    inside["attempt"] -= inside["draws"] + inside["checks"]  # both run inside _attempt: its own share
    checks_per_view = parts["calls"]["checks"] / (4 * N_TUPLES)

    pano = rs.prepare_panorama(pano_np, arr["depth"][0], arr["mask"][0])
    rng = np.random.default_rng(5)
    draws = [sample_camera(rng, long_side=518) for _ in range(16)]
    fr = [0]

    def final():
        d = draws[fr[0] % len(draws)]
        fr[0] += 1
        return rs.resample(pano, d.camera, np.eye(3), supersample=2, with_rays=True)

    t_final = _time(final, 16, "final")
    t_pin = _time(lambda: rs.resample(pano, pin, np.eye(3), supersample=2, with_rays=True), 8, "pin")
    out = rs.resample(pano, pin, np.eye(3), supersample=2, with_rays=True)
    t_optics = _time(lambda: apply_optics(out["rgb"], out["rays"], out["mask"], np.random.default_rng(1)), 8, "optics")
    view = {"rgb": out["rgb"], "rays": out["rays"], "depth": out["depth"], "mask": out["mask"]}
    t_bucket = _time(lambda: resize_view(view, 294, 518), 8, "bucket")
    t_w = _time(lambda: solid_angle_weights(out["rays"], out["valid"]), 8, "weights")
    t_e2p_warm = _time(e2p_view, 8, "e2p_warm")  # the same view over and over: its panorama rows stay cached

    def e2p_ss():
        big = py360convert.e2p(pano_np, (hf, vf), 0.0, 0.0, (784, 1036))
        return cv2.resize(big.astype(np.float32), (518, 392), interpolation=cv2.INTER_AREA)

    t_e2p2 = _time(e2p_ss, 2, "e2p2")

    # the floor of any 2x-supersampled view: the RGB lookup alone, with the pinhole's 2x maps
    # precomputed (no geometry, depth, rays, optics or check), OpenCV's SIMD remap + 2x2 mean
    big_maps = rs.view_maps(pin.resized(1036, 784), np.eye(3), pano.width, pano.height, exact=True, map_offset=1.0)[0]
    fx1, fx2 = cv2.convertMaps(big_maps, None, cv2.CV_16SC2)

    def lookup2():
        big = cv2.remap(pano.rgb, fx1, fx2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return cv2.resize(big, (518, 392), interpolation=cv2.INTER_AREA)

    t_floor = _time(lookup2, 16, "floor")

    # per camera model: the final resample against its own floor (the 2x RGB lookup alone with the
    # model's exact 2x maps precomputed), same cameras for both
    by_model: dict[str, list] = {}
    mrng = np.random.default_rng(7)
    for _ in range(2000):
        d = sample_camera(mrng, long_side=518)
        by_model.setdefault(d.camera.model_name, [])
        if len(by_model[d.camera.model_name]) < 4:
            by_model[d.camera.model_name].append(d.camera)
    model_rows = []
    for m in MODELS:
        cams = by_model.get(m, [])
        if not cams:
            continue
        k = [0]

        def fin(cams=cams, k=k):
            k[0] += 1
            return rs.resample(pano, cams[k[0] % len(cams)], np.eye(3), supersample=2, with_rays=True)

        _time(fin, 2 * len(cams), f"m_{m}")
        maps = []
        for cam in cams:
            mp = rs.view_maps(cam.resized(2 * cam.width, 2 * cam.height), np.eye(3), pano.width, pano.height,
                              exact=True, map_offset=1.0)[0]
            maps.append((cv2.convertMaps(mp, None, cv2.CV_16SC2), (cam.width, cam.height)))

        def flo(maps=maps, k=k):
            k[0] += 1
            (a, b), size = maps[k[0] % len(maps)]
            return cv2.resize(cv2.remap(pano.rgb, a, b, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE), size,
                              interpolation=cv2.INTER_AREA)

        _time(flo, 2 * len(cams), f"f_{m}")
        cm, cf = CPU[f"m_{m}"], CPU[f"f_{m}"]
        sizes = sorted({f"{c.width}x{c.height}" for c in cams})
        model_rows.append([m, ", ".join(sizes), f"{cm * 1e3:.1f}", f"{cf * 1e3:.1f}", f"{cm / cf:.1f}x"])

    # component floors (what any implementation must do at least; one thread)
    nvals = out["rgb"].size
    grng = np.random.default_rng(2)
    g3 = np.ones(3, np.float32)
    _time(lambda: (grng.bytes(2 * nvals), out["rgb"] * g3), 8, "optics_floor")
    _time(lambda: cv2.resize(out["rgb"], (518, 294), interpolation=cv2.INTER_AREA), 8, "bucket_floor")
    _time(lambda: np.multiply(out["rays"], np.float32(2.0)), 8, "weights_floor")
    low = rs.prepare_panorama(None, *[reader.read(scene, [0], ("depth", "mask"), level=1)[k][0] for k in ("depth", "mask")])
    d96 = sample_camera(np.random.default_rng(3), long_side=96).camera
    m96 = rs.view_maps(d96.resized(2 * d96.width, 2 * d96.height), np.eye(3), low.width, low.height, exact=True,
                       map_offset=1.0)[0]
    _time(lambda: cv2.remap(low.depth, m96, None, cv2.INTER_NEAREST), 16, "check_floor")
    CPU["check_floor"] *= checks_per_view  # one lookup per check render, renders per view as counted
    e2p = 1.0 / t_e2p
    fallback = sum(r["fallback"] for r in recs) / len(recs)
    repaired = sum(v["repair_steps"] > 0 for r in recs for v in r["views"]) / (4 * len(recs))
    e2p_cpu = CPU["e2p"]

    def row(what, wall, label, ref=True):
        cpu = CPU[label]
        return [what, f"{1 / wall:.2f}", f"{wall * 1e3:.1f}", f"{cpu * 1e3:.1f}",
                f"{t_e2p / wall:.2f}x / {e2p_cpu / cpu:.2f}x" if ref else ""]

    def part(what, key, floor=None):
        cpu = inside.get(key, 0.0)
        fl = f"{CPU[floor] * 1e3:.2f} ms ({cpu / CPU[floor]:.1f}x)" if floor else ""
        return [what, f"{cpu * 1e3:.1f}", f"{CPU['e2p'] / cpu:.2f}x" if cpu else "", fl]

    parts_rows = [
        part("camera draws (manifold priors, invertibility checks, resolution floor)", "draws"),
        part(f"96 px check renders ({checks_per_view:.2f} a view: K a tuple, and each repair step's)", "checks",
             "check_floor"),
        part("plan, Eq. 1, repair steps", "attempt"),
        part("final resample (2x RGB, depth, mask, rays)", "final", "floor"),
        part("optics", "optics", "optics_floor"),
        part("bucket resize", "bucket", "bucket_floor"),
        part("solid-angle weights", "weights", "weights_floor"),
        ["rest (normalise, poses, scale, cache, records)",
         f"{(CPU['engine'] - sum(inside.values())) * 1e3:.1f}", "", ""],
        ["**whole view**", f"{CPU['engine'] * 1e3:.1f}", f"{CPU['e2p'] / CPU['engine']:.2f}x", ""],
    ]
    rows = [
        row("engine, whole tuples (K=4, 518x392, check + repair + optics + bucket)", 1 / engine, "engine"),
        row("  final resample per view (manifold camera, 2x, RGB+depth+mask+rays)", t_final, "final"),
        row("  final resample per view (pinhole 80x63 deg, 2x, RGB+depth+mask+rays)", t_pin, "pin"),
        row("  optics per view", t_optics, "optics", False),
        row("  bucket resize per view", t_bucket, "bucket", False),
        row("  solid-angle weights per view", t_w, "weights", False),
        row("  floor: 2x RGB lookup alone (precomputed pinhole maps, remap + 2x2 mean)", t_floor, "floor"),
        row("py360convert.e2p 518x392 RGB, 1x (interleaved with the engine's tuples)", t_e2p, "e2p"),
        row("  the same, one view in a tight loop (its panorama rows stay cached)", t_e2p_warm, "e2p_warm"),
        row("py360convert.e2p 518x392 RGB, 2x supersampled", t_e2p2, "e2p2"),
    ]
    return rows, {"parts": parts_rows, "models": model_rows, "floor_cpu": CPU["floor"], "fallback": fallback, "repaired_views": repaired, "engine": engine, "e2p": e2p,
                  "engine_cpu": CPU["engine"], "e2p_cpu": e2p_cpu, "e2p_warm_cpu": CPU["e2p_warm"]}


MODELS = ("pinhole", "opencv", "fisheye624", "eucm", "mei", "spherical_crop", "equirectangular")


def _instrument(restore: dict | None = None) -> dict:
    """Wrap the engine's stages (as ``make_tuple`` calls them) with CPU timers; ``restore`` undoes it."""
    from lenscope.train.engine import tuples as T

    names = {"_attempt": "attempt", "sample_camera": "draws", "check_view": "checks", "apply_optics": "optics",
             "solid_angle_weights": "weights"}
    if restore is not None:
        for name, fn in restore["orig"].items():
            setattr(T if name != "resize_view" else T.bk, name, fn)
        return restore
    cpu: dict[str, float] = {"attempt": 0.0, "draws": 0.0, "checks": 0.0, "final": 0.0, "optics": 0.0, "bucket": 0.0,
                             "weights": 0.0}
    calls: dict[str, int] = {k: 0 for k in cpu}
    orig = {n: getattr(T, n) for n in (*names, "resample")}
    orig["resize_view"] = T.bk.resize_view

    def timed(fn, key):
        def wrap(*a, **kw):
            c = time.process_time()
            try:
                return fn(*a, **kw)
            finally:
                cpu[key] += time.process_time() - c
                calls[key] += 1
        return wrap

    for n, key in names.items():
        setattr(T, n, timed(orig[n], key))
    T.bk.resize_view = timed(orig["resize_view"], "bucket")

    def final_resample(*a, **kw):  # the final views: depth_mode "centre" (the check uses "supersample")
        if kw.get("depth_mode", "centre") != "centre":
            return orig["resample"](*a, **kw)
        return timed(orig["resample"], "final")(*a, **kw)

    T.resample = final_resample
    return {"cpu": cpu, "calls": calls, "orig": orig}


def _stream_child(shard: str, workers: int, batches: int) -> None:
    """Views/s of a StreamLoader with ``workers`` DataLoader workers (printed as JSON)."""
    import json

    import torch

    from lenscope.train.engine.stream import StreamConfig, StreamLoader, TupleStream

    torch.set_num_threads(1)
    cfg = StreamConfig(steps_per_epoch=batches + 2, image_budget=STREAM_BUDGET)
    it = iter(StreamLoader(TupleStream([shard], cfg), num_workers=workers))
    first = next(it)  # worker start-up and the first batch are not counted
    n = 0
    t = time.perf_counter()
    for _ in range(batches):
        b = next(it)
        n += int(b["img"].shape[0] * b["img"].shape[1])
    dt = time.perf_counter() - t
    del first
    print(json.dumps({"views_per_s": n / dt, "views": n}))


STREAM_BUDGET = 16  #: images per batch of the stream measurement (4 tuples of K = 4 in epoch 0)


def bench_stream(shard: Path, batches: int = 6) -> list[dict]:
    """Views/s delivered with N = 1, 2 DataLoader workers (each one thread), in a fresh process each."""
    import json
    import subprocess

    out = []
    for workers in (1, 2):
        r = subprocess.run([sys.executable, __file__, "--stream", str(shard), str(workers), str(batches)],
                           capture_output=True, text=True, check=True)
        out.append({"workers": workers, **json.loads(r.stdout.strip().splitlines()[-1])})
    return out


def trainer_consumption() -> tuple[float, str] | None:
    """Views/s the trainer consumes at 48 images a step, from the tiny model's largest-N step time in
    the 'train' section of docs/performance.md (bench_train.py), scaled linearly to 48 views."""
    import re

    doc = Path(__file__).resolve().parent.parent / "docs" / "performance.md"
    text = doc.read_text() if doc.exists() else ""
    sec = re.search(r"<!-- bench:train -->(.*?)<!-- /bench:train -->", text, re.S)
    if not sec:
        return None
    rows = re.findall(r"^\| (\d+) \| ([\d.]+) \|", sec.group(1), re.M)
    if not rows:
        return None
    n, ms = max((int(a), float(b)) for a, b in rows)
    step48 = ms * 48.0 / n
    return 48.0 / (step48 / 1e3), (f"bench_train.py's tiny model, {n} views {ms:.0f} ms a step (bucket 56x112, one "
                                   f"thread), scaled to 48 views: {step48:.0f} ms a step")


def bench_cuda(n: int = 50) -> tuple[list[list[object]], float]:
    """``resample_torch`` on the GPU: 518x392 at 2x supersampling from a 3072x1536 panorama (RGB +
    depth + mask + rays), random manifold cameras, and pinhole 80x63 deg; against py360convert.e2p
    (the same pinhole view, RGB, 1x) on one CPU core. Returns (table rows, e2p ms per view)."""
    import py360convert
    import torch

    from lenscope.camera_models.manifold import sample_camera
    from lenscope.train.engine import resample as rs

    if not torch.cuda.is_available():
        raise RuntimeError("bench_cuda needs a CUDA device")
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    rng = np.random.default_rng(0)
    H = PANO_W // 2
    rgb = rng.random((H, PANO_W, 3), dtype=np.float32)
    pano = rs.prepare_panorama(rgb, rng.uniform(0.5, 5.0, (H, PANO_W)).astype(np.float32))
    pt = rs.panorama_to_torch(pano, "cuda")
    draws = [sample_camera(rng, long_side=518).camera for _ in range(16)]
    pin, (hf, vf) = reference_pinhole()
    R = torch.eye(3)

    def gpu_time(cams) -> float:
        for c in cams[:4]:
            rs.resample_torch(pt, c, R, supersample=2)
        torch.cuda.synchronize()
        t = time.perf_counter()
        for i in range(n):
            rs.resample_torch(pt, cams[i % len(cams)], R, supersample=2)
        torch.cuda.synchronize()
        return (time.perf_counter() - t) / n

    t_e2p = _time(lambda: py360convert.e2p(rgb, (hf, vf), 0.0, 0.0, (392, 518)), 4, "e2p")
    dev = torch.cuda.get_device_name()
    # agreement with the CPU path first (the tolerances of tests/train/test_resample.py's torch test)
    for cam in draws[:4] + [pin]:
        a = rs.resample(pano, cam, np.eye(3), supersample=2, exact=True)
        b = rs.resample_torch(pt, cam, R, supersample=2)
        both = a["mask"] & b["mask"].cpu().numpy()
        diff = np.abs(b["rgb"].cpu().numpy() - a["rgb"])[both]
        agree = (b["mask"].cpu().numpy() == a["mask"]).mean()
        if not (agree > 0.98 and np.percentile(diff, 99) < 0.015 and diff.max() < 0.1):
            raise RuntimeError(f"resample_torch on {dev} disagrees with the CPU path for {cam.model_name}: "
                               f"mask agreement {agree:.4f}, rgb diff p99 {np.percentile(diff, 99):.4f} max {diff.max():.4f}")
    rows = []
    for what, cams in ((f"resample_torch on {dev}, manifold cameras (2x, RGB+depth+mask+rays)", draws),
                       (f"resample_torch on {dev}, pinhole 80x63 deg (2x, RGB+depth+mask+rays)", [pin])):
        dt = gpu_time(cams)
        rows.append([what, f"{1 / dt:.1f}", f"{dt * 1e3:.2f}", f"{t_e2p / dt:.1f}x"])
    return rows, t_e2p * 1e3


LABEL_TUPLES = 16  #: tuples of each kind (with and without labels) of the labels benchmark


def bench_labels() -> tuple[list[list[object]], dict]:
    """What labels add to a view: whole tuples (K = 4, bucket 518x392) from ``make_tuple`` on one
    analytic 3072x1536 box room (``BoxRoomReader``: the labels of the contract exactly), each
    seed without labels, with all four and with the three nearest ones, interleaved (the same
    draws, the same load);
    then the final resample and the per-view finishing (optics, bucket, weights) alone, with and
    without labels. CPU ms per view (time.process_time), one thread."""
    import torch

    from lenscope.camera_models.manifold import sample_camera
    from lenscope.train.box_rooms import BoxRoomReader
    from lenscope.train.engine import resample as rs
    from lenscope.train.engine.tuples import PanoramaCache, TupleConfig, finalise_view, make_tuple

    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    labels = ("normal", "semantic", "instance", "albedo")
    reader = BoxRoomReader(seed=0, n_poses=4, width=PANO_W, objects=2, views=False)
    plain, full = TupleConfig(), TupleConfig(labels=labels)
    configs = {"plain": plain, "labels": full, "nearest": TupleConfig(labels=labels[:3])}
    caches = {name: PanoramaCache(4 << 30) for name in configs}
    for name, cfg in configs.items():  # renders, decodes and compiles out of the timing
        for i in range(2):
            make_tuple(reader, "boxroom", np.random.default_rng(i), cfg, K=4, bucket=(392, 518), cache=caches[name])
    cpu = {name: 0.0 for name in configs}
    order = list(configs)
    for i in range(LABEL_TUPLES):
        for name in order[i % 3:] + order[:i % 3]:  # each kind first in turn
            c = time.process_time()
            make_tuple(reader, "boxroom", np.random.default_rng(2000 + i), configs[name], K=4, bucket=(392, 518),
                       cache=caches[name])
            cpu[name] += time.process_time() - c
    whole = {k: v / (4 * LABEL_TUPLES) for k, v in cpu.items()}
    arr = reader.read("boxroom", [0], ("rgb", "depth", "mask", *labels), level=0)
    p_plain = rs.prepare_panorama(arr["rgb"][0], arr["depth"][0], arr["mask"][0])
    p_full = rs.prepare_panorama(arr["rgb"][0], arr["depth"][0], arr["mask"][0], {n: arr[n][0] for n in labels})
    cams = [sample_camera(np.random.default_rng(50 + i), long_side=518).camera for i in range(8)]
    k = [0]

    def final(p):
        k[0] += 1
        return rs.resample(p, cams[k[0] % len(cams)], np.eye(3), supersample=2, with_rays=True, pack_labels=True)

    part = {}
    for rnd in range(2):  # interleaved rounds
        for name, p in (("plain", p_plain), ("labels", p_full)):
            _time(lambda p=p: final(p), 8, f"final_{name}_{rnd}")
    for name in ("plain", "labels"):
        part[f"final_{name}"] = min(CPU[f"final_{name}_0"], CPU[f"final_{name}_1"])
    native = rs.resample(p_full, cams[1], np.eye(3), supersample=2, with_rays=True, pack_labels=True)
    native["camera"] = cams[1]
    for rnd in range(2):
        for name, cfg in (("plain", plain), ("labels", full)):
            _time(lambda cfg=cfg: finalise_view(native, (392, 518), np.random.default_rng(1), cfg), 8,
                  f"fin_{name}_{rnd}")
    for name in ("plain", "labels"):
        part[f"fin_{name}"] = min(CPU[f"fin_{name}_0"], CPU[f"fin_{name}_1"])

    def row(what, a, b):
        return [what, f"{a * 1e3:.1f}", f"{b * 1e3:.1f}", f"{100 * (b / a - 1):+.0f}%"]

    rows = [row("whole view, all four labels (make_tuple, K=4, 518x392: check, repair, final, optics, bucket)", whole["plain"],
                whole["labels"]),
            row("  the same, normal + semantic + instance only (no albedo)", whole["plain"], whole["nearest"]),
            row("  final resample per view (manifold camera, 2x)", part["final_plain"], part["final_labels"]),
            row("  optics + bucket resize + weights per view (finalise_view)", part["fin_plain"], part["fin_labels"])]
    return rows, {"whole": whole, **part}


def _verdict(info: dict) -> str:
    """One sentence: the labels' share of a view against the 25 % target, and where it goes."""
    w = info["whole"]
    every, near = w["labels"] / w["plain"] - 1, w["nearest"] / w["plain"] - 1
    return (f"Against the 25 % target: all four labels add {100 * every:.0f} % "
            f"({'within' if every <= 0.25 else 'over'} it), the three nearest ones {100 * near:.0f} %; albedo "
            f"is the rest: one bilinear lookup per pixel in the fused pass and the bucket's area resize.")


def main_labels() -> None:
    rows, info = bench_labels()
    load = os.getloadavg()
    body = [f"Machine: 2-core CPU VM ({machine()}); one core (torch and OpenCV at 1 thread); load average "
            f"{load[0]:.1f} (5 min {load[1]:.1f}) during the run (other jobs shared the cores; the two columns "
            f"of each row are interleaved, so their ratio is steadier than the absolute numbers).", "",
            f"{LABEL_TUPLES} tuples of each (the same seeds with and without labels: the same draws) from one "
            f"analytic {PANO_W}x{PANO_W // 2} box room with two boxes (`BoxRoomReader`, decoded panoramas "
            f"cached); labels = normal, semantic, instance, albedo. Target: labels add at most 25% to a view.", "",
            table(["what", "CPU ms/view, no labels", "CPU ms/view, with labels", "labels add"], rows), "",
            _verdict(info), "",
            "The three nearest labels travel packed (16 bytes a pixel): the fused pass copies the packed word "
            "of the depth's own pixel, the bucket resize is one gather of it and unpacking turns the normals "
            "into the camera frame; albedo is one bilinear lookup at each pixel's centre inside the fused pass "
            "(not RGB's four 2x samples) and skips the optics."]
    write_section("tuples-labels", "Labels in the tuple engine (make bench-tuples-labels)", "\n".join(body))
    print("\n".join(body))


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="lenscope-bench-tuples-") as tmp:
        rows, info = bench_cpu(Path(tmp))
        shard = next(Path(tmp).rglob("*.tar"))
        stream = bench_stream(shard)
    load = os.getloadavg()
    consume = trainer_consumption()
    body = [f"Machine: {machine()}; one core (torch and OpenCV at 1 thread); load average {load[0]:.1f} "
            f"(5 min {load[1]:.1f}) "
            "during the run (other jobs shared the cores: absolute numbers are pessimistic, the ratios "
            "to e2p come from the same run; e2p is timed interleaved with the engine's tuples, two views "
            "after each, so that both meet the same load).", "",
            table(["what", "views/s (wall)", "ms/view wall", "ms/view CPU", "vs e2p 1x (wall / CPU)"], rows), "",
            f"Engine tuples: {N_TUPLES} x K=4 from one real shard of synthetic 3072x1536 panoramas; "
            f"fallback share {100 * info['fallback']:.0f}%, repaired views {100 * info['repaired_views']:.0f}%. "
            f"Target: whole views at 0.5x e2p ({2 * info['e2p_cpu'] * 1e3:.1f} ms a view); measured "
            f"{info['engine'] / info['e2p']:.2f}x by wall time, {info['e2p_cpu'] / info['engine_cpu']:.2f}x by "
            f"CPU time (time.process_time per view: engine {info['engine_cpu'] * 1e3:.1f} ms, e2p "
            f"{info['e2p_cpu'] * 1e3:.1f} ms); against e2p repeating one view with warm caches "
            f"({info['e2p_warm_cpu'] * 1e3:.1f} ms) {info['e2p_warm_cpu'] / info['engine_cpu']:.2f}x. "
            f"The 2x RGB lookup alone (the floor row: no geometry, no depth, "
            f"no optics) takes {info['floor_cpu'] * 1e3:.2f} ms.", "",
            "Where a whole view goes (CPU ms per view inside the same engine run, stages timed as `make_tuple` "
            "calls them; each against a floor measured in the same run: check = one 2x nearest-depth lookup "
            "of a 96 px check render with precomputed maps per check render; final = the 2x RGB lookup alone; optics = the "
            "noise's random bytes plus one float32 pass over the view; bucket = one area resize of the RGB; "
            "weights = one float32 pass over the rays):", "",
            table(["stage", "CPU ms/view", "e2p / stage", "floor (stage / floor)"], info["parts"]), "",
            "Final resample per camera model (518 long side, 2x, RGB + depth + mask + rays, R = I, 4 manifold "
            "draws each) against its own floor (the 2x RGB lookup with that model's exact 2x maps precomputed):", "",
            table(["model", "sizes", "CPU ms/view", "floor ms", "ratio"], info["models"]), "",
            f"The stream: views/s delivered by `StreamLoader` with N DataLoader workers (one thread each, "
            f"forkserver; epoch 0, K = 4, {STREAM_BUDGET} images a batch, the ten buckets; after the first batch) "
            f"on this {os.cpu_count()}-core machine:", "",
            table(["workers N", "views/s delivered"] + (["trainer consumes (views/s)"] if consume else []),
                  [[r["workers"], f"{r['views_per_s']:.1f}"] + ([f"{consume[0]:.1f}"] if consume else []) for r in stream]),
            "", (f"Trainer consumption: {consume[1]}." if consume else "Trainer consumption: no bench-train section found.")]
    body += ["", "GPU path (`resample_torch`): `make bench-gpu`, section 'GPU' of this file."]
    write_section("tuples", "Tuple engine (make bench-tuples)", "\n".join(body))
    print("\n".join(body))


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--stream":
        _stream_child(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
    elif len(sys.argv) > 1 and sys.argv[1] == "--labels":
        main_labels()
    else:
        main()
