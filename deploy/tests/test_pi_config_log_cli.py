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
