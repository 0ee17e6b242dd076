#!/usr/bin/env bash
# The fast-profile search (benchmarks/fast_profile_search.py) on the device machine, after the bundle is staged
# (../shared/gpu/README.md) and the walks are prepared here (benchmarks/gpu/prepare_walks.py, carried as
# artifacts/gpu in the call that stages the last chunks):
#   bash /tmp/devpkg/stage.sh && CONFIGS="paper mlp512_s24_e5" MINUTES=2 bash benchmarks/gpu/search.sh
#   CONTINUE=mlp512_s24_e5 MINUTES=6 SAVE_ACTOR=walk_actor.pt bash benchmarks/gpu/search.sh   # a later call
# The walks and the candidates' trainer states stay on the machine (/tmp) between calls while it is held.
# Results and the log go under $OUT; SAVE_WARP_CACHE=1 also returns the compiled kernels (carry them next time
# as artifacts/gpu/warp_cache.tgz).
set -uo pipefail
OUT=${OUT:-results}
KEEP=/tmp/uniexo_data
mkdir -p "$OUT" "$KEEP"
if [ -d artifacts/gpu/cmu ]; then cp -r artifacts/gpu/. "$KEEP/"; fi  # carried this call: keep for the next ones
DATA=$KEEP
# the bundle has no daqp for the device's python; params validation needs an installed QP solver (no IK runs here)
python3 -c "import daqp" 2>/dev/null || sed -i 's/solver: daqp/solver: osqp/' params.yaml
source "$(dirname "$0")/warp_cache.sh"
restore_warp_cache "$DATA/warp_cache.tgz"
export PYTHONPATH=/tmp/devpkg/site:$PWD/src:$DATA/pylib MUJOCO_GL=disable PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
which=(--configs ${CONFIGS:-}); [ -n "${CONTINUE:-}" ] && which+=(--continue "$CONTINUE" --continue-minutes "${CONTINUE_MINUTES:-${MINUTES:-2}}")
timeout "${SEARCH_TIMEOUT:-560}" python3 benchmarks/fast_profile_search.py --device "${DEVICE:-cuda:0}" "${which[@]}" \
  --minutes "${MINUTES:-2}" --eval-every-s "${EVAL_EVERY_S:-20}" --save-actor "${SAVE_ACTOR:-}" \
  --train $DATA/cmu/train.parquet $DATA/syn/train.parquet --heldout $DATA/cmu/test.parquet \
  --out "$OUT" --state-dir /tmp/uniexo_search 2>&1 | grep -v "^\[INFO\]\|Model: \|^  (\|^    (\|^)\|^Module " \
  | tee "$OUT/search.log" | grep -v "\] it [0-9]*/"
save_warp_cache "$OUT"
ls -la "$OUT"
