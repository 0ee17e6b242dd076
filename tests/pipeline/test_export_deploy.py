"""The end of the DAG: `export` writes a verified bundle of the chosen controller; `deploy` checks it and writes
the flash plan without touching a network, or flashes when given a host; a bad bundle stops it."""

from __future__ import annotations

import json
import socket
import sys
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[2]
DEPLOY_SRC = REPO / "deploy" / "src"
if str(DEPLOY_SRC) not in sys.path:
    sys.path.insert(0, str(DEPLOY_SRC))


class FakeRun:
    """The StageRun surface the bodies use, recording instead of logging."""

    def __init__(self):
        self.metrics, self.tags = {}, {}

    def link_runs(self, stages, prefix=""):
        return {}

    def log_metrics(self, metrics, step=0):
        self.metrics.update(metrics)

    def set_tags(self, tags):
        self.tags.update(tags)

    def log_artifact(self, path, artifact_path=None):
        assert Path(path).exists()


def _ctx(name: str, **overrides):
    from uniexo.config import load_config
    from uniexo.pipeline.context import StageContext

    cfg = load_config(
        REPO / "params.yaml", overrides={"export.register": False, "deploy.hil_seconds": 2.0, **overrides}
    )
    return StageContext(stage=name, name=name, item=None, cfg=cfg, section=getattr(cfg, name), run=FakeRun())


@pytest.fixture()
def workdir(tmp_path, monkeypatch):
    """A checkout's artifacts: test clips (walk, run) and the two controllers of the exo stages."""
    from uniexo import artifacts
    from uniexo.export.bundle import synthetic_parity_windows
    from uniexo.export.hil import synthetic_gait_clips
    from uniexo.motion.schema import write_motion
    from uniexo.policies.exo_controller import ExoController, save_checkpoint

    monkeypatch.chdir(tmp_path)
    write_motion(artifacts.retarget_validation(), synthetic_gait_clips(3.0, 3.0, seed=1))
    for seed, path in ((0, artifacts.coadapt_exo_checkpoint()), (1, artifacts.predictor_checkpoint())):
        torch.manual_seed(seed)
        model = ExoController()
        model.set_normalizer(synthetic_parity_windows(model))
        path.parent.mkdir(parents=True, exist_ok=True)
        save_checkpoint(path, model, meta={"stage": path.parent.name})
    return tmp_path


@pytest.fixture()
def no_network(monkeypatch):
    def refuse(self, *args, **kwargs):
        raise AssertionError(f"network use: connect{args}")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", lambda *a, **k: refuse(None, *a))


def test_export_picks_the_controller_and_deploy_plans_offline(workdir, no_network):
    from uniexo import artifacts
    from uniexo.pipeline.deploy import PLAN_HOST, run_deploy
    from uniexo.pipeline.export import run_export
    from uniexo_pi.bundle import verify_bundle

    run_export(_ctx("export", **{"export.controller": "predictor"}))
    first = json.loads(artifacts.export_metrics().read_text())
    assert first["controller"] == "predictor" and first["checkpoint"] == "artifacts/predictor/model.pt"
    run_export(_ctx("export"))  # the default: the co-adapted controller
    report = json.loads(artifacts.export_metrics().read_text())
    assert report["controller"] == "coadapt" and report["checkpoint_sha256"] != first["checkpoint_sha256"]
    assert verify_bundle(artifacts.export_bundle())["bundle_sha256"] == report["bundle_sha256"]
    assert report["parity_max_abs_err"] <= 1e-5 and report["parity_windows"] > 100

    ctx = _ctx("deploy")
    run_deploy(ctx)
    plan = json.loads(artifacts.deploy_report().read_text())
    assert plan["mode"] == "plan" and plan["host"] == "" and plan["bundle_sha256"] == report["bundle_sha256"]
    checks = plan["checks"]
    assert checks["bundle_verified"] and checks["selftest_parity_max_abs_err"] <= 1e-5
    assert checks["hil"]["passed"] and checks["hil"]["ticks"] > 100 and checks["hil"]["fault"] is None
    commands = plan["plan"]["commands"]
    assert any("verify" in c for c in commands) and all(PLAN_HOST in c for c in commands if "ssh" in c)
    assert not any(str(workdir) in c or "uniexo-flash-" in c for c in commands)  # the same on any checkout
    text = artifacts.deploy_report().read_text()
    run_deploy(_ctx("deploy"))
    assert artifacts.deploy_report().read_text() == text  # a rerun writes the same report


def test_deploy_with_a_host_flashes_as_make_deploy_does(workdir, monkeypatch):
    from uniexo import artifacts
    from uniexo.export import flash as flash_module
    from uniexo.pipeline import deploy as deploy_module
    from uniexo.pipeline.deploy import run_deploy
    from uniexo.pipeline.export import run_export

    run_export(_ctx("export"))
    calls = []
    real = flash_module.flash

    def fake_flash(bundle, target, *, device_config=None, dry_run=False, echo=print):
        calls.append((target.host, target.user, dry_run))
        if dry_run:
            return real(bundle, target, device_config=device_config, dry_run=True, echo=echo)
        return {"host": target.host, "remote_bundle": "/home/pi/uniexo/bundles/x", "unit": "u", "commands": []}

    monkeypatch.setattr(deploy_module, "flash", fake_flash)  # where the stage looks it up
    monkeypatch.setenv("UNIEXO_PI_USER", "pi")
    run_deploy(_ctx("deploy", **{"deploy.host": "pi5.local"}))
    assert calls == [("pi5.local", None, True), ("pi5.local", "pi", False)]  # the plan, then the flash (env user)
    report = json.loads(artifacts.deploy_report().read_text())
    assert report["mode"] == "flash" and report["flashed"]["host"] == "pi5.local"


def test_a_tampered_bundle_stops_the_deploy(workdir):
    from uniexo import artifacts
    from uniexo.errors import InputError
    from uniexo.pipeline.deploy import run_deploy
    from uniexo.pipeline.export import run_export

    run_export(_ctx("export"))
    onnx = artifacts.export_bundle() / "policy.onnx"
    onnx.write_bytes(onnx.read_bytes() + b"\0")
    with pytest.raises(InputError, match="pre-flash check failed"):
        run_deploy(_ctx("deploy"))
    assert not artifacts.deploy_report().exists()


def test_export_without_the_controller_names_its_stage(tmp_path, monkeypatch):
    from uniexo.errors import InputError
    from uniexo.pipeline.export import run_export

    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match="dvc repro coadapt"):
        run_export(_ctx("export"))
