import json

from typer.testing import CliRunner

from uniexo.cli import app


def test_export_and_deploy_dry_run_subcommands(checkpoint, tmp_path, monkeypatch):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(app, ["export", str(checkpoint), "--out", str(tmp_path / "b"), "--run-id", "r1"])
    assert r.exit_code == 0, r.output
    info = json.loads(r.output[r.output.index("\n{") + 1 :] if not r.output.startswith("{") else r.output)
    assert info["registry"]["version"] == 1 and info["parity_max_abs_err"] <= 1e-5
    r = CliRunner().invoke(app, ["deploy", str(tmp_path / "b"), "--host", "pi5", "--user", "pi", "--dry-run"])
    assert r.exit_code == 0, r.output
    assert "[dry-run]" in r.output and "systemctl restart uniexo-exo" in r.output and info["bundle_sha256"] in r.output
    r = CliRunner().invoke(app, ["export", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "not found" in r.output


def test_export_with_unreachable_tracking_server_warns_once_and_writes_the_bundle(checkpoint, tmp_path, monkeypatch):
    """It hung for minutes in MLflow's default HTTP retries, then ended in a traceback."""
    import time

    from uniexo_pi.bundle import verify_bundle

    for k in ("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR", "MLFLOW_HTTP_REQUEST_TIMEOUT"):
        monkeypatch.setenv(k, "unset-me")  # (records the original, so what the client sets is undone afterwards)
        monkeypatch.delenv(k)  # MLflow's defaults, as in a fresh shell
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "http://127.0.0.1:9")  # nothing listens on the discard port
    monkeypatch.delenv("MLFLOW_REGISTRY_URI", raising=False)
    monkeypatch.chdir(tmp_path)
    t0 = time.monotonic()
    r = CliRunner().invoke(app, ["export", str(checkpoint), "--out", str(tmp_path / "b")])
    elapsed = time.monotonic() - t0
    assert r.exit_code == 0, r.output
    assert elapsed < 60
    err = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith("uniexo export: warning:") and "127.0.0.1:9" in err[0], r.stderr
    info = json.loads(r.stdout)
    assert info["registry"] is None and verify_bundle(tmp_path / "b")["bundle_sha256"] == info["bundle_sha256"]
