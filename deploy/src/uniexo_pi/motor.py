"""MyActuator RMD-X (V3 driver) over CAN: the frames, a link per motor, and a simulated motor.

Request id 0x140 + motor id, reply 0x240 + motor id, 8 data bytes, little-endian:
- 0xA1 torque (current) command: iq int16 at bytes 4-5, 0.01 A/LSB. Reply (also for 0x9C status 2):
  temperature int8 (deg C), iq int16 (0.01 A), speed int16 (1 deg/s), angle int16 (1 deg).
- 0x9A status 1: temperature int8 at byte 1, voltage uint16 at bytes 4-5 (0.1 V), error bits
  uint16 at bytes 6-7 (stall 0x0002, low voltage 0x0004, over voltage 0x0008, over current
  0x0010, power overrun 0x0040, speeding 0x0100, over temperature 0x1000, encoder 0x2000).
- 0x80 motor off (echoed); 0xB3 communication-loss timeout, uint32 ms at bytes 4-7 (echoed):
  the motor switches itself off when commands stop arriving, the backstop if the Pi hangs.
Torque <-> current by a calibrated constant kt (N*m/A at the output; X8-25 about 3.13 by its rated
values). Speeds here are of the motor output shaft (the hip), in rad/s.
The current clamp is the last line of defence: a non-finite command gives zero current, never
the limit. A transient send error (the socket's queue full: ENOBUFS, EAGAIN) is retried a few
times within a short budget; anything else, or a send that keeps failing, is a `MotorIOError`.
"""

from __future__ import annotations

import errno
import math
import struct
import threading
import time
from dataclasses import dataclass

from uniexo_pi.errors import MotorIOError

CMD_TORQUE = 0xA1
CMD_STATUS1 = 0x9A
CMD_STATUS2 = 0x9C
CMD_OFF = 0x80
CMD_COMM_TIMEOUT = 0xB3
REQUEST_BASE, REPLY_BASE = 0x140, 0x240
IQ_LSB_A = 0.01
ERROR_BITS = {
    0x0002: "stall",
    0x0004: "low voltage",
    0x0008: "over voltage",
    0x0010: "over current",
    0x0040: "power overrun",
    0x0080: "calibration write",
    0x0100: "speeding",
    0x1000: "over temperature",
    0x2000: "encoder calibration",
}


def torque_frame(iq_a: float) -> bytes:
    """0xA1 with iq saturated to the int16 range; a non-finite current is sent as zero."""
    raw = max(-32768.0, min(32767.0, iq_a / IQ_LSB_A)) if math.isfinite(iq_a) else 0.0
    raw = round(raw)
    return struct.pack("<B3xh2x", CMD_TORQUE, raw)


def simple_frame(cmd: int) -> bytes:
    return bytes([cmd]) + bytes(7)


def comm_timeout_frame(timeout_ms: int) -> bytes:
    return struct.pack("<B3xI", CMD_COMM_TIMEOUT, int(timeout_ms))


@dataclass(frozen=True)
class MotorState:
    """Reply to 0xA1 / 0x9C."""

    temperature_c: float
    iq_a: float
    speed_rad_s: float
    angle_rad: float


@dataclass(frozen=True)
class MotorStatus1:
    """Reply to 0x9A."""

    temperature_c: float
    voltage_v: float
    error_bits: int


def decode_state(data: bytes) -> MotorState:
    _cmd, temp, iq, speed, angle = struct.unpack("<Bbhhh", bytes(data[:8]))
    return MotorState(float(temp), iq * IQ_LSB_A, math.radians(speed), math.radians(angle))


def decode_status1(data: bytes) -> MotorStatus1:
    _cmd, temp, _r, _brake, volt, err = struct.unpack("<BbBBHH", bytes(data[:8]))
    return MotorStatus1(float(temp), volt * 0.1, err)


def describe_errors(bits: int) -> str:
    names = [n for b, n in ERROR_BITS.items() if bits & b]
    return (
        ", ".join(names) + (f" (+unknown 0x{bits & ~sum(ERROR_BITS):04x})" if bits & ~sum(ERROR_BITS) else "")
        if bits
        else "none"
    )


_TRANSIENT_ERRNOS = frozenset({errno.ENOBUFS, errno.EAGAIN, errno.EWOULDBLOCK, errno.EINTR})


