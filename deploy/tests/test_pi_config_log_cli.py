import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uniexo_pi.config import config_from_dict, load_config
from uniexo_pi.errors import DeployError
from uniexo_pi.log import COLUMNS, INDEX, SessionLog, read_csv_metadata

EXAMPLE = Path(__file__).resolve().parents[1] / "config" / "device.example.yaml"


def test_example_config_loads_with_paper_device_values():
    cfg = load_config(EXAMPLE)
    assert cfg.loop.rate_hz == 100 and cfg.safety.imu_max_age_s == 0.05 and cfg.motors.kt_nm_per_a == 3.13
    assert cfg.motors.r.direction == -1 and cfg.imu.pelvis.sensor_id == 1


@pytest.mark.parametrize(
    "data, field",
    [
        ({"safety": {"imu_max_age": 1}}, "safety"),
        ({"motors": {"kt_nm_per_a": "strong"}}, "motors.kt_nm_per_a"),
        ({"log": {"format": "xlsx"}}, "log.format"),
        ({"imu": {"backend": "ble"}}, "imu.pelvis.address"),
        ({"loop": {"assist": "yes"}}, "loop.assist"),
    ],
)
def test_bad_config_names_the_field(data, field):
    with pytest.raises(DeployError, match=field.replace(".", r"\.")):
        config_from_dict({"imu": {"backend": "sim"}, **data} if "imu" not in data else data)


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_session_log_roundtrip(tmp_path, fmt):
    path = tmp_path / f"s.{fmt}"
    log = SessionLog(path, {"bundle_sha256": "ab" * 32, "speed_mps": "1.25"}, fmt=fmt, block_rows=7)
    for k in range(20):
        row = log.row()
        row[:] = k
        row[INDEX["hip_angle_l"]] = 0.1 * k
        log.commit()
    log.close()
    if fmt == "csv":
        import pandas as pd

        meta = read_csv_metadata(path)
        df = pd.read_csv(path, comment="#")
    else:
        import pyarrow.parquet as pq

        t = pq.read_table(path)
        meta = {k.decode(): v.decode() for k, v in t.schema.metadata.items()}
        df = t.to_pandas()
    assert meta["bundle_sha256"] == "ab" * 32 and meta["speed_mps"] == "1.25"
    assert list(df.columns) == list(COLUMNS) and len(df) == 20
    np.testing.assert_allclose(df["hip_angle_l"], 0.1 * np.arange(20))
    assert df["tick"].tolist() == list(range(20))


def test_runtime_imports_nothing_from_training_side_nor_bleak(tmp_path):
    code = (
        "import sys, importlib, pkgutil, uniexo_pi\n"
        "for m in pkgutil.iter_modules(uniexo_pi.__path__): importlib.import_module('uniexo_pi.' + m.name)\n"
        "heavy = ('uniexo', 'torch', 'mujoco', 'scipy', 'bleak', 'mlflow')\n"
        "bad = sorted(n for n in sys.modules if n.split('.')[0] in heavy)\n"
        "print(bad)"
    )
    src = Path(__file__).resolve().parents[1] / "src"
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(src), "PATH": ""},
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_cli_verify(bundle_dir, capsys):
    from uniexo_pi.cli import main

    assert main(["verify", str(bundle_dir), "--selftest"]) == 0
    msg = json.loads(capsys.readouterr().out)
    assert msg["files"] == 4 and msg["parity_max_abs_err"] < 1e-5
    (bundle_dir / "policy.onnx").write_bytes(b"tampered")
    assert main(["verify", str(bundle_dir)]) == 2
    assert "FAILED" in capsys.readouterr().err


def test_ble_source_parses_notifications_in_its_thread():
    """The BLE backend with a stand-in for bleak's client (no Bluetooth here)."""
    import asyncio

    from uniexo_pi.imu import BleLpms
    from uniexo_pi.lpbus import GET_SENSOR_DATA, encode_frame, encode_sensor_data

    class FakeClient:
        def __init__(self, address):
            self.address = address

        async def __aenter__(self):
            return self

        async def __aexit__(self, *exc):
            return False

        async def start_notify(self, char, callback):
            frame = encode_frame(
                2, GET_SENSOR_DATA, encode_sensor_data(500, np.array([0.1, 0.2, 0.3]), np.array([1.0, 0, 0, 0]))
            )
            for i in range(0, len(frame), 20):
                callback(None, bytearray(frame[i : i + 20]))
                await asyncio.sleep(0)

        async def stop_notify(self, char):
            pass

    src = BleLpms("thigh_l", "AA:BB", "uuid", sensor_id=2, client_factory=FakeClient, clock=lambda: 42.0)
    try:
        for _ in range(100):
            s = src.latest(0.0)
            if s is not None:
                break
            import time

            time.sleep(0.01)
        assert s is not None and s.t_host == 42.0 and s.t_sensor == pytest.approx(1.0)
        np.testing.assert_allclose(s.gyro, [0.1, 0.2, 0.3], atol=1e-7)
    finally:
        src.close()


