"""Real team servers for the tests in this folder, started once per session on 127.0.0.1.

PostgreSQL (Debian's server, a throw-away cluster), moto's S3 server and `mlflow server` come from
scripts/team/servers.py, the same helper `make team-servers-up` uses, and are stopped by their
PIDs at the end. Tests skip (with the reason) only where a server cannot be installed here.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def load_servers():
    spec = importlib.util.spec_from_file_location("uniexo_team_servers", REPO / "scripts/team/servers.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


servers = load_servers()


def _require_installed() -> None:
    for module, pin in (("psycopg2", "psycopg2-binary"), ("boto3", "boto3"), ("moto", "moto[server]")):
        if importlib.util.find_spec(module) is None:
            pytest.skip(f"{module} is not installed in {sys.executable}: pip install {pin} (see .ci/team-setup.sh)")
    try:
        servers.postgres_bindir()
    except servers.ServerError as err:
        pytest.skip(str(err))


@pytest.fixture(scope="session")
def team():
    """The running servers' State (ports, URIs, client environment via .env())."""
    _require_installed()
    # Not pytest's tmp_path: its folders are 0700 root's, and PostgreSQL runs as `postgres`.
    directory = Path(tempfile.mkdtemp(prefix="uniexo-team-"))
    t0 = time.monotonic()
    state = servers.start(directory, durable=False, log=lambda m: print(f"[team] {m}"))
    print(f"[team] servers up in {time.monotonic() - t0:.1f} s: {state.tracking_uri}, s3 {state.s3_endpoint}")
    procs = list(state.procs)
    yield state
    servers.stop(state)
    left = [p.name for p in procs if servers._alive(p)]
    shutil.rmtree(directory, ignore_errors=True)
    assert not left, f"servers still running after stop: {left}"


def client_env(team, **extra: str) -> dict[str, str]:
    """A client's environment: this venv first on PATH, the repo's code, the team servers."""
    env = dict(os.environ)
    env.update(team.env())
    env["PATH"] = f"{Path(sys.executable).parent}:{env.get('PATH', '')}"
    env["PYTHONPATH"] = str(REPO / "src")
    env["MUJOCO_GL"] = "disable"
    env.update(extra)
    return env


def run(
    cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 600, check: bool = True
) -> subprocess.CompletedProcess:
    res = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if check and res.returncode != 0:
        raise AssertionError(
            f"{' '.join(cmd)} (in {cwd}) exited {res.returncode}:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
        )
    return res
