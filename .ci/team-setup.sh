#!/usr/bin/env bash
# What tests/team/ needs beyond the project's own install: Debian's PostgreSQL server binaries and,
# in .venv, the `team` extra (moto's S3 server, DVC's S3 remote, the PostgreSQL driver, boto3).
# The tests start and stop the servers themselves; this only installs.
set -euo pipefail
cd "$(dirname "$0")/.."

TEAM_PINS=("moto[server]==5.2.1" "dvc-s3==3.3.0" "psycopg2-binary==2.9.13" "boto3==1.43.117")

if ls /usr/lib/postgresql/*/bin/postgres >/dev/null 2>&1; then
  echo "team-setup: PostgreSQL server present: $(ls -d /usr/lib/postgresql/*/bin | tr '\n' ' ')"
elif [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "team-setup: installing PostgreSQL from Debian's packages"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends postgresql >/dev/null
else
  echo "team-setup: warning: no PostgreSQL server and cannot apt-get install it; tests/team will skip" >&2
fi

# Into the project's venv (created here if `make` has not yet; `make test` then adds the project).
test -x .venv/bin/python || "${PYTHON:-python3.11}" -m venv .venv
.venv/bin/python -m pip install -q "${TEAM_PINS[@]}"
.venv/bin/python -c "import moto.server, dvc_s3, psycopg2, boto3; print('team-setup: python packages ok')"
