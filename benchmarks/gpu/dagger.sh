#!/usr/bin/env bash
# Issue-12 GPU runs on the device machine, after the bundle is staged and a walk expert exists: either
# /tmp/uniexo_gpu/walk_actor.pt from train.sh earlier on the same warm machine, or its parts carried in
# artifacts/gpu/ (walk_actor.pt.part*, as train_learning.py wrote them under $OUT):
#   bash /tmp/devpkg/stage.sh && bash benchmarks/gpu/dagger.sh
# Writes dagger_rounds.json and dagger_throughput.json (+ log) under $OUT.
set -uo pipefail
OUT=${OUT:-results}
DATA=${DATA:-artifacts/gpu}
EXPERT=${EXPERT:-/tmp/uniexo_gpu/walk_actor.pt}
mkdir -p "$OUT" "$(dirname "$EXPERT")"
# the bundle has no daqp for the device's python; params validation needs an installed QP solver (no retargeting runs here)
python3 -c "import daqp" 2>/dev/null || sed -i 's/solver: daqp/solver: osqp/' params.yaml
export PYTHONPATH=/tmp/devpkg/site:$PWD/src:$PWD/${DATA:-artifacts/gpu}/pylib MUJOCO_GL=disable PYTHONUNBUFFERED=1
if [ ! -f "$EXPERT" ]; then
  cp "$DATA"/walk_actor.pt.* "$(dirname "$EXPERT")"/ && python3 benchmarks/gpu/parts.py join "$EXPERT" || exit 1
fi
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
timeout "${DAGGER_TIMEOUT:-560}" python3 benchmarks/dagger_gpu.py --device cuda:0 --expert "$EXPERT" \
  --train $DATA/cmu/train.parquet $DATA/syn/train.parquet --heldout $DATA/cmu/test.parquet $DATA/syn/test.parquet \
  --envs ${DAGGER_ENVS:-4096} --rounds ${ROUNDS:-4} ${EPOCHS:+--epochs $EPOCHS} ${DAGGER_SECONDS:+--max-seconds $DAGGER_SECONDS} --out "$OUT" \
  --save-human "${HUMAN:-/tmp/uniexo_gpu/human.pt}" --save-student "${STUDENT:-/tmp/uniexo_gpu/student.pt}" 2>&1 \
  | grep -v "^\[INFO\]\|Model: \|^  (\|^    (\|^)" | tee "$OUT/dagger.log"
ls -la "$OUT"
