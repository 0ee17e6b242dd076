#!/usr/bin/env bash
# Issues 13-14 GPU runs on the device machine, after dagger.sh left the fine-tuned policy at $HUMAN on the same
# warm machine (or its parts human.pt.part* are carried in artifacts/gpu/):
#   bash /tmp/devpkg/stage.sh && bash benchmarks/gpu/stage2.sh
# 1. Stage 1: the policy's rollouts and the exoskeleton predictor fitted to them (stage1.json);
# 2. Stage 2: co-adaptation at 2048 envs from that predictor, one timed iteration and eta+ over a short run
#    (coadapt.json);
# 3. the evaluate stage's report from those checkpoints (report_gpu.tar.gz). Results and logs go under $OUT.
set -uo pipefail
OUT=${OUT:-results}
DATA=${DATA:-artifacts/gpu}
HUMAN=${HUMAN:-/tmp/uniexo_gpu/human.pt}
PREDICTOR=${PREDICTOR:-/tmp/uniexo_gpu/predictor.pt}
mkdir -p "$OUT" "$(dirname "$HUMAN")"
python3 -c "import daqp" 2>/dev/null || sed -i 's/solver: daqp/solver: osqp/' params.yaml
export PYTHONPATH=/tmp/devpkg/site:$PWD/src:$PWD/$DATA/pylib MUJOCO_GL=disable PYTHONUNBUFFERED=1
if [ ! -f "$HUMAN" ]; then
  cp "$DATA"/human.pt.* "$(dirname "$HUMAN")"/ && python3 benchmarks/gpu/parts.py join "$HUMAN" || exit 1
fi
FILTER='^\[INFO\]\|Model: \|^  (\|^    (\|^)\|^Module '
TRAIN="$DATA/cmu/train.parquet $DATA/syn/train.parquet"
HELD="$DATA/cmu/test.parquet $DATA/syn/test.parquet"
if [ ! -f "$PREDICTOR" ]; then
  timeout "${STAGE1_TIMEOUT:-200}" python3 benchmarks/stage1_gpu.py --device cuda:0 --human "$HUMAN" \
    --train $TRAIN --heldout $HELD --num-envs ${STAGE1_ENVS:-512} --max-seconds ${STAGE1_SECONDS:-10} \
    ${STAGE1_EPOCHS:+--epochs $STAGE1_EPOCHS} --out "$OUT" --predictor-out "$PREDICTOR" 2>&1 \
    | grep -v "$FILTER" | tee -a "$OUT/stage2.log"
fi
timeout "${COADAPT_TIMEOUT:-360}" python3 benchmarks/coadapt.py --device cuda:0 --human "$HUMAN" --predictor "$PREDICTOR" \
  --motions $TRAIN --num-envs ${COADAPT_ENVS:-2048} --iterations ${COADAPT_ITERS:-40} --out "$OUT" \
  --save-dir "${COADAPT_DIR:-/tmp/uniexo_gpu/coadapt}" 2>&1 \
  | grep -v "$FILTER" | tee -a "$OUT/stage2.log"
# 3. the evaluate stage on every checkpoint of the earlier calls (dagger.sh's student, train.sh's walk expert):
#    reports under $OUT/report_gpu.tar.gz (issue 15)
if [ "${REPORT:-1}" = 1 ] && [ -f /tmp/uniexo_gpu/student.pt ] && [ -f /tmp/uniexo_gpu/walk_actor.pt ]; then
  timeout "${REPORT_TIMEOUT:-240}" python3 benchmarks/evaluate_gpu.py --expert /tmp/uniexo_gpu/walk_actor.pt \
    --student /tmp/uniexo_gpu/student.pt --human "$HUMAN" --predictor "$PREDICTOR" \
    $( [ -d "${COADAPT_DIR:-/tmp/uniexo_gpu/coadapt}" ] && echo --coadapt "${COADAPT_DIR:-/tmp/uniexo_gpu/coadapt}" ) \
    --test $HELD --train $TRAIN --out "$OUT" 2>&1 | grep -v "$FILTER" | tee -a "$OUT/stage2.log"
fi
ls -la "$OUT"
