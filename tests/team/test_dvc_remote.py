"""The shared DVC remote on S3 (moto) and runs compared through the MLflow server, for real.

One smoke `dvc repro` in checkout A (logging to the team MLflow server), `git push` + `dvc push`;
a fresh clone B `dvc pull`s and `dvc status` is clean without re-running anything; B finds, through
the MLflow API, the run that produced its results and its metrics equal B's DVC metrics. The
remote's credentials come from the environment only; its endpoint goes to `.dvc/config.local`.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pytest
import yaml

from tests.team.conftest import REPO, client_env, run

pytestmark = pytest.mark.slow

GIT_ID = {
    "GIT_AUTHOR_NAME": "team-test",
    "GIT_AUTHOR_EMAIL": "t@example.invalid",
    "GIT_COMMITTER_NAME": "team-test",
    "GIT_COMMITTER_EMAIL": "t@example.invalid",
}


def configure_remote(checkout: Path, team, endpoint: str | None = None) -> None:
    """What docs/team.md tells a team member: the remote and its endpoint, local config only."""
    env = client_env(team)
    run(["dvc", "remote", "add", "--local", "--force", "--default", "team", team.dvc_remote_url], checkout, env)
    run(["dvc", "remote", "modify", "--local", "team", "endpointurl", endpoint or team.s3_endpoint], checkout, env)


def checkout_env(team, checkout: Path, **extra: str) -> dict[str, str]:
    return client_env(team, PYTHONPATH=str(checkout / "src"), MLFLOW_EXPERIMENT_NAME="team-repro", **GIT_ID, **extra)


def last_metrics_stage(dvcyaml: Path) -> tuple[str, list[str]]:
    """The last stage in dvc.yaml that writes metrics (the evaluation stage once it exists)."""
    stages = yaml.safe_load(dvcyaml.read_text())["stages"]
    with_metrics = [
        (name, [next(iter(m)) if isinstance(m, dict) else m for m in s.get("metrics", [])])
        for name, s in stages.items()
        if s.get("metrics")
    ]
    assert with_metrics, f"{dvcyaml}: no stage declares metrics"
    return with_metrics[-1]


def flat(d: dict, prefix: str = "") -> dict[str, float]:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flat(v, f"{key}."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[key] = float(v)
    return out


@pytest.fixture(scope="session")
def team_checkouts(team, tmp_path_factory):
    """(A, B, timings): A ran the one smoke repro and pushed; B is a fresh clone that pulled."""
    root = tmp_path_factory.mktemp("team_dvc")
    origin, a, b = root / "origin.git", root / "a", root / "b"
    env0 = client_env(team, **GIT_ID)
    head = run(["git", "rev-parse", "HEAD"], REPO, env0).stdout.strip()
    run(["git", "clone", "-q", "--bare", str(REPO), str(origin)], root, env0)
    run(["git", "clone", "-q", str(origin), str(a)], root, env0)
    run(["git", "checkout", "-q", head], a, env0)  # this commit, whichever branch the repo is on
    run(["git", "checkout", "-q", "-B", "team-test"], a, env0)
    configure_remote(a, team)
    timings = {}
    env_a = checkout_env(team, a)
    t0 = time.monotonic()
    repro = run(["dvc", "repro"], a, env_a, timeout=1500)
    timings["repro_s"] = time.monotonic() - t0
    (root / "repro.log").write_text(repro.stdout + repro.stderr)
    assert "uniexo relog" not in repro.stderr, f"stages could not log to the team server:\n{repro.stderr[-3000:]}"
    run_commit = run(["git", "rev-parse", "HEAD"], a, env_a).stdout.strip()
    run(["git", "add", "dvc.lock", *[p for p in ("reports",) if (a / p).exists()]], a, env_a)
    # --allow-empty: when the repository's committed dvc.lock and reports already equal this run's
    # (the smoke pipeline is deterministic), there is nothing new to commit, and that is fine.
    run(["git", "commit", "-q", "--allow-empty", "-m", "smoke results"], a, env_a)
    run(["git", "push", "-q", "origin", "team-test"], a, env_a)
    t0 = time.monotonic()
    run(["dvc", "push"], a, env_a)
    timings["push_s"] = time.monotonic() - t0

    run(["git", "clone", "-q", "--branch", "team-test", str(origin), str(b)], root, env0)
    configure_remote(b, team)
    env_b = checkout_env(team, b)
    t0 = time.monotonic()
    run(["dvc", "pull"], b, env_b)
    timings["pull_s"] = time.monotonic() - t0
    print(f"[team] dvc timings: {json.dumps({k: round(v, 1) for k, v in timings.items()})}")
    return a, b, run_commit, timings


def test_pull_in_fresh_clone_is_up_to_date_without_rerun(team, team_checkouts):
    a, b, _, _ = team_checkouts
    env_b = checkout_env(team, b)
    status = run(["dvc", "status", "--json"], b, env_b)
    assert json.loads(status.stdout) == {}, f"dvc status in the pulled clone is not clean:\n{status.stdout}"
    dry = run(["dvc", "repro", "--dry"], b, env_b)
    assert "Running stage" not in dry.stdout, dry.stdout
    lock = yaml.safe_load((b / "dvc.lock").read_text())["stages"]
    for stage in lock.values():
        for out in stage.get("outs", []):
            assert (b / out["path"]).exists(), f"{out['path']} missing after dvc pull"
            assert (a / out["path"]).exists()
    # Nothing ran in B: no MLflow journals, no local tracking store.
    assert not (b / ".mlflow-pending").exists() and not (b / "mlflow.db").exists()


def test_remote_config_keeps_credentials_out_of_the_repo(team, team_checkouts):
    a, b, _, _ = team_checkouts
    for checkout in (a, b):
        tracked = run(["git", "ls-files", "-z"], checkout, client_env(team)).stdout.split("\0")
        for rel in filter(None, tracked):
            path = checkout / rel
            if path.is_file() and path.stat().st_size < 1_000_000:
                text = path.read_text(errors="ignore")
                assert team.env()["AWS_SECRET_ACCESS_KEY"] not in text, f"secret in tracked {rel}"
        assert "team" not in (checkout / ".dvc/config").read_text()
        assert "endpointurl" in (checkout / ".dvc/config.local").read_text()


def test_metrics_compare_across_checkouts_through_mlflow(team, team_checkouts):
    from mlflow.tracking import MlflowClient

    a, b, run_commit, _ = team_checkouts
    stage, metric_files = last_metrics_stage(b / "dvc.yaml")
    shown = json.loads(run(["dvc", "metrics", "show", "--json"], b, checkout_env(team, b)).stdout)
    local = {}
    for rev in shown.values():
        for file, content in rev.get("data", {}).items():
            if file in metric_files:
                local.update(flat(content.get("data", {})))
    assert local, f"no metrics from {metric_files} in B: {shown}"

    client = MlflowClient(tracking_uri=team.tracking_uri)
    exp = client.get_experiment_by_name("team-repro")
    found = client.search_runs([exp.experiment_id], filter_string=f"tags.`dvc.stage` = '{stage}'")
    found = [
        r
        for r in found
        if r.data.tags["mlflow.source.git.commit"].startswith(run_commit) and "uniexo.relogged_from" not in r.data.tags
    ]
    assert len(found) == 1, [(r.info.run_id, r.data.tags) for r in found]
    logged = found[0].data.metrics
    common = sorted(set(logged) & set(local))
    assert common, f"stage {stage}: MLflow metrics {sorted(logged)} share no key with {metric_files} {sorted(local)}"
    assert {k: logged[k] for k in common} == pytest.approx({k: local[k] for k in common}, rel=1e-9)
    # B's commit is A's run commit plus the results: the run is found from B's history.
    parent = run(["git", "rev-parse", "HEAD~1"], b, client_env(team)).stdout.strip()
    assert parent == run_commit


def test_unreachable_remote_one_message_then_push_works(team, team_checkouts, tmp_path):
    """`dvc push` to a dead endpoint fails with DVC's message, leaves the cache intact; later it works."""
    import socket

    a, _, _, _ = team_checkouts
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        dead = f"http://127.0.0.1:{s.getsockname()[1]}"
    env = checkout_env(team, a)
    before = run(["dvc", "status", "--json"], a, env).stdout
    run(["dvc", "remote", "modify", "--local", "team", "endpointurl", dead], a, env)
    try:
        t0 = time.monotonic()
        res = run(["dvc", "push"], a, env, check=False, timeout=300)
        elapsed = time.monotonic() - t0
    finally:
        run(["dvc", "remote", "modify", "--local", "team", "endpointurl", team.s3_endpoint], a, env)
    assert res.returncode != 0
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("ERROR")]
    assert errors and dead.split("//")[1] in res.stderr, res.stderr
    assert elapsed < 240, f"dvc push to a dead remote took {elapsed:.0f} s"
    assert run(["dvc", "status", "--json"], a, env).stdout == before
    res = run(["dvc", "push"], a, env)
    assert "Everything is up to date" in res.stdout or "pushed" in res.stdout


