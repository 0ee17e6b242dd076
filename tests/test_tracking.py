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
from uniexo.tracking import PENDING_DIR, StageRun, pending, relog_pending, stage_run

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
    return subprocess.run(
        [sys.executable, *(["-c", code] if code else []), *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=180,
    )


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
    real = stage_run._log_metrics
    calls = {"n": 0}

    def flaky(client, run_id, rows):
        calls["n"] += 1
        if calls["n"] == 2:
            raise ConnectionError("server went away")
        real(client, run_id, rows)

    monkeypatch.setattr(stage_run, "_log_metrics", flaky)
    with StageRun("stitch", profile="smoke") as run:
        run.log_metrics({"a": 1.0})
        run.log_metrics({"b": 2.0})  # fails: from here on only the journal records
        run.log_metrics({"c": 3.0})
    monkeypatch.setattr(stage_run, "_log_metrics", real)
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
    monkeypatch.setattr(stage_run, "tracking_client", lambda root=None: (_ for _ in ()).throw(ConnectionError("down")))
    with StageRun("data", profile="smoke") as run:
        run.log_metrics({"clips": 5})
    monkeypatch.undo()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    journal = run.pending_path
    # Simulate a relog process that created its run and then died (its PID no longer exists).
    client = tracking.tracking_client()
    exp = tracking.experiment_id(client)
    half = client.create_run(exp).info.run_id
    data = json.loads(journal.read_text())
    data["relog_attempts"] = [half]
    dead_pid = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    ).stdout.strip()
    journal.with_suffix(f".relogging-{dead_pid}").write_text(json.dumps(data))
    journal.unlink()
    assert pending(tmp_path) == []

    new = relog_pending()
    _, found = runs(uri)
    assert [r.info.run_id for r in found] == new and found[0].data.metrics == {"clips": 5.0}
    assert client.get_run(half).info.lifecycle_stage == "deleted"
    assert list((tmp_path / PENDING_DIR).iterdir()) == []


# -- the dashboard: experiment kind, one parent per execution, dataset inputs (issue 17) ---------


