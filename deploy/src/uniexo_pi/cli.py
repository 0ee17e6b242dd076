"""`uniexo-pi`: verify a bundle, or run a session on the device (what the systemd unit starts).

    uniexo-pi verify BUNDLE [--selftest]     sha256 of every file (+ on-device ONNX parity)
    uniexo-pi run --bundle B --config C [--duration S] [--meta speed_mps=1.25 ...]

Exit codes (the systemd unit restarts on 1 only; docs/deploy.md "Restart policy"):
  0  the session ended normally (duration reached, or a signal's soft stop)
  1  not ready before any torque: an IMU or a CAN interface could not be opened (systemd retries)
  2  bad bundle, device config or argument (nothing was started; one line names the file and the field)
  3  motor fault: error bits, over temperature, missed replies or a CAN send that kept failing,
     during the session or found at start (a person must look before torque comes back)
  4  internal error: the session ended on an unexpected exception (motors were sent 0x80)
SIGINT/SIGTERM: first -> soft stop (torque ramps down, motors off); second -> motors off now.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import signal
import sys
import time
import traceback
import uuid
from datetime import datetime, timezone
from pathlib import Path

from uniexo_pi.errors import DeployError, MotorFault


def _verify(args) -> int:
    from uniexo_pi.bundle import load_bundle, verify_bundle  # lazy: hashlib, json (~9 ms); --help must not pay

    try:
        manifest = verify_bundle(args.bundle)
        msg = {"bundle": str(args.bundle), "bundle_sha256": manifest["bundle_sha256"], "files": len(manifest["files"])}
        if importlib.util.find_spec("numpy") is not None:  # the sidecar too (a fresh install may lack numpy yet)
            bundle = load_bundle(args.bundle, verify=False)
            msg["sidecar"] = "checked"
        if args.selftest:
            from uniexo_pi.policy import selftest  # lazy: numpy, onnxruntime; verifying needs the stdlib alone

            msg["parity_max_abs_err"] = selftest(bundle)
    except DeployError as exc:
        print(f"uniexo-pi verify: FAILED: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # noqa: BLE001 - one line and a code the unit does not restart on, never a traceback
        print(f"uniexo-pi verify: FAILED: {args.bundle}: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    print(json.dumps(msg))
    return 0


EXIT_OK, EXIT_NOT_READY, EXIT_BAD_INPUT, EXIT_MOTOR_FAULT, EXIT_INTERNAL = 0, 1, 2, 3, 4


def check_hardware_config(cfg, where: str) -> None:
    """`run` drives real units: the simulated backends exist for tests and the HIL replay, which
    build their sources themselves; accepted here they would be ignored or drive nothing."""
    if cfg.imu.backend != "ble":
        raise DeployError(
            where,
            f"{cfg.imu.backend!r}: `uniexo-pi run` reads real LPMS-B2 units; use ble "
            "(sim is for the tests and the HIL replay)",
            field="imu.backend",
        )
    if cfg.motors.interface == "virtual":
        raise DeployError(
            where, "'virtual' has no motors on it; use socketcan (virtual is for the tests)", field="motors.interface"
        )


def build_sources(cfg):
    """IMU sources and motor links from the device config (the real hardware path)."""
    from uniexo_pi.imu import BleLpms  # lazy: numpy; `uniexo-pi verify` must need the stdlib alone
    from uniexo_pi.motor import MotorLink, open_bus  # lazy: ~5 ms; only `run` drives motors

    check_hardware_config(cfg, "device config")
    imus = {}
    for name in ("pelvis", "thigh_l", "thigh_r"):
        unit = getattr(cfg.imu, name)
        imus[name] = BleLpms(
            name,
            unit.address,
            cfg.imu.characteristic,
            sensor_id=unit.sensor_id,
            timestamp_lsb_s=cfg.imu.timestamp_lsb_s,
            gyro_in_degrees=cfg.imu.gyro_in_degrees,
            clock=time.perf_counter,
        )
    mc = cfg.motors
    motors = {
        leg: MotorLink(
            open_bus(mc.interface, getattr(mc, leg).channel, mc.bitrate),
            getattr(mc, leg).motor_id,
            kt_nm_per_a=mc.kt_nm_per_a,
            direction=getattr(mc, leg).direction,
            iq_limit_a=mc.iq_limit_a,
            send_retries=mc.send_retries,
            send_retry_s=mc.send_retry_s,
            tau_limit_nm=cfg.safety.tau_max_nm,
        )
        for leg in ("l", "r")
    }
    return imus, motors


def session_metadata(bundle, cfg, extra: dict[str, str]) -> dict[str, str]:
    from dataclasses import asdict  # lazy: dataclasses + inspect ~4 ms (+12 % on --help); `run` has them by now

    return {
        "bundle_sha256": bundle.sha256,
        "bundle_path": str(bundle.path),
        "session_id": uuid.uuid4().hex[:12],
        "start_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "rate_hz": str(cfg.loop.rate_hz),
        "device_config": json.dumps(asdict(cfg), sort_keys=True),
        **extra,
    }


def check_duration(duration: float | None) -> None:
    """`--duration`: None (until a signal) or a finite number of seconds > 0 (NaN would never end the session)."""
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise DeployError("--duration", f"{duration}; expected a finite number of seconds > 0 (or leave it out)")


def _run(args) -> int:
    from uniexo_pi.bundle import load_bundle  # lazy: as in _verify
    from uniexo_pi.config import load_config  # lazy: ~8 ms (typing, inspect); only `run` reads a device config
    from uniexo_pi.controller import check_bundle_fits  # lazy: numpy; `uniexo-pi verify` must need the stdlib alone
    from uniexo_pi.log import SessionLog  # lazy: numpy; `uniexo-pi verify` must need the stdlib alone
    from uniexo_pi.policy import OnnxPolicy  # lazy: onnxruntime; as above
    from uniexo_pi.runtime import Runtime  # lazy: numpy, onnxruntime; `uniexo-pi verify` must need the stdlib alone

    # every input is checked, and the network loaded, before any hardware is opened or a log is started
    try:
        check_duration(args.duration)
        bundle = load_bundle(args.bundle)
        cfg = load_config(args.config)
        check_hardware_config(cfg, str(args.config))
        check_bundle_fits(bundle, cfg.loop.rate_hz, cfg.safety, str(args.config))
        bad = [kv for kv in args.meta if "=" not in kv]
        if bad:
            raise DeployError("--meta", f"expected key=value tags, got {bad}")
        extra = dict(kv.split("=", 1) for kv in args.meta)
        policy = OnnxPolicy(bundle)
    except DeployError as exc:
        print(f"uniexo-pi run: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # noqa: BLE001 - nothing was started; one line and no restart, never a traceback
        print(f"uniexo-pi run: internal error before start: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    try:
        imus, motors = build_sources(cfg)
    except (ConnectionError, OSError, ImportError) as exc:  # not ready yet: no torque has been sent
        print(f"uniexo-pi run: not ready: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_NOT_READY
    meta = session_metadata(bundle, cfg, extra)
    ext = "parquet" if cfg.log.format == "parquet" else "csv"
    path = Path(cfg.log.dir).expanduser() / f"session_{meta['start_utc'].replace(':', '')}_{meta['session_id']}.{ext}"
    try:
        log = SessionLog(path, meta, fmt=cfg.log.format)
    except OSError as exc:
        for src in [*imus.values(), *motors.values()]:
            src.close()
        print(f"uniexo-pi run: {path.parent} [log.dir]: cannot write the session log ({exc.strerror})", file=sys.stderr)
        return EXIT_BAD_INPUT
    rt = Runtime(cfg, bundle, imus, motors, log, policy=policy)

    def on_signal(signum, _frame):
        (rt.abort_event if rt.stop_event.is_set() else rt.stop_event).set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    print(f"uniexo-pi: bundle {bundle.sha256[:12]}, log {path}", flush=True)
    code = EXIT_OK
    try:
        rt.start_motors()
        rt.run(args.duration)
    except MotorFault as exc:  # found at start: torque was never sent
        rt.stats.fault = str(exc)
    except Exception as exc:  # noqa: BLE001 - the motors are off (run's finally); say what happened, no restart
        print(f"uniexo-pi run: internal error, motors off: {type(exc).__name__}: {exc}", file=sys.stderr)
        traceback.print_exc(file=sys.stderr)
        code = EXIT_INTERNAL
    finally:
        rt.motors_off()
        try:
            log.close()
        except Exception as exc:  # noqa: BLE001 - a lost log ends the session like an internal error
            print(f"uniexo-pi run: session log {path} failed: {type(exc).__name__}: {exc}", file=sys.stderr)
            code = code or EXIT_INTERNAL
        for src in imus.values():
            src.close()
        for link in motors.values():
            link.close()
    stats = rt.stats
    if stats.fault and code == EXIT_OK:
        code = EXIT_MOTOR_FAULT
    print(
        json.dumps(
            {
                "scheduling": getattr(rt, "scheduling", ""),
                "ticks": stats.ticks,
                "missed_deadlines": stats.missed_deadlines,
                "stale_ticks": stats.stale_ticks,
                "frozen_ticks": stats.frozen_ticks,
                "stalls": stats.stalls,
                "send_retries": stats.send_retries,
                "reply_timeouts": stats.reply_timeouts,
                "fault": stats.fault,
                "log": str(path),
                "exit_code": code,
            }
        ),
        flush=True,
    )
    return code


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="uniexo-pi", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    v = sub.add_parser("verify", help="check a bundle's sha256 (and ONNX parity on this machine)")
    v.add_argument("bundle", type=Path)
    v.add_argument("--selftest", action="store_true")
    v.set_defaults(fn=_verify)
    r = sub.add_parser("run", help="run a session on the device")
    r.add_argument("--bundle", type=Path, required=True)
    r.add_argument("--config", type=Path, required=True)
    r.add_argument("--duration", type=float, default=None, help="seconds (default: until a signal)")
    r.add_argument("--meta", nargs="*", default=[], help="key=value tags for the log (speed_mps, condition, ...)")
    r.set_defaults(fn=_run)
    args = ap.parse_args(argv)
    return int(args.fn(args))


if __name__ == "__main__":
    sys.exit(main())
