"""Training-step time and peak memory against the number of views (CPU, tiny model), and the paper's
Table 12 forward-pass protocol on a GPU (``bench_gpu``: random inputs on the GPU, 8 warm-up and 30
timed iterations with CUDA events, 518 px, N = 2, 4, 8, 16, bf16 and fp32).

``make bench-train`` (= ``.venv/bin/python benchmarks/bench_train.py``) writes the section "train"
of docs/performance.md; ``make bench-gpu`` (benchmarks/bench_gpu.py) runs ``bench_gpu``.

CPU measurements run each N in a fresh subprocess with one intra-op thread; peak memory is the
process's peak resident set (``resource.getrusage``) minus the resident set before the first step.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

from _perf import machine, table, write_section

CPU_VIEWS = (2, 4, 8, 16)
CPU_BUCKET = (56, 112)
GPU_VIEWS = (2, 4, 8, 16)
GPU_BUCKET = (518, 518)


def _cpu_child(k: int, steps: int, warmup: int) -> dict:
    """One training configuration in this process: mean step time and peak RSS growth."""
    import resource

    import torch

    from lenscope.train.box_rooms import SyntheticStream
    from lenscope.train.losses import reconstruction_loss
    from lenscope.train.model import build_model
    from lenscope.train.trainer import param_groups

    torch.set_num_threads(1)
    model = build_model("tiny", seed=0)
    opt = torch.optim.AdamW(param_groups(model, 1e-4, 1e-5, 0.05))
    batch = SyntheticStream(seed=0, image_budget=k, k_min=k, k_max=k, buckets=[CPU_BUCKET]).batch(0)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    times = []
    for i in range(warmup + steps):
        t0 = time.perf_counter()
        pred = model(batch["img"], batch["aspect"], batch["is_pano"])
        loss, _ = reconstruction_loss(pred, batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if i >= warmup:
            times.append(time.perf_counter() - t0)
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"k": k, "step_ms": 1000 * sum(times) / len(times), "peak_mib": (rss1 - rss0) / 1024.0}


def bench_cpu(views=CPU_VIEWS, steps: int = 5, warmup: int = 2) -> list[dict]:
    rows = []
    for k in views:
        out = subprocess.run([sys.executable, __file__, "--child", str(k), str(steps), str(warmup)],
                             check=True, capture_output=True, text=True)
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return rows


def bench_gpu(views=GPU_VIEWS, bucket=GPU_BUCKET, preset: str = "mapanything", warmup: int = 8,
              iters: int = 30) -> list[dict]:
    """Forward-pass latency of the published-size network on random inputs (paper, Table 12)."""
    import torch

    from lenscope.train.model import LenscopeMapAnything, model_config

    dev = torch.device("cuda")
    with torch.device("meta"):
        model = LenscopeMapAnything(model_config(preset))
    model = model.to_empty(device=dev)
    g = torch.Generator(device=dev).manual_seed(0)
    with torch.no_grad():  # random weights: latency does not depend on their values
        for name, p in model.named_parameters():
            if p.ndim == 1:
                p.fill_(1.0 if name.endswith("weight") else 1e-5 if name.endswith("gamma") else 0.0)
            else:
                p.normal_(0.0, 0.02, generator=g)
        for name, b in model.named_buffers():
            b.zero_()
        model.aspect_encoder.zero_last()
    model.eval()
    h, w = bucket
    rows = []
    for dtype_name, amp in (("bf16", True), ("fp32", False)):
        for n in views:
            img = torch.randn(1, n, 3, h, w, device=dev, generator=g)
            aspect = torch.zeros(1, n, device=dev)
            pano = torch.zeros(1, n, dtype=torch.bool, device=dev)
            torch.cuda.reset_peak_memory_stats(dev)
            with torch.no_grad(), torch.autocast("cuda", dtype=torch.bfloat16, enabled=amp):
                for _ in range(warmup):
                    model(img, aspect, pano)
                torch.cuda.synchronize(dev)
                start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
                start.record()
                for _ in range(iters):
                    model(img, aspect, pano)
                end.record()
                torch.cuda.synchronize(dev)
            rows.append({"dtype": dtype_name, "n": n, "ms": start.elapsed_time(end) / iters,
                         "peak_gib": torch.cuda.max_memory_allocated(dev) / 2**30})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", nargs=3, type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(_cpu_child(*args.child)))
        return
    cpu = bench_cpu()
    body = [f"CPU: {machine()}; tiny model, one intra-op thread, bucket {CPU_BUCKET[0]}x{CPU_BUCKET[1]}, "
            "one tuple per batch, forward + loss + backward + AdamW, mean of 5 steps after 2 warm-up.", "",
            table(["views N", "step (ms)", "peak RSS growth (MiB)"],
                  [[r["k"], f"{r['step_ms']:.1f}", f"{r['peak_mib']:.1f}"] for r in cpu]), "",
            "GPU (`bench_gpu()`, the Table 12 protocol): `make bench-gpu`, section \"GPU\" of this file."]
    text = "\n".join(body)
    print(text)
    write_section("train", "Training step and forward pass (bench_train.py)", text)


if __name__ == "__main__":
    main()
