#!/usr/bin/env bash
# Pipeline stages on the device machine, through their own entry points (stages/<name>.py), after the bundle is
# staged (../shared/gpu/README.md) and the inputs the stages read are carried (artifacts/, made here by the stages
# before them: e.g. `dvc repro -S profile=fast -S data.source=... stitch` on the CPU):
#   bash /tmp/devpkg/stage.sh && SET="profile=fast train_expert.max_minutes=8" STAGES="train_expert@walk" \
#     bash benchmarks/gpu/stages.sh
# SET rewrites params.yaml as `dvc exp run -S` would. A stage that reaches its max_minutes saves its training state
# and exits 3 (no outputs); the next call (same machine: the state is still there; a new one: carry the state back
# as artifacts/training-state/<stage>/last.pt, joined from its parts) goes on with resume: true. What comes back
# under $OUT: each stage's log and reports, its policy checkpoint, the training state in parts, the pending MLflow
# journals (`uniexo relog` here), the warp kernel cache (SAVE_WARP_CACHE=1).
set -uo pipefail
OUT=${OUT:-results}
mkdir -p "$OUT"
python3 -c "import daqp" 2>/dev/null || SET="${SET:-} retarget.ik.solver=osqp"  # no IK runs here; params must load
source "$(dirname "$0")/warp_cache.sh"
restore_warp_cache artifacts/gpu/warp_cache.tgz
export PYTHONPATH=/tmp/devpkg/site:$PWD/src:$PWD/artifacts/gpu/pylib MUJOCO_GL=disable PYTHONUNBUFFERED=1
[ -n "${SET:-}" ] && python3 benchmarks/gpu/set_params.py $SET
rc=0
for s in ${STAGES:?name the stages, e.g. STAGES=train_expert@walk}; do
  name=${s%@*}; item=""; [ "$name" != "$s" ] && item=${s#*@}
  log="$OUT/${s//@/_}.log"
  python3 "stages/$name.py" $item 2>&1 | grep -v "^\[INFO\]\|Model: \|^  (\|^    (\|^)\|^Module " | tee "$log"
  rc=${PIPESTATUS[0]}
  state="$(python3 -c "from uniexo import artifacts; print(artifacts.training_state_dir('$s'))")/last.pt"
  if [ -f "$state" ] && [ "${RETURN_STATE:-1}" = 1 ]; then python3 benchmarks/gpu/parts.py split "$state" "$OUT" >/dev/null; fi
  [ "$rc" = 0 ] || { echo "stage $s exited $rc"; break; }
done
if [ -n "${RETURN:-}" ]; then tar czf "$OUT/outputs.tgz" $RETURN .mlflow-pending 2>/dev/null; du -h "$OUT/outputs.tgz"; fi
save_warp_cache "$OUT"
ls -la "$OUT"
exit "$rc"
