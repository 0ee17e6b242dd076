"""LpBus, the LPMS-B2 wire format, and the sensor-data payload the runtime configures.

Frame: 0x3A | sensor id (u16) | command (u16) | length (u16) | data | checksum (u16) | 0x0D 0x0A,
little-endian; the checksum is the 16-bit sum of the id, command, length and data bytes. Over BLE
a frame arrives split across notifications (20-byte MTU payloads) or several frames in one, so
`LpBusParser` is a byte-stream state machine that resynchronises on 0x3A after any bad frame.

Sensor data (command GET_SENSOR_DATA, 32-bit float mode) as the runtime configures the units:
timestamp (u32 counts), calibrated gyroscope (3 x f32), orientation quaternion (4 x f32, w first).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

START = 0x3A
END = b"\x0d\x0a"
GET_SENSOR_DATA = 0x09
HEADER = struct.Struct("<HHH")
SENSOR_DATA = struct.Struct("<I3f4f")
MAX_LENGTH = 512  # larger lengths are line noise, not LPMS frames


@dataclass(frozen=True)
class Frame:
    sensor_id: int
    command: int
    data: bytes


def checksum(sensor_id: int, command: int, data: bytes) -> int:
    return (sum(HEADER.pack(sensor_id, command, len(data))) + sum(data)) & 0xFFFF


def encode_frame(sensor_id: int, command: int, data: bytes) -> bytes:
    return (
        bytes([START])
        + HEADER.pack(sensor_id, command, len(data))
        + data
        + struct.pack("<H", checksum(sensor_id, command, data))
        + END
    )


@dataclass(frozen=True)
class SensorData:
    timestamp_counts: int
    gyro: np.ndarray  # (3,) sensor frame, as the unit sends it
    quat: np.ndarray  # (4,) w, x, y, z


def encode_sensor_data(timestamp_counts: int, gyro: np.ndarray, quat: np.ndarray) -> bytes:
    return SENSOR_DATA.pack(int(timestamp_counts) & 0xFFFFFFFF, *map(float, gyro), *map(float, quat))


def decode_sensor_data(data: bytes) -> SensorData:
    if len(data) != SENSOR_DATA.size:
        raise ValueError(f"sensor data of {len(data)} bytes; expected {SENSOR_DATA.size}")
    v = SENSOR_DATA.unpack(data)
    return SensorData(v[0], np.array(v[1:4]), np.array(v[4:8]))


class LpBusParser:
    """Feed bytes as they arrive; get whole, checksum-valid frames back."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.frames_ok = 0
        self.bad_checksum = 0
        self.resyncs = 0

    def feed(self, chunk: bytes) -> list[Frame]:
        self._buf += chunk
        out: list[Frame] = []
        buf = self._buf
        while True:
            start = buf.find(START)
            if start < 0:
                if buf:
                    self.resyncs += 1
                buf.clear()
                break
            if start > 0:
                self.resyncs += 1
                del buf[:start]
            if len(buf) < 7:
                break
            sensor_id, command, length = HEADER.unpack_from(buf, 1)
            if length > MAX_LENGTH:
                self.resyncs += 1
                del buf[0]
                continue
            total = 7 + length + 4
            if len(buf) < total:
                break
            data = bytes(buf[7 : 7 + length])
            (csum,) = struct.unpack_from("<H", buf, 7 + length)
            if buf[total - 2 : total] != END or csum != checksum(sensor_id, command, data):
                self.bad_checksum += 1
                del buf[0]  # resynchronise on the next 0x3A
                continue
            out.append(Frame(sensor_id, command, data))
            self.frames_ok += 1
            del buf[:total]
        return out
