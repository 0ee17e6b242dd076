"""MLflow against the team servers: PostgreSQL backend store, artifacts proxied to S3 (moto).

Shows: two stage runs logged from two processes at once land as two runs with their metrics and
artifacts (the artifacts really in the bucket); a dead server or a dead artifact store gives one
clear message, outputs intact, exit code 0, and `uniexo relog` later puts the run on the server.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import textwrap
import time
import uuid
from pathlib import Path

import pytest

from tests.team.conftest import client_env, run, servers

pytestmark = pytest.mark.slow

WORKER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from uniexo.tracking import StageRun

    index, go = int(sys.argv[1]), Path(sys.argv[2])
    Path("ready").write_text("1")
    while not go.exists():  # start both runs at the same moment
        time.sleep(0.01)
    tags = {"test.worker": str(index)}
    with StageRun("retarget", params={"retarget": {"workers": index}}, profile="smoke", tags=tags) as run:
        Path("out.txt").write_text(f"output of worker {index}\\n")
        for step in range(5):
            run.log_metrics({"loss": 1.0 / (index + step + 1), "worker": index}, step=step)
            time.sleep(0.2)
        run.log_artifact("out.txt", "outputs")
    print(run.run_id, run.offline, flush=True)
    """
)

STAGE = textwrap.dedent(
    """
    from pathlib import Path
    from uniexo.tracking import StageRun

    with StageRun("stitch", params={"stitch": {"num_sequences": 3}}, profile="smoke") as run:
        Path("result.txt").write_text("the stage's work\\n")
        run.log_metrics({"sequences": 3, "minutes": 0.5})
        run.log_artifact("result.txt")
    print("stage done", flush=True)
    """
)


def mlflow_client(uri: str):
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=uri)


def experiment_runs(uri: str, name: str):
    client = mlflow_client(uri)
    exp = client.get_experiment_by_name(name)
    assert exp is not None, f"experiment {name} not on {uri}"
    return client, client.search_runs([exp.experiment_id])


def dead_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bucket_keys(team, prefix: str) -> list[str]:
    resp = servers.s3_client(team).list_objects_v2(Bucket=team.bucket, Prefix=prefix)
    return sorted(o["Key"] for o in resp.get("Contents", []))


def test_backend_store_is_postgresql(team):
    import psycopg2

    conn = psycopg2.connect(
        host="127.0.0.1", port=team.pg_port, user="uniexo", password=team.pg_password, dbname="mlflow"
    )
    with conn, conn.cursor() as cur:  # MLflow migrated its schema into PostgreSQL, not elsewhere
        cur.execute(
            "SELECT count(*) FROM information_schema.tables WHERE table_name IN ('runs', 'metrics', 'experiments')"
        )
        assert cur.fetchone()[0] == 3
    conn.close()


def test_two_processes_log_two_runs_at_once(team, tmp_path):
    experiment = f"concurrent-{uuid.uuid4().hex[:8]}"  # fresh: both processes race to create it
    env = client_env(team, MLFLOW_EXPERIMENT_NAME=experiment)
    go = tmp_path / "go"
    procs = []
    for i in (1, 2):
        cwd = tmp_path / f"worker{i}"
        cwd.mkdir()
        procs.append(
            (
                cwd,
                subprocess.Popen(
                    [sys.executable, "-c", WORKER, str(i), str(go)],
                    cwd=cwd,
                    env=env,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.PIPE,
                    text=True,
                ),
            )
        )
    deadline = time.monotonic() + 120
    while not all((cwd / "ready").exists() for cwd, _ in procs):
        assert time.monotonic() < deadline, "workers did not start"
        time.sleep(0.05)
    go.write_text("go")
    outs = [(cwd, p.communicate(timeout=180), p.returncode) for cwd, p in procs]
    for cwd, (out, err), rc in outs:
        assert rc == 0, err
        assert out.split()[-1] == "False", f"worker in {cwd} went offline:\n{err}"
        assert not (cwd / ".mlflow-pending").exists()

    client, found = experiment_runs(team.tracking_uri, experiment)
    assert len(found) == 2
    by_worker = {r.data.tags["test.worker"]: r for r in found}
    assert set(by_worker) == {"1", "2"}
    # They really overlapped in time.
    a, b = by_worker["1"].info, by_worker["2"].info
    assert a.start_time < b.end_time and b.start_time < a.end_time
    for index, r in ((1, by_worker["1"]), (2, by_worker["2"])):
        assert r.info.status == "FINISHED"
        assert r.data.params["retarget.workers"] == str(index)
        history = client.get_metric_history(r.info.run_id, "loss")
        assert [(m.step, m.value) for m in sorted(history, key=lambda m: m.step)] == [
            (s, pytest.approx(1.0 / (index + s + 1))) for s in range(5)
        ]
        local = client.download_artifacts(r.info.run_id, "outputs/out.txt", str(tmp_path / f"dl{index}"))
        assert Path(local).read_text() == f"output of worker {index}\n"
        keys = bucket_keys(team, "mlflow/")
        assert any(k.endswith(f"{r.info.run_id}/artifacts/outputs/out.txt") for k in keys), keys


