"""The GPU numbers in one run: the tuple resampler's torch path and the network's forward pass.

``make bench-gpu`` (on a GPU machine without network access: ``benchmarks/device_check.sh``) writes the section
"gpu" of docs/performance.md:
- ``bench_tuples.bench_cuda``: first the GPU resampler's agreement with the CPU path (masks and RGB
  within the CPU test's tolerances, else it stops), then views/s of ``resample_torch`` at 518x392,
  2x supersampled, RGB + depth + mask + rays, random manifold cameras, from a 3072x1536 panorama on
  the GPU; and py360convert.e2p on one CPU core of the same machine for the issue's ratio;
- ``bench_train.bench_gpu``: the paper's Table 12 forward-pass protocol.
Exits 2 with a message when there is no CUDA device.
"""

from __future__ import annotations

import os
import sys

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

from _perf import machine, table, write_section  # noqa: E402


def main() -> int:
    import torch

    if not torch.cuda.is_available():
        print("bench-gpu: no CUDA device on this machine; run it on a GPU machine "
              "(benchmarks/device_check.sh)", file=sys.stderr)
        return 2
    from bench_train import GPU_BUCKET, bench_gpu
    from bench_tuples import bench_cuda

    name = torch.cuda.get_device_name(0)
    rows, e2p_ms = bench_cuda()
    body = [f"Machine: {machine()}; GPU {name}, torch {torch.__version__}.", "",
            "### Tuple resampler, torch path (`resample_torch`)", "",
            table(["what", "views/s", "ms per view", "vs e2p 1x on one CPU core"], rows), "",
            f"py360convert.e2p (518x392 RGB, 1x) on one CPU core of this machine: {e2p_ms:.1f} ms per view.", "",
            "### Forward pass (paper, Table 12 protocol)", "",
            f"Published-size network (ViT-G/14 first 24 layers + 16 alternating layers), random inputs at "
            f"{GPU_BUCKET[0]}x{GPU_BUCKET[1]}, forward only, 8 warm-up + 30 timed iterations, CUDA events.", "",
            table(["dtype", "views N", "forward (ms)", "peak memory (GiB)"],
                  [[r["dtype"], r["n"], f"{r['ms']:.1f}", f"{r['peak_gib']:.2f}"] for r in bench_gpu()])]
    text = "\n".join(body)
    print(text)
    write_section("gpu", "GPU (make bench-gpu)", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
