#!/usr/bin/env bash
# Training throughput on the device machine, ours vs rsl_rl's OnPolicyRunner (train_throughput.json), after the
# bundle is staged (../shared/gpu/README.md) and the walks are prepared here (benchmarks/gpu/prepare_walks.py,
# carried as artifacts/gpu):   bash /tmp/devpkg/stage.sh && bash benchmarks/gpu/train.sh
# Learning runs are the stages themselves (stages.sh) and the fast-profile search (search.sh).
# Results and logs go under $OUT (default results/).
set -uo pipefail
OUT=${OUT:-results}
DATA=${DATA:-artifacts/gpu}  # retargeted walks: cmu/{train,test}.parquet and syn/{train,test}.parquet
mkdir -p "$OUT"
# the bundle has no daqp for the device's python; params validation needs an installed QP solver (no retargeting runs here)
python3 -c "import daqp" 2>/dev/null || sed -i 's/solver: daqp/solver: osqp/' params.yaml
source "$(dirname "$0")/warp_cache.sh"
restore_warp_cache "$DATA/warp_cache.tgz"
export PYTHONPATH=/tmp/devpkg/site:$PWD/src:$PWD/${DATA:-artifacts/gpu}/pylib MUJOCO_GL=disable PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
if [ "${SKIP_THROUGHPUT:-0}" != 1 ]; then
  timeout "${THROUGHPUT_TIMEOUT:-330}" python3 benchmarks/train_throughput.py --device cuda:0 \
    --num-envs ${NUM_ENVS:-2048 4096 8192 16384} --baseline-envs ${BASELINE_ENVS:-8192} \
    --variants ${VARIANTS:-ours ours@bf16 ours+compile rsl_rl rsl_rl@tf32} --profile ${PROFILE:-paper} \
    --profile-update "$OUT/update_profile" \
    --motion $DATA/cmu/train.parquet --warmup 1 --iterations ${ITERS:-2} --out "$OUT/train_throughput.json" 2>&1 \
    | grep -v "^\[INFO\]\|Model: \|^  (\|^    (\|^)" | tee "$OUT/train_throughput.log"
fi
save_warp_cache "$OUT"
ls -la "$OUT"