def is_transient_send_error(exc: BaseException) -> bool:
    """A full transmit queue or an interrupted call, which clears within a frame time or two.

    python-can's socketcan raises CanOperationError with the errno as `error_code` (ENOBUFS when
    the qdisc is full) or "Transmit buffer full" without one; other interfaces raise OSError.
    Bus-off, a downed interface (ENETDOWN) or a closed bus are not transient.
    """
    if isinstance(exc, TimeoutError):
        return True
    code = getattr(exc, "error_code", None)
    if code is None and isinstance(exc, OSError):
        code = exc.errno
    if code is not None:
        return code in _TRANSIENT_ERRNOS
    return "buffer full" in str(exc).lower()


def open_bus(interface: str, channel: str, bitrate: int = 1_000_000):
    import can  # lazy: python-can ~0.1 s; the frame codecs and the runtime module load without it

    if interface == "virtual":
        return can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    return can.Bus(interface=interface, channel=channel, bitrate=bitrate)


class MotorLink:
    """One motor on its own bus: send a request, collect the replies that belong to it."""

    def __init__(
        self,
        bus,
        motor_id: int,
        *,
        kt_nm_per_a: float,
        direction: int = 1,
        iq_limit_a: float = 10.0,
        send_retries: int = 3,
        send_retry_s: float = 0.001,
        tau_limit_nm: float | None = None,
    ):
        """`tau_limit_nm`: the device's own torque limit (`safety.tau_max_nm`); the current clamp is then the
        smaller of `iq_limit_a` and `tau_limit_nm / kt`, whatever the controller asks for."""
        import can  # lazy: python-can ~0.1 s; the frame codecs and the runtime module load without it

        # the config checks these with the key named; a link built by hand must not invert the clamp either
        if not (math.isfinite(kt_nm_per_a) and kt_nm_per_a > 0):
            raise ValueError(f"motor {motor_id}: kt_nm_per_a must be finite and > 0, got {kt_nm_per_a}")
        if not (math.isfinite(iq_limit_a) and iq_limit_a > 0):
            raise ValueError(f"motor {motor_id}: iq_limit_a must be finite and > 0, got {iq_limit_a}")
        if tau_limit_nm is not None and not (math.isfinite(tau_limit_nm) and tau_limit_nm > 0):
            raise ValueError(f"motor {motor_id}: tau_limit_nm must be finite and > 0, got {tau_limit_nm}")
        if direction not in (1, -1):
            raise ValueError(f"motor {motor_id}: direction must be +1 or -1, got {direction}")
        if send_retries < 0 or not (math.isfinite(send_retry_s) and send_retry_s >= 0):
            raise ValueError(f"motor {motor_id}: send_retries >= 0 and a finite send_retry_s >= 0 expected")
        self.bus, self.motor_id = bus, motor_id
        self.kt, self.direction = kt_nm_per_a, direction
        self.iq_limit = iq_limit_a if tau_limit_nm is None else min(iq_limit_a, tau_limit_nm / kt_nm_per_a)
        self.request_id, self.reply_id = REQUEST_BASE + motor_id, REPLY_BASE + motor_id
        self.send_retries, self.send_retry_s = send_retries, send_retry_s
        self.retried_sends = 0  # transient send errors that a retry cured
        self._message = can.Message
        self._can_errors = (can.CanError, OSError)

    def send(self, data: bytes) -> int:
        """Send one request; returns the number of retries a transient error needed (0 normally)."""
        msg = self._message(arbitration_id=self.request_id, data=data, is_extended_id=False)
        try:
            self.bus.send(msg)
            return 0
        except self._can_errors as exc:
            err = exc
        deadline = time.perf_counter() + self.send_retry_s
        pause = self.send_retry_s / (self.send_retries + 1)
        for attempt in range(1, self.send_retries + 1):
            if not is_transient_send_error(err) or time.perf_counter() + pause > deadline:
                break
            time.sleep(pause)
            try:
                self.bus.send(msg)
                self.retried_sends += attempt
                return attempt
            except self._can_errors as exc:
                err = exc
        kind = "transient error persisted" if is_transient_send_error(err) else "send failed"
        raise MotorIOError(
            f"motor {self.motor_id} ({getattr(self.bus, 'channel_info', 'CAN')}): {kind}: {type(err).__name__}: {err}"
        ) from err

    def send_torque(self, tau_nm: float) -> int:
        """0xA1 for `tau_nm` at the output, current clamped to +-iq_limit (and the device's torque limit); NaN gives
        zero current."""
        iq = self.direction * tau_nm / self.kt
        lim = self.iq_limit
        if not (-lim <= iq <= lim):  # NaN fails both comparisons, so it lands here too
            iq = 0.0 if iq != iq else (lim if iq > 0 else -lim)
        return self.send(torque_frame(iq))

    def recv(self, timeout: float):
        """The next reply of this motor within `timeout` s (others' frames are dropped), or None."""
        deadline = time.perf_counter() + timeout
        while True:
            # timeout 0 still returns a reply already queued (the other motor's wait may have used the time)
            try:
                msg = self.bus.recv(timeout=max(0.0, deadline - time.perf_counter()))
            except self._can_errors as exc:
                raise MotorIOError(f"motor {self.motor_id}: CAN receive failed: {type(exc).__name__}: {exc}") from exc
            if msg is None:
                return None
            if msg.arbitration_id == self.reply_id and len(msg.data) == 8:
                return bytes(msg.data)
            if time.perf_counter() >= deadline:
                return None

    def request(self, data: bytes, timeout: float) -> bytes | None:
        self.send(data)
        while True:
            reply = self.recv(timeout)
            if reply is None or reply[0] == data[0]:
                return reply

    def torque_of(self, state: MotorState) -> float:
        return self.direction * state.iq_a * self.kt

    def speed_of(self, state: MotorState) -> float:
        return self.direction * state.speed_rad_s

    def off(self, timeout: float = 0.005) -> bool:
        return self.request(simple_frame(CMD_OFF), timeout) is not None

    def close(self) -> None:
        self.bus.shutdown()


