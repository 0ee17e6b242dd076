#!/bin/sh
# Run a stage with the project's Python, whether or not a virtual environment is activated:
# `dvc repro` from a plain shell would otherwise pick the system python and fail with
# "No module named 'uniexo'". Order: $UNIEXO_PYTHON, the checkout's .venv (what `make install`
# creates), an activated environment's `python`. The checkout's src/ comes first on the path, so
# a stage always runs the code DVC hashed as its dependency.
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
if [ -n "${UNIEXO_PYTHON:-}" ]; then
  py=$UNIEXO_PYTHON
elif [ -x "$root/.venv/bin/python" ]; then
  py=$root/.venv/bin/python
else
  py=python
fi
# torch's OpenMP workers spin after each parallel region by default, taking the cores the C MuJoCo engine's threads
# need between substeps: 1,112 vs 1,866 policy steps/s at 64 envs on 2 cores (env_throughput_cpu_engines.json)
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"
PYTHONPATH="$root/src${PYTHONPATH:+:$PYTHONPATH}" exec "$py" "$@"
