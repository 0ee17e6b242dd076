"""The 100 Hz session log: one row per tick, one Parquet (or CSV) file per session.

Rows are collected in blocks of `block_rows` in the control thread and written by a writer
thread, so file I/O never sits inside a tick. The metadata (bundle hash, session id, device
config, user tags such as treadmill speed and condition) goes into the Parquet schema metadata,
or as `# key=value` lines at the top of a CSV. The device-log analysis (uniexo.eval.device_logs)
reads these columns; its own copy of the names is checked against `COLUMNS` by a test.
"""

from __future__ import annotations

import json
import queue
import threading
from pathlib import Path

import numpy as np

COLUMNS = (
    "t",
    "tick",
    "late_ms",
    "compute_ms",
    "tick_ms",
    "imu_age_pelvis",
    "imu_age_thigh_l",
    "imu_age_thigh_r",
    "hip_angle_l",
    "hip_angle_r",
    "hip_vel_l",
    "hip_vel_r",
    "moment_l",
    "moment_r",
    "tau_target_l",
    "tau_target_r",
    "tau_cmd_l",
    "tau_cmd_r",
    "tau_meas_l",
    "tau_meas_r",
    "motor_speed_l",
    "motor_speed_r",
    "motor_temp_l",
    "motor_temp_r",
    "gain",
    "flags",
    "missed_replies_l",
    "missed_replies_r",
)
INDEX = {c: i for i, c in enumerate(COLUMNS)}
INT_COLUMNS = ("tick", "flags", "missed_replies_l", "missed_replies_r")


class SessionLog:
    def __init__(self, path: str | Path, metadata: dict[str, str], fmt: str = "parquet", block_rows: int = 100):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fmt = fmt
        self.metadata = {k: str(v) for k, v in metadata.items()}
        self.block_rows = block_rows
        self._block = np.full((block_rows, len(COLUMNS)), np.nan)
        self._n = 0
        self.rows = 0
        self._queue: queue.Queue = queue.Queue()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._write_loop, name="session-log", daemon=True)
        self._thread.start()

    def row(self) -> np.ndarray:
        """The next row to fill in place (NaN-initialised); committed by `commit`."""
        return self._block[self._n]

    def commit(self) -> None:
        self._n += 1
        self.rows += 1
        if self._n == self.block_rows:
            self._flush_block()

    def _flush_block(self) -> None:
        if self._n:
            self._queue.put(self._block[: self._n].copy())
        self._block[:] = np.nan
        self._n = 0

    def close(self) -> Path:
        self._flush_block()
        self._queue.put(None)
        self._thread.join()
        if self._error:
            raise self._error
        return self.path

    def _write_loop(self) -> None:
        writer = None
        try:
            if self.fmt == "parquet":
                import pyarrow as pa  # lazy: pyarrow is optional (the parquet extra) and slow
                import pyarrow.parquet as pq  # lazy: as pyarrow

                schema = pa.schema(
                    [pa.field(c, pa.int64() if c in INT_COLUMNS else pa.float64()) for c in COLUMNS],
                    metadata={k.encode(): v.encode() for k, v in self.metadata.items()},
                )
                writer = pq.ParquetWriter(self.path, schema, compression="zstd")
            else:
                f = open(self.path, "w")
                for k, v in self.metadata.items():
                    f.write(f"# {k}={json.dumps(v)}\n")
                f.write(",".join(COLUMNS) + "\n")
                f.flush()
            while True:
                block = self._queue.get()
                if block is None:
                    break
                if self.fmt == "parquet":
                    arrays = [
                        pa.array(block[:, i].astype(np.int64) if c in INT_COLUMNS else block[:, i])
                        for i, c in enumerate(COLUMNS)
                    ]
                    writer.write_table(pa.Table.from_arrays(arrays, schema=schema))
                else:
                    for r in block:
                        f.write(
                            ",".join(str(int(v)) if c in INT_COLUMNS else repr(float(v)) for c, v in zip(COLUMNS, r))
                            + "\n"
                        )
                    f.flush()
        except BaseException as exc:  # re-raised in close(): a lost log must not pass silently
            self._error = exc
            while self._queue.get() is not None:
                pass
        finally:
            if writer is not None:
                writer.close()
            elif self.fmt == "csv" and "f" in locals():
                f.close()


def read_csv_metadata(path: str | Path) -> dict[str, str]:
    meta = {}
    with open(path) as f:
        for line in f:
            if not line.startswith("# "):
                break
            k, _, v = line[2:].rstrip("\n").partition("=")
            meta[k] = json.loads(v)
    return meta