class SimulatedMotor:
    """A motor on a virtual bus that answers like an RMD-X V3, with knobs for fault injection.

    `speed_fn(t)` gives the output speed (rad/s) the motor reports (in the HIL replay: the hip
    velocity of its leg, times its direction); temperature, error bits and reply drops are set
    by tests. It honours 0xB3: with no command for that long while on, it switches itself off.
    """

    def __init__(self, channel: str, motor_id: int = 1, *, speed_fn=None, voltage_v: float = 48.0):
        self.bus = open_bus("virtual", channel)
        self.motor_id = motor_id
        self.speed_fn = speed_fn or (lambda t: 0.0)
        self.voltage_v = voltage_v
        self.temperature_c = 35.0
        self.error_bits = 0
        self.drop_replies = False
        self.on = False
        self.iq_a = 0.0
        self.angle_rad = 0.0
        self.comm_timeout_ms = 0
        self.commands: list[int] = []
        self.torque_commands = 0
        self._last_cmd = time.perf_counter()
        self._t0 = time.perf_counter()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name=f"sim-motor-{channel}", daemon=True)
        self._thread.start()

    def _state_reply(self, cmd: int) -> bytes:
        speed_dps = round(math.degrees(self.speed_fn(time.perf_counter() - self._t0)))
        return struct.pack(
            "<Bbhhh",
            cmd,
            round(self.temperature_c),
            round(self.iq_a / IQ_LSB_A),
            max(-32768, min(32767, speed_dps)),
            round(math.degrees(self.angle_rad)) % 32768,
        )

    def _handle(self, data: bytes) -> bytes | None:
        cmd = data[0]
        self.commands.append(cmd)
        self._last_cmd = time.perf_counter()
        if cmd == CMD_TORQUE:
            self.torque_commands += 1
            self.on = True
            self.iq_a = struct.unpack_from("<h", data, 4)[0] * IQ_LSB_A
            return self._state_reply(cmd)
        if cmd == CMD_STATUS2:
            return self._state_reply(cmd)
        if cmd == CMD_STATUS1:
            return struct.pack(
                "<BbBBHH", cmd, round(self.temperature_c), 0, 0, round(self.voltage_v * 10), self.error_bits
            )
        if cmd == CMD_OFF:
            self.on, self.iq_a = False, 0.0
            return simple_frame(CMD_OFF)
        if cmd == CMD_COMM_TIMEOUT:
            self.comm_timeout_ms = struct.unpack_from("<I", data, 4)[0]
            return bytes(data)
        return None

    def _serve(self) -> None:
        import can  # lazy: python-can ~0.1 s; the frame codecs and the runtime module load without it

        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.01)
            if (
                self.on
                and self.comm_timeout_ms
                and (time.perf_counter() - self._last_cmd) * 1000 > self.comm_timeout_ms
            ):
                self.on, self.iq_a = False, 0.0
            if msg is None or msg.arbitration_id != REQUEST_BASE + self.motor_id or len(msg.data) != 8:
                continue
            reply = self._handle(bytes(msg.data))
            if reply is not None and not self.drop_replies:
                self.bus.send(can.Message(arbitration_id=REPLY_BASE + self.motor_id, data=reply, is_extended_id=False))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.bus.shutdown()
