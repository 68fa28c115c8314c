#!/usr/bin/env bash
# The GPU check for a machine with a GPU and no network access (one run of about 5 min):
# installs lenscope without dependencies into /tmp/site over the machine's own Python (torch, numpy,
# OpenCV, scipy are there; nothing can be fetched), runs benchmarks/bench_gpu.py, and leaves the log
# and docs/performance.md under $OUT to merge here (section "gpu").
#
# Prepare here first (the two pure-Python wheels the machine lacks, kept out of git by .gitignore):
#   .venv/bin/pip download --no-deps -d .whl uniception==0.1.7 py360convert==1.0.4
# then: run(command="bash benchmarks/device_check.sh", carry=[".whl"], timeout_s=480)
set -euo pipefail
: "${OUT:?OUT must name the folder that comes back}"
export PYTHONUNBUFFERED=1
python3 -m pip install -q --no-index --no-deps --no-build-isolation --no-compile --no-cache-dir \
    --target /tmp/site .whl/*.whl .
export PYTHONPATH=/tmp/site
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee "$OUT/nvidia-smi.txt"
set +e
python3 benchmarks/bench_gpu.py 2>&1 | tee "$OUT/bench_gpu.log"
rc=${PIPESTATUS[0]}
cp docs/performance.md "$OUT/performance.md"
exit "$rc"
