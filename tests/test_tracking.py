"""StageRun: one MLflow run per stage execution, and a stage that survives its tracking failing.

The "server down" cases use a real dead endpoint (a loopback port nothing listens on), run the
stage in a subprocess to see its exit code and stderr, and re-log through the `uniexo relog`
command into an embedded sqlite store. tests/team/ repeats this against real servers.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from uniexo import tracking
from uniexo.tracking import PENDING_DIR, StageRun, pending, relog_pending

REPO = Path(__file__).resolve().parents[1]

# A stage in miniature: its work (an output file), metrics, a small artifact, then the exit.
STAGE = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    from uniexo.tracking import StageRun

    with StageRun("retarget", params={"retarget": {"workers": 2}, "seed": 0}, profile="smoke") as run:
        Path("out").mkdir(exist_ok=True)
        Path("out/result.txt").write_text("the stage's work\\n")
        Path("report.json").write_text('{"frames": 1234}\\n')
        run.log_metrics({"frames": 1234, "error_m": 0.25})
        run.log_metrics({"error_m": 0.125}, step=1)
        run.log_artifact("report.json")
    print("stage done", flush=True)
    """
)


def dead_uri() -> str:
    """An HTTP tracking URI on a loopback port that nothing listens on."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    return f"http://127.0.0.1:{port}"


def run_py(cwd: Path, code: str, uri: str, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MLFLOW_TRACKING_URI=uri, PYTHONPATH=str(REPO / "src"))
    return subprocess.run([sys.executable, *(["-c", code] if code else []), *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=180)


def sqlite_uri(tmp_path: Path) -> str:
    return f"sqlite:///{tmp_path / 'mlflow.db'}"


def runs(uri: str, include_deleted: bool = False):
    from mlflow.entities import ViewType
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(tracking.experiment_name())
    if exp is None:
        return client, []
    view = ViewType.ALL if include_deleted else ViewType.ACTIVE_ONLY
    return client, client.search_runs([exp.experiment_id], run_view_type=view)


def test_online_run_logs_params_metrics_tags_and_artifact(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    uri = sqlite_uri(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    (tmp_path / "report.json").write_text('{"frames": 7}\n')
    with StageRun("stitch", params={"stitch": {"num_sequences": 3}}, profile="smoke", tags={"extra": "yes"}) as run:
        run.log_metrics({"sequences": 3, "not_a_number": "x"})
        run.log_artifact(tmp_path / "report.json", "reports")
        run.set_tags({"worst": "seq_1"})
    assert not run.offline and run.run_id
    client, found = runs(uri)
    assert [r.info.run_id for r in found] == [run.run_id]
    r = found[0]
    assert r.info.status == "FINISHED"
    assert r.data.metrics == {"sequences": 3.0}
    assert r.data.params["stitch.num_sequences"] == "3"
    assert r.data.tags["dvc.stage"] == "stitch" and r.data.tags["profile"] == "smoke"
    assert r.data.tags["extra"] == "yes" and r.data.tags["worst"] == "seq_1"
    assert "mlflow.source.git.commit" in r.data.tags
    assert [a.path for a in client.list_artifacts(run.run_id, "reports")] == ["reports/report.json"]
    assert not (tmp_path / PENDING_DIR).exists()


def test_stage_exception_propagates_and_run_is_failed(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    uri = sqlite_uri(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    with pytest.raises(ZeroDivisionError):
        with StageRun("data", profile="smoke") as run:
            1 / 0
    _, found = runs(uri)
    assert [r.info.status for r in found] == ["FAILED"] and found[0].info.run_id == run.run_id


def test_dead_server_one_message_outputs_intact_exit_0_then_relog(tmp_path):
    uri = dead_uri()
    res = run_py(tmp_path, STAGE, uri)
    assert res.returncode == 0, res.stderr
    assert "stage done" in res.stdout
    assert (tmp_path / "out/result.txt").read_text() == "the stage's work\n"
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr  # one clear message, no traceback, no retry noise
    assert uri in lines[0] and "uniexo relog" in lines[0] and "outputs are intact" in lines[0]
    assert "connection refused" in lines[0]
    journals = pending(tmp_path)
    assert len(journals) == 1
    data = json.loads(journals[0].read_text())
    assert data["status"] == "FINISHED" and data["run_id"] is None
    assert [m[:3] for m in data["metrics"]] == [["frames", 1234.0, 0], ["error_m", 0.25, 0], ["error_m", 0.125, 1]]

    # The artifact was copied: changing the original before relog does not change what is logged.
    (tmp_path / "report.json").write_text("changed later\n")

    # Still down: relog says so in one line, exits 1, and keeps the journal.
    res = run_py(tmp_path, "", uri, "-m", "uniexo.cli", "relog")
    assert res.returncode == 1
    assert [ln for ln in res.stderr.splitlines() if ln.strip()][-1].startswith("error: re-logging")
    assert pending(tmp_path) == journals
    assert not list((tmp_path / PENDING_DIR).glob("*.relogging-*"))

    # Back up (here: an embedded store): `uniexo relog` replays it as an ordinary run.
    good = sqlite_uri(tmp_path)
    res = run_py(tmp_path, "", good, "-m", "uniexo.cli", "relog")
    assert res.returncode == 0, res.stderr
    assert "re-logged 1 run(s)" in res.stdout
    assert pending(tmp_path) == [] and list((tmp_path / PENDING_DIR).iterdir()) == []
    client, found = runs(good)
    assert len(found) == 1
    r = found[0]
    assert r.info.status == "FINISHED" and r.data.tags["uniexo.relogged_from"] == journals[0].name
    assert r.data.params["retarget.workers"] == "2" and r.data.tags["dvc.stage"] == "retarget"
    assert r.data.metrics == {"frames": 1234.0, "error_m": 0.125}
    assert [(m.step, m.value) for m in client.get_metric_history(r.info.run_id, "error_m")] == [(0, 0.25), (1, 0.125)]
    local = client.download_artifacts(r.info.run_id, "report.json", str(tmp_path / "dl"))
    assert Path(local).read_text() == '{"frames": 1234}\n'
    res = run_py(tmp_path, "", good, "-m", "uniexo.cli", "relog")
    assert res.returncode == 0 and "nothing to re-log" in res.stdout


def test_failure_mid_run_relog_replaces_the_half_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    uri = sqlite_uri(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    real = tracking._log_metrics
    calls = {"n": 0}

    def flaky(client, run_id, rows):
        calls["n"] += 1
        if calls["n"] == 2:
            raise ConnectionError("server went away")
        real(client, run_id, rows)

    monkeypatch.setattr(tracking, "_log_metrics", flaky)
    with StageRun("stitch", profile="smoke") as run:
        run.log_metrics({"a": 1.0})
        run.log_metrics({"b": 2.0})  # fails: from here on only the journal records
        run.log_metrics({"c": 3.0})
    monkeypatch.setattr(tracking, "_log_metrics", real)
    half = run.run_id
    assert run.offline and half and run.pending_path and run.pending_path.exists()
    _, found = runs(uri)
    assert [(r.info.run_id, r.info.status, r.data.metrics) for r in found] == [(half, "RUNNING", {"a": 1.0})]

    new_ids = relog_pending()
    _, found = runs(uri)
    assert [r.info.run_id for r in found] == new_ids and new_ids[0] != half
    assert found[0].data.metrics == {"a": 1.0, "b": 2.0, "c": 3.0} and found[0].info.status == "FINISHED"
    client, everything = runs(uri, include_deleted=True)
    old = client.get_run(half)
    assert old.info.lifecycle_stage == "deleted" and old.data.tags["uniexo.superseded_by"] == new_ids[0]
    assert len(everything) == 2


def test_tracking_uri_default_and_override(tmp_path, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    assert tracking.tracking_uri(tmp_path) == f"sqlite:///{(tmp_path / 'mlflow.db').resolve()}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "http://team:5000")
    assert tracking.tracking_uri(tmp_path) == "http://team:5000"


def test_relog_killed_midway_is_resumed_without_duplicates(tmp_path, monkeypatch):
    """A journal left claimed by a dead relog goes back to pending; its half-run is removed."""
    monkeypatch.chdir(tmp_path)
    uri = sqlite_uri(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    monkeypatch.setattr(tracking, "_client", lambda root=None: (_ for _ in ()).throw(ConnectionError("down")))
    with StageRun("data", profile="smoke") as run:
        run.log_metrics({"clips": 5})
    monkeypatch.undo()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    journal = run.pending_path
    # Simulate a relog process that created its run and then died (its PID no longer exists).
    client = tracking._client()
    exp = tracking._experiment_id(client)
    half = client.create_run(exp).info.run_id
    data = json.loads(journal.read_text())
    data["relog_attempts"] = [half]
    dead_pid = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True).stdout.strip()
    journal.with_suffix(f".relogging-{dead_pid}").write_text(json.dumps(data))
    journal.unlink()
    assert pending(tmp_path) == []

    new = relog_pending()
    _, found = runs(uri)
    assert [r.info.run_id for r in found] == new and found[0].data.metrics == {"clips": 5.0}
    assert client.get_run(half).info.lifecycle_stage == "deleted"
    assert list((tmp_path / PENDING_DIR).iterdir()) == []
