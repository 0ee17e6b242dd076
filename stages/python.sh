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
PYTHONPATH="$root/src${PYTHONPATH:+:$PYTHONPATH}" exec "$py" "$@"
