#!/usr/bin/env bash
# Issue-10 GPU runs on the device machine, after the bundle is staged (../shared/gpu/README.md) and the walks
# are prepared here (python benchmarks/gpu/prepare_walks.py, carried as artifacts/gpu):
#   bash /tmp/devpkg/stage.sh && LEARN_MINUTES=3 bash benchmarks/gpu/train.sh
# 1. training throughput, ours vs rsl_rl's OnPolicyRunner (train_throughput.json);
# 2. the walk-expert learning run on the carried CMU + synthetic walks (train_learning.json + PNG).
# Results and logs go under $OUT (default results/).
set -uo pipefail
OUT=${OUT:-results}
DATA=${DATA:-artifacts/gpu}  # retargeted walks: cmu/{train,test}.parquet and syn/{train,test}.parquet
mkdir -p "$OUT"
# the bundle has no daqp for the device's python; params validation needs an installed QP solver (no retargeting runs here)
python3 -c "import daqp" 2>/dev/null || sed -i 's/solver: daqp/solver: osqp/' params.yaml
if [ -f "$DATA/warp_cache.tgz" ]; then  # kernels an earlier call compiled (saves minutes at the first env)
  mkdir -p ~/.cache && tar xzf "$DATA/warp_cache.tgz" -C ~/.cache && echo "warp kernel cache restored"
fi
export PYTHONPATH=/tmp/devpkg/site:$PWD/src:$PWD/${DATA:-artifacts/gpu}/pylib MUJOCO_GL=disable PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
if [ "${SKIP_THROUGHPUT:-0}" != 1 ]; then
  timeout "${THROUGHPUT_TIMEOUT:-330}" python3 benchmarks/train_throughput.py --device cuda:0 \
    --num-envs ${NUM_ENVS:-2048 4096 8192 16384} --baseline-envs ${BASELINE_ENVS:-8192} \
    --motion $DATA/cmu/train.parquet --warmup 1 --iterations ${ITERS:-2} --out "$OUT/train_throughput.json" 2>&1 \
    | grep -v "^\[INFO\]\|Model: \|^  (\|^    (\|^)" | tee "$OUT/train_throughput.log"
fi
if [ "${LEARN_MINUTES:-0}" != 0 ]; then
  timeout "${LEARN_TIMEOUT:-600}" python3 benchmarks/train_learning.py --device cuda:0 --minutes "$LEARN_MINUTES" \
    --train $DATA/cmu/train.parquet $DATA/syn/train.parquet \
    --heldout $DATA/cmu/test.parquet $DATA/syn/test.parquet \
    --eval-every ${EVAL_EVERY:-10} --out "$OUT" 2>&1 | grep -v "^\[INFO\]\|Model: \|^  (\|^    (\|^)" | tee "$OUT/train_learning.log"
fi
if [ -f "$OUT/walk_actor.pt.part00" ]; then  # kept on the warm machine for dagger.sh
  mkdir -p /tmp/uniexo_gpu && cp "$OUT"/walk_actor.pt.* /tmp/uniexo_gpu/ && python3 benchmarks/gpu/parts.py join /tmp/uniexo_gpu/walk_actor.pt
fi
if [ "${SAVE_WARP_CACHE:-0}" = 1 ] && [ -d ~/.cache/warp ]; then  # for the next machine (carry it in artifacts/gpu)
  tar czf "$OUT/warp_cache.tgz" -C ~/.cache warp && du -h "$OUT/warp_cache.tgz"
  [ "$(stat -c %s "$OUT/warp_cache.tgz")" -lt 16000000 ] || { echo "warp cache too large to return"; rm "$OUT/warp_cache.tgz"; }
fi
ls -la "$OUT"