def test_server_down_one_message_then_relog_to_server(team, tmp_path):
    experiment = f"relog-{uuid.uuid4().hex[:8]}"
    dead = f"http://127.0.0.1:{dead_port()}"
    res = run(
        [sys.executable, "-c", STAGE],
        tmp_path,
        client_env(team, MLFLOW_TRACKING_URI=dead, MLFLOW_EXPERIMENT_NAME=experiment),
    )
    assert "stage done" in res.stdout and (tmp_path / "result.txt").read_text() == "the stage's work\n"
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and dead in lines[0] and "uniexo relog" in lines[0], res.stderr
    assert len(list((tmp_path / ".mlflow-pending").glob("*.json"))) == 1

    res = run([sys.executable, "-m", "uniexo.cli", "relog"], tmp_path, client_env(team))
    assert "re-logged 1 run(s)" in res.stdout
    client, found = experiment_runs(team.tracking_uri, experiment)
    assert len(found) == 1 and found[0].data.metrics == {"sequences": 3.0, "minutes": 0.5}
    rid = found[0].info.run_id
    assert Path(client.download_artifacts(rid, "result.txt", str(tmp_path / "dl"))).read_text() == "the stage's work\n"
    assert bucket_keys(team, "mlflow/") and any(
        k.endswith(f"{rid}/artifacts/result.txt") for k in bucket_keys(team, "mlflow/")
    )
    assert not list((tmp_path / ".mlflow-pending").glob("*.json"))


def test_artifact_store_unreachable_then_relog(team, tmp_path):
    """The tracking server is up but its S3 store is not: the half-logged run is replaced on relog."""
    experiment = f"s3down-{uuid.uuid4().hex[:8]}"
    port = servers.free_port()
    broken = servers.start_mlflow(team, port=port, s3_endpoint=f"http://127.0.0.1:{dead_port()}", name="mlflow-deads3")
    try:
        uri = f"http://127.0.0.1:{port}"
        # The server answers 500 once its own S3 retries give up; on a loaded machine that can take
        # longer than the client's default 10 s, so this test waits long enough to see the answer.
        env = client_env(
            team, MLFLOW_TRACKING_URI=uri, MLFLOW_EXPERIMENT_NAME=experiment, MLFLOW_HTTP_REQUEST_TIMEOUT="60"
        )
        t0 = time.monotonic()
        res = run([sys.executable, "-c", STAGE], tmp_path, env)
        elapsed = time.monotonic() - t0
    finally:
        servers.stop_proc(broken)
    assert not servers._alive(broken)
    assert "stage done" in res.stdout and (tmp_path / "result.txt").read_text() == "the stage's work\n"
    lines = [
        ln for ln in res.stderr.splitlines() if ln.strip() and "View run" not in ln and "View experiment" not in ln
    ]
    assert len(lines) == 1 and "uniexo relog" in lines[0] and "HTTP 500" in lines[0], res.stderr
    assert elapsed < 120, f"a dead artifact store cost {elapsed:.0f} s"
    journal = json.loads(next((tmp_path / ".mlflow-pending").glob("*.json")).read_text())
    half = journal["run_id"]
    assert half, "the run was created before the artifact upload failed"

    run(
        [sys.executable, "-m", "uniexo.cli", "relog"], tmp_path, client_env(team, MLFLOW_TRACKING_URI=team.tracking_uri)
    )
    client, found = experiment_runs(team.tracking_uri, experiment)  # same PostgreSQL store, working S3
    assert len(found) == 1 and found[0].info.run_id != half
    assert found[0].data.metrics == {"sequences": 3.0, "minutes": 0.5}
    assert [a.path for a in client.list_artifacts(found[0].info.run_id)] == ["result.txt"]
    assert client.get_run(half).info.lifecycle_stage == "deleted"
