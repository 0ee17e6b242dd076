"""Stage `deploy`, the last of the DAG: pre-flash checks of the exported bundle, then the flash plan or the flash.

Checks, each of which fails the stage: the bundle's files against its manifest (the Pi's own
`uniexo_pi.bundle.verify_bundle`); its parity windows through this machine's onnxruntime
(`selftest`); `deploy.hil_seconds` of walking and running test-clip kinematics through the real
runtime loop with simulated IMUs and motors (`export.hil.replay`), whose moments must equal the
training-side network on the same windows; and the device config, when one is given.

With `deploy.host` empty (the default, and CI) the stage writes the flash plan, every command
`make deploy` would run (`export.flash.flash` as a dry run, for a placeholder host), and touches no
network. With a host it flashes the bundle as `make deploy HOST=...` does (user and key from
UNIEXO_PI_USER / UNIEXO_PI_KEY). Everything goes to reports/deploy.json.
"""

from __future__ import annotations

import re
import sys
import tempfile
from pathlib import Path

import numpy as np

from uniexo import artifacts
from uniexo.errors import InputError
from uniexo.export.flash import FlashTarget, flash
from uniexo.io import write_json
from uniexo.pipeline.context import StageContext
from uniexo.pipeline.export import CONTROLLERS
from uniexo_pi.bundle import load_bundle, verify_bundle
from uniexo_pi.cli import check_hardware_config
from uniexo_pi.config import load_config
from uniexo_pi.errors import DeployError
from uniexo_pi.policy import selftest

PLAN_HOST = "pi.invalid"  # the plan's placeholder host (RFC 2606: never resolves)
MOMENT_TOLERANCE = 1e-5  # the export's parity tolerance: runtime and training side compute the same network


def hil_check(bundle: Path, seconds: float, checkpoint: Path) -> dict:
    """Replay walk then run validation-clip kinematics through the runtime; its moments against the offline network."""
    import pyarrow.parquet as pq  # lazy: pyarrow is slow to import

    from uniexo.export.hil import (  # lazy: the HIL replay loads torch (~1.7 s)
        offline_command,
        replay,
        replay_kinematics,
    )

    angle, vel, _, source = replay_kinematics(artifacts.retarget_validation(), walk_s=seconds / 2, run_s=seconds / 2)
    with tempfile.TemporaryDirectory(prefix="uniexo-hil-") as tmp:
        res = replay(bundle, angle, vel, Path(tmp) / "session.parquet", tag="deploy_check")
        df = pq.read_table(res.log_path).to_pandas()
    ref = offline_command(checkpoint, df)
    idx = ref["index"]
    err = max(
        float(np.abs(df[f"moment_{leg}"].to_numpy()[idx] - ref["moment"][:, j]).max()) for j, leg in enumerate("lr")
    )
    out = {
        "seconds": seconds,
        "source": Path(source).as_posix(),
        "ticks": res.stats.ticks,
        "fault": res.stats.fault,
        "missed_deadlines": res.stats.missed_deadlines,
        "windows_compared": len(idx),
        "moment_max_abs_err": err,
        "passed": res.stats.fault is None and err <= MOMENT_TOLERANCE,
    }
    if not out["passed"]:
        raise InputError(bundle, f"HIL replay failed: fault {res.stats.fault}, moment error {err:.3g}", field="hil")
    return out


def device_config_check(path: str) -> dict | None:
    """The device.yaml to install, validated as `uniexo-pi run` will read it (real IMUs and motors only)."""
    if not path:
        return None

    try:
        cfg = load_config(path)
        check_hardware_config(cfg, path)
    except DeployError as exc:
        raise InputError(path, f"device config rejected: {exc}", field="deploy.device_config") from exc
    return {"path": path, "imu": cfg.imu.backend, "motors": cfg.motors.interface}


def portable(command: str) -> str:
    """A plan command without what differs between runs and checkouts (the temporary build folder, this
    Python, the checkout's path), so a rerun anywhere writes the same report."""

    command = re.sub(r"/\S*uniexo-flash-[^/\s]+", "<work>", command).replace(sys.executable, "<python>")
    return command.replace(str(Path.cwd().resolve()) + "/", "").replace(str(Path.cwd().resolve()), ".")


def run_deploy(ctx: StageContext) -> None:

    sec = ctx.section
    bundle = artifacts.export_bundle()
    try:
        manifest = verify_bundle(bundle)  # the check the Pi repeats before its service starts
        parity = selftest(load_bundle(bundle, verify=False))  # this machine's onnxruntime on the parity windows
    except DeployError as exc:
        raise InputError(bundle, f"pre-flash check failed: {exc}; re-run the export") from exc
    _, checkpoint_of = CONTROLLERS[ctx.cfg.export.controller]  # what the bundle was exported from
    checks = {
        "bundle_verified": True,
        "files": len(manifest["files"]),
        "selftest_parity_max_abs_err": parity,
        "hil": hil_check(bundle, sec.hil_seconds, checkpoint_of()) if sec.hil_seconds > 0 else None,
        "device_config": device_config_check(sec.device_config),
    }
    ctx.log(
        f"pre-flash checks passed: {checks['files']} files verified, parity {parity:.2g}, HIL "
        f"{'skipped' if checks['hil'] is None else str(checks['hil']['ticks']) + ' ticks'}"
    )
    plan_target = FlashTarget(host=sec.host or PLAN_HOST, port=sec.port)
    plan = flash(bundle, plan_target, device_config=sec.device_config or None, dry_run=True, echo=lambda _: None)
    commands = [portable(c) for c in plan["commands"]]
    report = {
        "mode": "plan" if not sec.host else "flash",
        "host": sec.host,
        "bundle_sha256": manifest["bundle_sha256"],
        "checks": checks,
        "plan": {"host": plan_target.host, "commands": commands},
    }
    if sec.host:
        target = FlashTarget.from_env(sec.host, port=sec.port)
        ctx.log(f"flashing bundle {manifest['bundle_sha256'][:12]} onto {target.dest}")
        try:
            done = flash(bundle, target, device_config=sec.device_config or None, echo=ctx.log)
        except RuntimeError as exc:
            raise InputError(sec.host, f"flash failed: {exc}", field="deploy.host") from exc
        report["flashed"] = {"host": done["host"], "remote_bundle": done["remote_bundle"], "unit": done["unit"]}
    write_json(artifacts.deploy_report(), report)
    hil = {"hil_moment_max_abs_err": checks["hil"]["moment_max_abs_err"]} if checks["hil"] else {}
    ctx.run.log_metrics({"selftest_parity_max_abs_err": parity, "plan_commands": len(commands), **hil})
    ctx.run.set_tags({"deploy.mode": report["mode"], "bundle_sha256": manifest["bundle_sha256"]})
    ctx.run.log_artifact(artifacts.deploy_report(), "deploy")
    ctx.log(
        f"{report['mode']}: {len(commands)} commands in {artifacts.deploy_report()}"
        + (f"; flashed {sec.host}" if sec.host else "; no network touched (deploy.host is empty)")
    )