def test_stage_in_dvc_repro_survives_dead_tracking_server(team, team_checkouts):
    """A real stage under `dvc repro` with MLflow down: exit 0, one warning, outputs recorded; relog later."""
    import socket

    from mlflow.tracking import MlflowClient

    a, _, _, _ = team_checkouts
    first = next(iter(yaml.safe_load((a / "dvc.yaml").read_text())["stages"]))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        dead = f"http://127.0.0.1:{s.getsockname()[1]}"
    res = run(
        ["dvc", "repro", "--force", "--single-item", first],
        a,
        checkout_env(team, a, MLFLOW_TRACKING_URI=dead),
        timeout=900,
    )
    warnings = [ln for ln in (res.stdout + res.stderr).splitlines() if "MLflow tracking at" in ln]
    assert len(warnings) == 1 and dead in warnings[0] and "uniexo relog" in warnings[0], res.stderr[-3000:]
    assert json.loads(run(["dvc", "status", "--json"], a, checkout_env(team, a)).stdout) == {}
    journals = list((a / ".mlflow-pending").glob("*.json"))
    assert len(journals) == 1

    res = run([sys.executable, "-m", "uniexo.cli", "relog"], a, checkout_env(team, a))
    assert "re-logged 1 run(s)" in res.stdout
    client = MlflowClient(tracking_uri=team.tracking_uri)
    exp = client.get_experiment_by_name("team-repro")
    relogged = client.search_runs(
        [exp.experiment_id], filter_string=f"tags.`uniexo.relogged_from` = '{journals[0].name}'"
    )
    assert len(relogged) == 1 and relogged[0].data.tags["dvc.stage"] == first and relogged[0].data.metrics
