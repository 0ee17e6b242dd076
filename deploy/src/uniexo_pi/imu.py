"""IMU sources: the three LPMS-B2 units (pelvis, thigh_l, thigh_r) behind one small interface.

`latest(now)` returns the newest decoded sample (with the host time it arrived) or None. A sample
counts as new only when the unit's own timestamp counter has moved on: a packet that repeats the
previous counter is a duplicate and leaves the sample (and so its arrival time, from which the
runtime judges staleness) as it was, so a unit that keeps resending one packet goes stale. A
sample also carries the length of the run of bit-identical readings it ends (`run`): a unit whose
counter still ticks but whose values are frozen is caught by the runtime's limit on that run.
Both sources push raw bytes through the same
`LpBusParser`, so the simulated IMU tests the real decoding path:
- `BleLpms`: a unit over Bluetooth Low Energy (bleak, imported only here, in its own asyncio thread).
- `SimulatedLpms`: replays a (quat, gyro) trajectory as LpBus bytes in BLE-sized chunks, with
  fault injection (drop-outs, corrupted bytes) for the safety tests and the HIL replay.
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from uniexo_pi.lpbus import GET_SENSOR_DATA, LpBusParser, decode_sensor_data, encode_frame, encode_sensor_data

IMU_NAMES = ("pelvis", "thigh_l", "thigh_r")


@dataclass(frozen=True)
class ImuSample:
    t_host: float  # arrival time on the runtime's clock (s)
    t_sensor: float  # the unit's own timestamp (s)
    quat: np.ndarray  # (4,) w, x, y, z
    gyro: np.ndarray  # (3,) rad/s, body frame
    run: int = 1  # how many samples in a row (this one included) carried bit-identical readings


class ImuSource(Protocol):
    name: str

    def latest(self, now: float) -> ImuSample | None: ...

    def close(self) -> None: ...


class _LpmsDecoder:
    """Bytes -> ImuSample for one unit; shared by the BLE and the simulated source."""

    def __init__(self, sensor_id: int, timestamp_lsb_s: float, gyro_in_degrees: bool):
        self.parser = LpBusParser()
        self.sensor_id = sensor_id
        self.timestamp_lsb_s = timestamp_lsb_s
        self.gyro_scale = math.pi / 180.0 if gyro_in_degrees else 1.0
        self.sample: ImuSample | None = None
        self.foreign_frames = 0
        self.duplicate_frames = 0  # same timestamp counter as the previous sample: not new data
        self.counter_restarts = 0  # the counter went backwards (the unit restarted)
        self._counts: int | None = None
        self._readings = b""  # the previous sample's payload without its timestamp
        self._run = 0

    def feed(self, chunk: bytes, now: float) -> None:
        for f in self.parser.feed(chunk):
            if f.sensor_id != self.sensor_id or f.command != GET_SENSOR_DATA:
                self.foreign_frames += 1
                continue
            try:
                d = decode_sensor_data(f.data)
            except ValueError:
                self.foreign_frames += 1
                continue
            q = d.quat
            n = math.sqrt(float(q @ q))  # NaN fails the range check below
            if not (0.5 < n < 1.5 and math.isfinite(float(d.gyro.sum()))):
                self.foreign_frames += 1
                continue
            counts = d.timestamp_counts
            if self._counts is not None:
                step = (counts - self._counts) & 0xFFFFFFFF  # the u32 counter wraps
                if step == 0:
                    self.duplicate_frames += 1
                    continue
                if step >= 0x80000000:
                    self.counter_restarts += 1
            self._counts = counts
            readings = f.data[4:]
            self._run = self._run + 1 if readings == self._readings else 1
            self._readings = readings
            self.sample = ImuSample(now, counts * self.timestamp_lsb_s, q / n, d.gyro * self.gyro_scale, self._run)


class SimulatedLpms:
    """An LPMS-B2 that plays back a trajectory sampled at `rate_hz` from t = 0 on the runtime clock."""

    def __init__(
        self,
        name: str,
        quat: np.ndarray,
        gyro: np.ndarray,
        *,
        rate_hz: float = 100.0,
        sensor_id: int = 1,
        chunk_bytes: int = 20,
        timestamp_lsb_s: float = 0.002,
        latency_s: float = 0.0,
        noise_std: float = 0.0,
        seed: int = 0,
    ):
        self.name = name
        self.quat, self.gyro = np.asarray(quat, dtype=np.float64), np.asarray(gyro, dtype=np.float64)
        self.rate_hz, self.sensor_id, self.chunk_bytes = rate_hz, sensor_id, chunk_bytes
        self.timestamp_lsb_s, self.latency_s, self.noise_std = timestamp_lsb_s, latency_s, noise_std
        self._rng = np.random.default_rng(seed)
        self._decoder = _LpmsDecoder(sensor_id, timestamp_lsb_s, gyro_in_degrees=False)
        self._next = 0
        self.t0 = 0.0  # runtime-clock time of the first sample (`start`)
        self.dropouts: list[tuple[float, float]] = []  # [t0, t1): samples in here never arrive
        self.corrupt_every = 0  # corrupt one byte of every k-th frame (0: never)
        self.nan_from: float | None = None  # from this time on the unit sends NaN quaternions
        self.freeze_from: float | None = None  # from this time on: the same packet again (counter and values)
        self.freeze_values_from: float | None = None  # from this time on: counter ticks, readings frozen

    @property
    def parser(self) -> LpBusParser:
        return self._decoder.parser

    def _frame(self, k: int, t: float) -> bytes:
        t_stamp, frozen = t, True
        if self.freeze_from is not None and t >= self.freeze_from:
            k, t_stamp = self._index_at(self.freeze_from), self.freeze_from
        elif self.freeze_values_from is not None and t >= self.freeze_values_from:
            k = self._index_at(self.freeze_values_from)
        else:
            frozen = False
        q, g = self.quat[k].copy(), self.gyro[k].copy()
        if self.noise_std and not frozen:
            g += self._rng.normal(0.0, self.noise_std, 3)
        if self.nan_from is not None and t >= self.nan_from:
            q[:] = np.nan
        frame = bytearray(
            encode_frame(
                self.sensor_id, GET_SENSOR_DATA, encode_sensor_data(round(t_stamp / self.timestamp_lsb_s), g, q)
            )
        )
        if self.corrupt_every and k % self.corrupt_every == 0:
            frame[9] ^= 0xFF
        return bytes(frame)

    def _index_at(self, t: float) -> int:
        return min(self.quat.shape[0] - 1, math.ceil(t * self.rate_hz - 1e-9))

    def start(self, t0: float) -> None:
        """Play the trajectory from runtime-clock time t0 on (the runtime calls this as it starts)."""
        self.t0 = t0

    def latest(self, now: float) -> ImuSample | None:
        n = self.quat.shape[0]
        now = now - self.t0
        while self._next < n:
            t = self._next / self.rate_hz
            if t + self.latency_s > now + 1e-9:  # tolerate clock rounding at the sample instant
                break
            k = self._next
            self._next += 1
            if any(a <= t < b for a, b in self.dropouts):
                continue
            data = self._frame(k, t)
            for i in range(0, len(data), self.chunk_bytes):
                self._decoder.feed(data[i : i + self.chunk_bytes], now + self.t0)
        return self._decoder.sample

    def close(self) -> None:
        pass


class BleLpms:
    """An LPMS-B2 over BLE: notifications of `characteristic` are parsed in bleak's asyncio thread."""

    def __init__(
        self,
        name: str,
        address: str,
        characteristic: str,
        *,
        sensor_id: int = 1,
        timestamp_lsb_s: float = 0.002,
        gyro_in_degrees: bool = False,
        clock=time.monotonic,
        connect_timeout_s: float = 20.0,
        client_factory=None,
    ):
        self.name, self.address, self.characteristic = name, address, characteristic
        self._decoder = _LpmsDecoder(sensor_id, timestamp_lsb_s, gyro_in_degrees)
        self._clock = clock
        self._lock = threading.Lock()
        self._client_factory = client_factory
        self._connected = threading.Event()
        self._stop = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=f"ble-{name}", daemon=True)
        self._thread.start()
        if not self._connected.wait(connect_timeout_s) or self._error:
            raise ConnectionError(
                f"IMU {name} ({address}): no BLE connection within {connect_timeout_s} s: {self._error}"
            )

    def _run(self) -> None:
        async def main() -> None:
            if self._client_factory is None:
                from bleak import BleakClient  # lazy: only the real IMU backend needs bleak

                factory = BleakClient
            else:
                factory = self._client_factory
            self._stop = asyncio.Event()
            async with factory(self.address) as client:
                await client.start_notify(self.characteristic, self._on_notify)
                self._connected.set()
                await self._stop.wait()
                await client.stop_notify(self.characteristic)

        self._loop = asyncio.new_event_loop()
        try:
            self._loop.run_until_complete(main())
        except BaseException as exc:  # surfaced to the constructor or as a stale IMU
            self._error = exc
            self._connected.set()

    def _on_notify(self, _sender, data: bytearray) -> None:
        with self._lock:
            self._decoder.feed(bytes(data), self._clock())

    def latest(self, now: float) -> ImuSample | None:
        with self._lock:
            return self._decoder.sample

    def close(self) -> None:
        if self._stop is not None and self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._stop.set)
            self._thread.join(timeout=5.0)
