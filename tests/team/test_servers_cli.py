"""`make team-servers-up` / `team-env` / `team-servers-down`: the helper a team member runs by hand."""

from __future__ import annotations

import json
import os
import shutil
import socket
import sys
import tempfile
from pathlib import Path

import pytest

from tests.team.conftest import REPO, _require_installed, run, servers

pytestmark = pytest.mark.slow


def listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1)
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_make_targets_start_describe_and_stop_by_pid():
    _require_installed()
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    directory = Path(tempfile.mkdtemp(prefix="uniexo-team-cli-"))
    # Port 0: any free port, so this never meets a developer's running setup.
    env = dict(os.environ, UNIEXO_PG_PORT="0", UNIEXO_S3_PORT="0")
    make = [
        "make",
        "-s",
        "-f",
        str(REPO / "mk/team.mk"),
        f"BIN={Path(sys.executable).parent}",
        f"TEAM_DIR={directory}",
        "MLFLOW_PORT=0",
    ]
    try:
        up = run([*make, "team-servers-up"], REPO, env, timeout=300)
        exports = dict(
            line.removeprefix("export ").split("=", 1) for line in up.stdout.splitlines() if line.startswith("export ")
        )
        assert run([*make, "team-env"], REPO, env).stdout.strip() == up.stdout.strip()
        state = servers.State.load(directory)
        assert (
            exports["MLFLOW_TRACKING_URI"] == state.tracking_uri and exports["UNIEXO_S3_ENDPOINT"] == state.s3_endpoint
        )
        assert (
            json.loads((directory / "state.json").read_text())["procs"]
            and (directory / "state.json").stat().st_mode & 0o077 == 0
        )
        ports = [state.pg_port, state.s3_port, state.mlflow_port]
        assert all(listening(p) for p in ports)
        status = run([*make, "team-servers-status"], REPO, env).stdout
        assert status.count("running") == 3 and "not running" not in status
        procs = list(state.procs)
    finally:
        run([*make, "team-servers-down"], REPO, env, check=False)
    assert not any(servers._alive(p) for p in procs)
    assert not any(listening(p) for p in ports)
    assert "no servers running" in run([*make, "team-servers-status"], REPO, env).stdout
    shutil.rmtree(directory, ignore_errors=True)