# --- one line for every bad input, and a code the unit does not restart on (issue 34) ------------

UNIT = Path(__file__).resolve().parents[1] / "systemd" / "uniexo-exo.service.in"


def _no_restart_codes() -> set[int]:
    line = next(x for x in UNIT.read_text().splitlines() if x.startswith("RestartPreventExitStatus="))
    return {int(c) for c in line.split("=", 1)[1].split() if c.isdigit()}


def _device_yaml(tmp_path, extra: str = "") -> Path:
    p = tmp_path / "device.yaml"
    p.write_text(
        "imu:\n  backend: ble\n  characteristic: uuid\n  pelvis: {address: 'AA:01'}\n"
        "  thigh_l: {address: 'AA:02', sensor_id: 2}\n  thigh_r: {address: 'AA:03', sensor_id: 3}\n"
        f"log: {{dir: '{tmp_path / 'logs'}', format: csv}}\n" + extra
    )
    return p


@pytest.mark.parametrize(
    "yaml_text, field",
    [
        ("motors:\n  iq_limit_a: 8.0\n  iq_limit_a: 80.0\n", "iq_limit_a"),  # was: the second silently won
        ("imu: {backend: sim}\nimu: {backend: ble}\n", "imu"),
        ("motors: {kt_nm_per_a: 3.0, kt_nm_per_a: 30.0}\n", "kt_nm_per_a"),  # two on one line
    ],
)
def test_duplicate_keys_in_the_device_config_are_refused(tmp_path, yaml_text, field):
    p = tmp_path / "device.yaml"
    p.write_text(yaml_text)
    with pytest.raises(DeployError, match="key given twice") as err:
        load_config(p)
    assert err.value.field == field and str(p) in str(err.value)


@pytest.mark.parametrize("yaml_text", ["imu: {backend: sim}\n1: 2\n", "imu: {backend: sim, 3: x}\n"])
def test_mixed_type_keys_in_the_device_config_are_one_error(tmp_path, yaml_text):
    """Was: a TypeError from sorting str against int keys."""
    p = tmp_path / "device.yaml"
    p.write_text(yaml_text)
    with pytest.raises(DeployError, match="is not a name"):
        load_config(p)


def _run_cli(argv, monkeypatch, capsys):
    import uniexo_pi.cli as cli

    opened = []
    monkeypatch.setattr(cli, "build_sources", lambda cfg: opened.append(cfg) or ({}, {}))
    code = cli.main(argv)
    return code, capsys.readouterr().err.strip(), opened


@pytest.mark.parametrize(
    "case, field",
    [("rate", "window.rate_hz"), ("duration-nan", None), ("duration-negative", None), ("garbage-onnx", "onnx.file")],
)
def test_run_refuses_bad_input_before_any_hardware_or_log(bundle_dir, tmp_path, monkeypatch, capsys, case, field):
    """Was: a traceback and exit 1 (systemd restarts every 5 s), and for the rate an empty session log each try."""
    from pi_testkit import resign

    cfg = _device_yaml(tmp_path, "loop: {rate_hz: 50}\n" if case == "rate" else "")
    argv = ["run", "--bundle", str(bundle_dir), "--config", str(cfg)]
    if case.startswith("duration"):
        argv += ["--duration", "nan" if case == "duration-nan" else "-1"]
    if case == "garbage-onnx":
        (bundle_dir / "policy.onnx").write_bytes(b"\x00garbage")
        resign(bundle_dir)
    code, err, opened = _run_cli(argv, monkeypatch, capsys)
    assert code == 2 and code in _no_restart_codes()
    assert "\n" not in err and (f"[{field}]" in err if field else "--duration" in err), err
    assert opened == [] and not (tmp_path / "logs").exists()


def test_every_exit_of_verify_and_run_on_bad_input_is_one_the_unit_does_not_restart(bundle_dir, tmp_path, capsys):
    from uniexo_pi.cli import EXIT_BAD_INPUT, EXIT_INTERNAL, main

    assert {EXIT_BAD_INPUT, EXIT_INTERNAL} <= _no_restart_codes()
    (bundle_dir / "manifest.json").write_text("[]")
    assert main(["verify", str(bundle_dir), "--selftest"]) in _no_restart_codes()
    assert main(["run", "--bundle", str(bundle_dir), "--config", str(_device_yaml(tmp_path))]) in _no_restart_codes()
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "Traceback" not in err
