#!/usr/bin/env bash
# The issue-3 GPU benchmark on the device machine, after the bundle is staged (../shared/gpu/README.md):
#   bash /tmp/devpkg/stage.sh && bash benchmarks/gpu/env_throughput.sh
# Writes env_throughput.json, the log, the sync trace and the torch profile under $OUT (default: results/).
set -euo pipefail
OUT=${OUT:-results}
mkdir -p "$OUT"
export PYTHONPATH=/tmp/devpkg/site:$PWD/src MUJOCO_GL=disable PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
python3 benchmarks/env_throughput.py --device cuda:0 --nworld ${NWORLD:-1024 4096 8192} \
  --variants ${VARIANTS:-before-sync-work mjlab-resets eager-refresh} --trace-syncs 20 \
  --torch-profile "$OUT/env_throughput_torch_profile.txt" --out "$OUT/env_throughput.json" 2>&1 \
  | grep -v "^\[INFO\]" | tee "$OUT/env_throughput.log"
