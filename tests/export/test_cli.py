import json

from typer.testing import CliRunner

from uniexo.cli import app


def test_export_and_deploy_dry_run_subcommands(checkpoint, tmp_path, monkeypatch):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(app, ["export", str(checkpoint), "--out", str(tmp_path / "b"), "--run-id", "r1"])
    assert r.exit_code == 0, r.output
    info = json.loads(r.output[r.output.index("\n{") + 1:] if not r.output.startswith("{") else r.output)
    assert info["registry"]["version"] == 1 and info["parity_max_abs_err"] <= 1e-5
    r = CliRunner().invoke(app, ["deploy", str(tmp_path / "b"), "--host", "pi5", "--user", "pi", "--dry-run"])
    assert r.exit_code == 0, r.output
    assert "[dry-run]" in r.output and "systemctl restart uniexo-exo" in r.output and info["bundle_sha256"] in r.output
    r = CliRunner().invoke(app, ["export", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "not found" in r.output