def test_experiment_opens_on_runs_when_created_and_when_it_existed(tmp_path, monkeypatch):
    from mlflow.tracking import MlflowClient

    monkeypatch.chdir(tmp_path)
    uri = sqlite_uri(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    client = MlflowClient(tracking_uri=uri)
    old = client.create_experiment("older")  # made before this code: no kind tag
    assert "mlflow.experimentKind" not in client.get_experiment(old).tags
    monkeypatch.setenv("MLFLOW_EXPERIMENT_NAME", "older")
    with StageRun("data", profile="smoke", execution=None):
        pass
    assert client.get_experiment(old).tags["mlflow.experimentKind"] == "custom_model_development"
    monkeypatch.setenv("MLFLOW_EXPERIMENT_NAME", "fresh")
    with StageRun("data", profile="smoke", execution=None):
        pass
    assert client.get_experiment_by_name("fresh").tags["mlflow.experimentKind"] == "custom_model_development"


def _saved_view(client, exp_id: str) -> dict:
    """The uniexo view as MLflow 3.18's UI reads it: an envelope with a string `state` holding JSON."""
    envelope = json.loads(client.get_experiment(exp_id).tags[tracking.RUNS_VIEW_TAG_PREFIX + tracking.RUNS_VIEW_ID])
    assert isinstance(envelope["name"], str) and isinstance(envelope["createdAt"], int)
    return dict(envelope, state=json.loads(envelope["state"]))


def test_runs_view_is_saved_on_new_and_existing_experiments_once(tmp_path, monkeypatch):
    from mlflow.tracking import MlflowClient

    monkeypatch.chdir(tmp_path)
    uri = sqlite_uri(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    client = MlflowClient(tracking_uri=uri)
    old = client.create_experiment("older")  # made before this code: no view
    monkeypatch.setenv("MLFLOW_EXPERIMENT_NAME", "older")
    with StageRun("data", profile="smoke", execution=None) as run:
        pass
    view = _saved_view(client, old)
    assert view["name"] == "uniexo training" and view["createdBy"] == "uniexo"
    columns = [
        "tags.`dvc.stage`",
        "params.`profile`",
        "metrics.`train/mean_reward`",
        "metrics.`train/mean_episode_length`",
        "metrics.`heldout/coverage`",
        "metrics.`heldout/termination_rate`",
        "metrics.`steps_per_s`",
        "metrics.`stage_seconds`",
    ]
    assert view["state"]["selectedColumns"] == columns
    assert view["state"]["columnOrder"][3:-1] == columns and set(view["state"]["columnWidths"]) == set(columns)
    assert run.runs_view_url() == (
        f"http://127.0.0.1:5000/#/experiments/{old}/runs?workflowType=machine_learning"
        "&viewStateShareKey=uniexo-training"
    )
    with StageRun("retarget", profile="smoke", execution=None):
        pass
    assert _saved_view(client, old) == view  # idempotent: not rewritten (its updatedAt stays)
    monkeypatch.setenv("MLFLOW_EXPERIMENT_NAME", "fresh")
    with StageRun("data", profile="smoke", execution=None):
        pass
    assert _saved_view(client, client.get_experiment_by_name("fresh").experiment_id)["state"] == view["state"]


def test_runs_view_of_an_older_uniexo_is_refreshed_a_labs_own_is_kept(tmp_path, monkeypatch):
    from mlflow.tracking import MlflowClient

    monkeypatch.chdir(tmp_path)
    uri = sqlite_uri(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    client = MlflowClient(tracking_uri=uri)
    key = tracking.RUNS_VIEW_TAG_PREFIX + tracking.RUNS_VIEW_ID
    stale = {"name": "uniexo training", "createdAt": 1, "updatedAt": 1, "state": '{"selectedColumns":[]}'}
    ours, theirs = client.create_experiment("ours"), client.create_experiment("theirs")
    client.set_experiment_tag(ours, key, json.dumps(dict(stale, createdBy="uniexo")))
    client.set_experiment_tag(theirs, key, json.dumps(stale))  # the UI's "Overwrite view" writes no createdBy
    for name in ("ours", "theirs"):
        monkeypatch.setenv("MLFLOW_EXPERIMENT_NAME", name)
        with StageRun("data", profile="smoke", execution=None):
            pass
    refreshed = _saved_view(client, ours)
    assert refreshed["state"] == tracking.runs_view_state() and refreshed["createdAt"] == 1
    assert refreshed["updatedAt"] > 1
    assert json.loads(client.get_experiment(theirs).tags[key]) == stale


def test_stage_runs_of_one_execution_nest_under_one_parent(tmp_path, monkeypatch):
    from uniexo.execution import Execution

    monkeypatch.chdir(tmp_path)
    uri = sqlite_uri(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    first, second = Execution("dvc-1-1", "repro-a", None, None), Execution("dvc-2-2", "repro-b", None, None)
    made = []
    for execution, stage in ((first, "data"), (first, "retarget"), (second, "data")):
        with StageRun(stage, profile="smoke", execution=execution) as run:
            run.log_metrics({"x": 1})
        made.append(run)
    client, found = runs(uri)
    parents = {r.info.run_name: r for r in found if r.data.tags.get("uniexo.kind") == "execution"}
    assert set(parents) == {"repro-a", "repro-b"}
    assert made[0].parent_run_id == made[1].parent_run_id == parents["repro-a"].info.run_id
    assert made[2].parent_run_id == parents["repro-b"].info.run_id
    for run in made:
        assert client.get_run(run.run_id).data.tags["mlflow.parentRunId"] == run.parent_run_id
    assert parents["repro-a"].info.status == "FINISHED"
    exp = client.get_experiment_by_name(tracking.experiment_name()).experiment_id
    assert (
        made[0].dashboard_url()
        == f"http://127.0.0.1:5000/#/experiments/{exp}/runs/{parents['repro-a'].info.run_id}?workflowType=machine_learning"
    )


def test_stages_under_one_dvc_process_share_an_execution(tmp_path):
    """Two stage processes started by one `dvc` (here a stand-in script of that name) get one key."""
    probe = "from uniexo.execution import current_execution as c; e = c(); print(e.key if e else None)"
    fake = tmp_path / "bin" / "dvc"
    fake.parent.mkdir()
    fake.write_text(f"#!/bin/sh\necho $$\n'{sys.executable}' -c '{probe}'\nsh -c \"'{sys.executable}' -c '{probe}'\"\n")
    fake.chmod(0o755)
    env = dict(os.environ, PYTHONPATH=str(REPO / "src"))
    env.pop("UNIEXO_EXECUTION", None)
    out = subprocess.run([str(fake)], capture_output=True, text=True, env=env, timeout=60, check=True).stdout.split()
    pid, a, b = out
    assert a == b and a.startswith(f"dvc-{pid}-")
    alone = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=60
    ).stdout.strip()
    assert alone == "None"


def test_inputs_are_logged_as_datasets_with_dvc_md5(tmp_path, monkeypatch):
    import hashlib

    import pyarrow as pa
    import pyarrow.parquet as pq

    monkeypatch.chdir(tmp_path)
    uri = sqlite_uri(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    (tmp_path / "artifacts" / "retarget").mkdir(parents=True)
    table = tmp_path / "artifacts" / "retarget" / "train.parquet"
    pq.write_table(pa.table({"t": [0.0, 0.01, 0.02], "clip": ["a", "a", "a"]}), table)
    with StageRun("stitch", profile="smoke", execution=None) as run:
        run.log_inputs(["artifacts/retarget", "artifacts/missing"])
    client, (r,) = runs(uri)
    (ds,) = [d.dataset for d in r.inputs.dataset_inputs]
    assert ds.name == "artifacts/retarget/train.parquet"
    assert ds.digest == hashlib.md5(table.read_bytes()).hexdigest()
    assert json.loads(ds.profile)["num_rows"] == 3 and "clip" in ds.schema


def test_killed_run_is_marked_failed_on_the_next_start(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    uri = sqlite_uri(tmp_path)
    killed = textwrap.dedent(
        """
        import os, signal
        from uniexo.tracking import StageRun
        with StageRun("retarget", profile="smoke", execution=None) as run:
            print(run.run_id, flush=True)
            os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    res = run_py(tmp_path, killed, uri)
    assert res.returncode == -9
    dead = res.stdout.strip()
    client, found = runs(uri)
    assert [r.info.status for r in found] == ["RUNNING"]
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    with StageRun("retarget", profile="smoke", execution=None) as run:
        assert client.get_run(run.run_id).info.status == "RUNNING"  # a live run is left alone
    old = client.get_run(dead)
    assert old.info.status == "FAILED" and "killed" in old.data.tags["uniexo.failed_reason"]


def test_one_corrupt_journal_does_not_block_the_others(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    uri = sqlite_uri(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    monkeypatch.setattr(stage_run, "tracking_client", lambda root=None: (_ for _ in ()).throw(ConnectionError("down")))
    for stage in ("data", "retarget"):
        with StageRun(stage, profile="smoke", execution=None) as run:
            run.log_metrics({"n": 1})
    monkeypatch.undo()
    monkeypatch.chdir(tmp_path)
    first, second = pending(tmp_path)
    first.write_text('{"stage": "data", "tags": {')  # truncated by a full disk, say
    res = run_py(tmp_path, "", uri, "-m", "uniexo.cli", "relog")
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert "re-logged 1 run(s)" in res.stdout
    assert f"skipped {first.name}: not a readable JSON journal" in res.stderr
    assert pending(tmp_path) == [] and (tmp_path / PENDING_DIR / (first.name + ".corrupt")).exists()
    _, found = runs(uri)
    assert [r.data.tags["dvc.stage"] for r in found] == ["retarget"]
