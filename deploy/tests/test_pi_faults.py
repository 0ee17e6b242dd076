"""Fault injection beyond the basic safety rules (issue 11): frozen sensors, non-finite values at
every stage of the chain, config values that would disable safety, stalls and clock jumps,
transient and persistent CAN errors, the torque limit on what is sent, and the exit codes that
decide whether systemd brings torque back."""

import errno
import math
from pathlib import Path

import numpy as np
import pytest
from pi_testkit import Rig, read_log

from uniexo_pi.bundle import load_bundle
from uniexo_pi.controller import (
    FROZEN_IMU,
    NONFINITE,
    SEND_RETRY,
    SOFT_START,
    STALE_IMU,
    STALL,
    TAU_CLAMPED,
    WARMUP,
    Controller,
)
from uniexo_pi.errors import DeployError, MotorFault
from uniexo_pi.motor import CMD_OFF, IQ_LSB_A, MotorLink, torque_frame

UNIT = Path(__file__).resolve().parents[1] / "systemd" / "uniexo-exo.service.in"


def _live_torque(df, start, stop):
    """Torque on both legs over rows [start, stop): the session is assisting there."""
    part = df.iloc[start:stop]
    return part["tau_cmd_l"].abs().max() + part["tau_cmd_r"].abs().max()


# --- frozen sensors ---------------------------------------------------------------------------


def test_unit_resending_one_packet_goes_stale(rig_factory):
    """Same counter, same values, still arriving: the host receive time alone called it fresh."""
    rig = rig_factory()
    rig.imus["thigh_r"].freeze_from = 3.0
    stats = rig.run(4.5)
    df = read_log(rig)
    assert _live_torque(df, 280, 300) > 0.1
    # stale once the last *new* sample is older than imu_max_age_s (50 ms): within 6 ticks
    after = df.iloc[306:420]
    assert (after["tau_cmd_l"] == 0).all() and (after["tau_cmd_r"] == 0).all()
    assert (after["flags"] & STALE_IMU).all() and (after["imu_age_thigh_r"] > 0.05).all()
    assert rig.imus["thigh_r"]._decoder.duplicate_frames > 100
    assert stats.stale_ticks > 100 and stats.fault is None


def test_unit_with_ticking_counter_but_frozen_readings_goes_stale(rig_factory):
    rig = rig_factory(cfg_overrides={"safety": {"imu_max_identical": 5}})
    rig.imus["pelvis"].freeze_values_from = 3.0
    stats = rig.run(4.5)
    df = read_log(rig)
    flags = df["flags"].to_numpy()
    first = int(np.argmax(flags & FROZEN_IMU))
    assert 300 < first <= 306  # the 5th identical sample in a row
    assert (df["imu_age_pelvis"].iloc[first:420] < 0.05).all()  # every packet is "fresh" by its arrival
    after = df.iloc[first:420]
    assert (after["tau_cmd_l"] == 0).all() and (after["tau_cmd_r"] == 0).all()
    assert (after["flags"] & STALE_IMU).all() and stats.frozen_ticks >= 100


def test_decoder_counts_duplicates_and_follows_the_counter_across_its_wrap():
    from uniexo_pi.imu import _LpmsDecoder
    from uniexo_pi.lpbus import GET_SENSOR_DATA, encode_frame, encode_sensor_data

    dec = _LpmsDecoder(1, 0.002, False)

    def feed(counts, gyro, now):
        dec.feed(
            encode_frame(1, GET_SENSOR_DATA, encode_sensor_data(counts, np.array(gyro), np.array([1.0, 0, 0, 0]))), now
        )
        return dec.sample

    assert feed(0xFFFFFFFE, [0.1, 0, 0], 1.0).t_host == 1.0
    assert feed(0xFFFFFFFE, [0.1, 0, 0], 2.0).t_host == 1.0  # a duplicate does not refresh the sample
    s = feed(1, [0.1, 0, 0], 3.0)  # wrapped: new, but the same readings
    assert s.t_host == 3.0 and s.run == 2 and dec.duplicate_frames == 1 and dec.counter_restarts == 0
    assert feed(2, [0.2, 0, 0], 4.0).run == 1
    assert feed(0, [0.3, 0, 0], 5.0).t_host == 5.0 and dec.counter_restarts == 1  # the unit restarted


# --- config values that would disable safety ----------------------------------------------------


@pytest.mark.parametrize(
    "section, key, value",
    [
        ("motors", "iq_limit_a", -8.0),  # the clamp would send full positive current for every command
        ("motors", "iq_limit_a", math.nan),
        ("motors", "iq_limit_a", 1000.0),  # beyond the 0xA1 frame's int16 range
        ("motors", "kt_nm_per_a", math.inf),
        ("motors", "reply_timeout_s", math.nan),
        ("motors", "comm_timeout_ms", 0),  # switches the motor's own comm-loss stop off
        ("motors", "send_retries", -1),
        ("motors", "send_retry_s", 0.5),  # retries would eat many ticks
        ("safety", "max_temp_c", math.nan),  # NaN comparisons are false: never trips
        ("safety", "vel_limit_rad_s", math.nan),
        ("safety", "vel_limit_rad_s", -1.0),
        ("safety", "max_missed_replies", 0),
        ("safety", "rate_limit_nm_per_s", math.inf),
        ("safety", "imu_max_age_s", math.inf),
        ("safety", "imu_max_age_s", math.nan),
        ("safety", "soft_start_s", math.nan),
        ("safety", "soft_stop_s", -1.0),
        ("safety", "angle_min_rad", math.nan),
        ("safety", "angle_max_rad", math.inf),
        ("safety", "imu_max_identical", 1),
        ("safety", "max_gap_s", 0.0),
        ("safety", "max_gap_s", 1.0),  # longer than the motors' comm-loss timeout
        ("loop", "rate_hz", math.nan),
        ("imu", "timestamp_lsb_s", 0.0),
        ("imu", "flexion_axis", [math.nan, 1.0, 0.0]),
    ],
)
def test_config_value_that_disables_safety_is_refused_naming_the_key(section, key, value):
    from uniexo_pi.config import config_from_dict

    data = {"imu": {"backend": "sim"}}
    data.setdefault(section, {})[key] = value
    with pytest.raises(DeployError) as err:
        config_from_dict(data, where="dev.yaml")
    assert err.value.field == f"{section}.{key}" and "dev.yaml" in str(err.value)


@pytest.mark.parametrize(
    "section, key, value, field",
    [
        ("one_euro", "mincutoff", 0.0, "imu.one_euro.mincutoff"),
        ("one_euro", "beta", math.nan, "imu.one_euro.beta"),
    ],
)
def test_one_euro_params_are_checked_at_load(section, key, value, field):
    from uniexo_pi.config import config_from_dict

    with pytest.raises(DeployError) as err:
        config_from_dict({"imu": {"backend": "sim", section: {key: value}}})
    assert err.value.field == field


def test_yaml_nan_and_fractional_ints_are_refused(tmp_path):
    from uniexo_pi.config import load_config

    p = tmp_path / "device.yaml"
    p.write_text("imu: {backend: sim}\nsafety: {max_temp_c: .nan}\n")
    with pytest.raises(DeployError, match=r"\[safety\.max_temp_c\]"):
        load_config(p)
    p.write_text("imu: {backend: sim}\nsafety: {max_missed_replies: 2.7}\n")
    with pytest.raises(DeployError, match=r"\[safety\.max_missed_replies\].*not a valid int"):
        load_config(p)
    p.write_text("imu: {backend: sim}\nmotors: {comm_timeout_ms: .inf}\n")
    with pytest.raises(DeployError, match=r"\[motors\.comm_timeout_ms\]"):
        load_config(p)


# --- the motor-side clamp ------------------------------------------------------------------------


class _FakeBus:
    channel_info = "fake"

    def __init__(self, fail=None):
        self.sent, self.attempts, self.fail = [], 0, fail

    def send(self, msg):
        self.attempts += 1
        if self.fail is not None:
            exc = self.fail(self.attempts)
            if exc is not None:
                raise exc
        self.sent.append(bytes(msg.data))

    def shutdown(self):
        pass


def _iq(frame: bytes) -> float:
    return int.from_bytes(frame[4:6], "little", signed=True) * IQ_LSB_A


def test_nan_command_gives_zero_current_and_limits_hold():
    bus = _FakeBus()
    link = MotorLink(bus, 1, kt_nm_per_a=3.13, direction=-1, iq_limit_a=8.0)
    for tau in (math.nan, math.inf, -math.inf, 1e9, -1e9, 5.0):
        link.send_torque(tau)
    iq = [_iq(f) for f in bus.sent]
    assert iq[0] == 0.0  # was +8 A: max(-lim, min(lim, nan)) is +lim
    assert iq[1:5] == [-8.0, 8.0, -8.0, 8.0]  # direction -1
    assert iq[5] == pytest.approx(-5.0 / 3.13, abs=0.01)
    assert _iq(torque_frame(math.nan)) == 0.0 and _iq(torque_frame(1e12)) == pytest.approx(327.67)


@pytest.mark.parametrize("kw", [{"iq_limit_a": -8.0}, {"iq_limit_a": math.nan}, {"kt_nm_per_a": 0.0}, {"direction": 0}])
def test_motor_link_refuses_limits_that_invert_or_disable_the_clamp(kw):
    with pytest.raises(ValueError):
        MotorLink(_FakeBus(), 1, **{"kt_nm_per_a": 3.13, **kw})


# --- non-finite values at every stage of the chain -----------------------------------------------


def test_nan_quaternions_from_a_unit_stop_the_torque(rig_factory):
    rig = rig_factory()
    rig.imus["thigh_l"].nan_from = 3.0
    rig.run(4.0)
    df = read_log(rig)
    assert _live_torque(df, 280, 300) > 0.1
    after = df.iloc[306:390]
    assert (after["tau_cmd_l"] == 0).all() and (after["tau_cmd_r"] == 0).all() and (after["flags"] & STALE_IMU).all()


def test_nonfinite_filtered_kinematics_zero_the_torque_and_reset_the_filter(rig_factory):
    rig = rig_factory(cfg_overrides={"safety": {"soft_start_s": 0.5}})
    oe = rig.runtime.one_euro
    real = oe.filter_floats
    calls = {"n": 0}

    def poisoned(x, t):
        k = calls["n"]
        calls["n"] += 1
        out = real(x, t)
        return [math.nan, *out[1:]] if 250 <= k < 253 else out

    oe.filter_floats = poisoned
    stats = rig.run(4.0)
    df = read_log(rig)
    bad = df.iloc[250:253]
    assert (bad["flags"] & NONFINITE).all() and (bad["tau_cmd_l"] == 0).all() and (bad["tau_cmd_r"] == 0).all()
    assert (df["flags"].iloc[253:282] & WARMUP).all()  # the window starts over, no NaN kept in it
    assert np.isfinite(df["hip_angle_l"].iloc[290:]).all() and _live_torque(df, 330, 380) > 0.05
    assert stats.fault is None


def test_controller_refuses_nonfinite_kinematics_and_filter_state(bundle_dir):
    from uniexo_pi.bundle import load_bundle
    from uniexo_pi.config import SafetyConfig

    ctrl = Controller(load_bundle(bundle_dir), SafetyConfig(soft_start_s=0.0), 100.0)
    for _ in range(40):
        res = ctrl.step([0.2, 0.3], [0.5, -0.5], True)
    assert np.all(np.isfinite(res.tau_cmd))
    res = ctrl.step([math.nan, 0.3], [0.5, -0.5], True)
    assert res.flags & NONFINITE and np.all(res.tau_cmd == 0) and ctrl.window.count == 0
    for _ in range(40):
        ctrl.step([0.2, 0.3], [0.5, -0.5], True)
    ctrl.lowpass._z[0][1][0] = math.nan  # the right leg's filter state corrupted
    res = ctrl.step([0.2, 0.3], [0.5, -0.5], True)
    assert res.flags & NONFINITE and res.tau_cmd[1] == 0.0 and np.isfinite(res.tau_cmd[0])
    res = ctrl.step([0.2, 0.3], [0.5, -0.5], True)
    assert np.all(np.isfinite(res.tau_cmd))  # the channel was reset, not left poisoned


@pytest.mark.parametrize(
    "section, key, value",
    [
        ("output", "tau_max", math.inf),
        ("filter", "sos", [[math.nan, 0.0, 0.0, 1.0, 0.0, 0.0]]),
        ("filter", "sos", [[1.0, 0.0, 0.0, 1.0, -2.5, 1.2]]),  # poles outside the unit circle
        ("window", "rate_hz", math.nan),
        ("parity", "tolerance", math.nan),
    ],
)
def test_sidecar_with_nonfinite_or_unstable_numbers_is_refused(bundle_dir, section, key, value):
    import json

    from uniexo_pi.bundle import Sidecar

    data = json.loads((bundle_dir / "sidecar.json").read_text())
    data[section][key] = value
    with pytest.raises(DeployError) as err:
        Sidecar.from_json(data, where="sidecar.json")
    assert err.value.field == f"{section}.{key}"


# --- the torque limit on what is sent ------------------------------------------------------------


def test_square_wave_output_never_exceeds_tau_max_after_the_lowpass(bundle_dir):
    """Clip before a Butterworth low-pass alone overshoots: 15.98 N*m against 15 N*m."""
    from uniexo_pi.bundle import load_bundle
    from uniexo_pi.config import SafetyConfig

    class Square:
        def __init__(self):
            self.k = 0

        def moments(self, w):
            self.k += 1
            return np.array([1.0, -1.0]) if (self.k // 50) % 2 == 0 else np.array([-1.0, 1.0])

    bundle = load_bundle(bundle_dir)
    ctrl = Controller(bundle, SafetyConfig(soft_start_s=0.0, rate_limit_nm_per_s=1e4), 100.0, policy=Square())
    cmds, flags = [], 0
    for _ in range(600):
        res = ctrl.step([0.2, 0.3], [0.5, -0.5], True)
        cmds.append(res.tau_cmd.copy())
        flags |= res.flags
    cmds = np.array(cmds)
    assert np.abs(cmds).max() <= bundle.sidecar.tau_max
    assert np.abs(cmds).max() == bundle.sidecar.tau_max and flags & TAU_CLAMPED  # it did bind


def test_torque_on_the_bus_holds_the_limit(rig_factory):
    rig = rig_factory(cfg_overrides={"safety": {"rate_limit_nm_per_s": 1e4, "soft_start_s": 0.0}})
    k = {"n": 0}

    def square(w):
        k["n"] += 1
        return np.array([3.0, -3.0]) if (k["n"] // 40) % 2 == 0 else np.array([-3.0, 3.0])

    rig.runtime.controller.policy.moments = square
    sent = {leg: [] for leg in "lr"}
    for leg, link in rig.links.items():
        real = link.bus.send

        def spy(msg, real=real, leg=leg):
            if msg.data[0] == 0xA1:
                sent[leg].append(_iq(bytes(msg.data)))
            return real(msg)

        link.bus.send = spy
    rig.run(3.0)
    tau_max, kt = rig.bundle.sidecar.tau_max, rig.cfg.motors.kt_nm_per_a
    for leg in "lr":
        tau = np.abs(sent[leg]) * kt
        assert tau.max() <= tau_max + 0.5 * IQ_LSB_A * kt  # the 0.01 A quantisation only
        assert tau.max() > 0.95 * tau_max
    assert (read_log(rig)["flags"] & TAU_CLAMPED).any()


# --- stalls and clock jumps ----------------------------------------------------------------------


class _JumpClock:
    """A SimClock whose time jumps by `jump` s once, while the loop sleeps towards `at`."""

    def __init__(self, at: float, jump: float):
        self.t, self.at, self.jump = 0.0, at, jump

    def now(self):
        return self.t

    def sleep_until(self, t):
        self.t = max(self.t, t)
        if self.at is not None and self.t >= self.at:
            self.t += self.jump
            self.at = None


def _check_reset_and_soft_start(df, k):
    assert _live_torque(df, k - 20, k) > 0.1 and df["gain"].iloc[k - 1] == 1.0
    assert df["flags"].iloc[k] & STALL
    assert df["tau_cmd_l"].iloc[k] == 0 and df["tau_cmd_r"].iloc[k] == 0 and df["gain"].iloc[k] == 0.0
    assert (df["flags"].iloc[k + 1 : k + 29] & WARMUP).all()  # the window refills after the gap
    back = df.iloc[k + 30 : k + 60]
    assert (back["flags"] & SOFT_START).all() and back["gain"].iloc[0] < 0.05  # from zero, not full gain


@pytest.mark.parametrize("jump", [0.3, 5.0])
def test_forward_clock_jump_resets_and_soft_starts(rig_factory, jump):
    rig = rig_factory(seconds=12.0)
    rig.runtime.clock = _JumpClock(at=3.0, jump=jump)
    stats = rig.run(3.0 + jump + 1.5)
    df = read_log(rig)
    k = int(np.argmax(df["flags"].to_numpy() & STALL))
    assert k == 300 and df["t"].iloc[k + 1] - df["t"].iloc[k] >= jump
    _check_reset_and_soft_start(df, k)
    assert stats.stalls == 1 and stats.fault is None


def test_stall_inside_a_tick_sends_zero_then_soft_starts(rig_factory):
    rig = rig_factory()

    def stall(tick, t):
        if tick == 250:
            rig.clock.t += 0.2  # e.g. the process stopped between reading the IMUs and sending

    rig.runtime.on_tick = stall
    stats = rig.run(4.0)
    df = read_log(rig)
    _check_reset_and_soft_start(df, 250)
    assert stats.stalls == 1  # one event, not again at the next wake


def test_backward_clock_step_counts_as_a_gap(rig_factory):
    rig = rig_factory()

    class BackClock(_JumpClock):
        def now(self):
            return self.t - (0.5 if self.t >= 3.0 and not self.done else 0.0)

    clock = BackClock(at=None, jump=0.0)
    clock.done = False
    rig.runtime.clock = clock

    def once(tick, t):
        if clock.t >= 3.0 and not clock.done:
            clock.done = True

    rig.runtime.on_tick = once
    rig.run(4.0)
    df = read_log(rig)
    assert (df["flags"] & STALL).any()
    k = int(np.argmax(df["flags"].to_numpy() & STALL))
    assert df["tau_cmd_l"].iloc[k] == 0 and df["gain"].iloc[k] == 0.0


# --- CAN errors ----------------------------------------------------------------------------------


def _enobufs():
    import can

    return can.CanOperationError("Failed to transmit: No buffer space available", errno.ENOBUFS)


def _inject_send_errors(link, make_error, when):
    real = link.bus.send
    state = {"calls": 0, "failed": 0}

    def send(msg, *a, **k):
        state["calls"] += 1
        if when(state):
            state["failed"] += 1
            raise make_error()
        return real(msg, *a, **k)

    link.bus.send = send
    return state


def test_transient_can_send_error_is_retried_and_the_session_goes_on(rig_factory):
    rig = rig_factory()
    armed = {"on": False}
    rig.runtime.on_tick = lambda tick, t: armed.update(on=tick in (150, 200))
    # the first attempt of each frame in those ticks fails, its retry goes through
    state = _inject_send_errors(rig.links["l"], _enobufs, lambda s: armed["on"] and s["calls"] % 2 == 1)
    stats = rig.run(3.0)
    df = read_log(rig)
    assert stats.fault is None and stats.send_retries >= 2 and state["failed"] >= 2
    assert df["flags"].iloc[150] & SEND_RETRY and len(df) > 290


def test_persistent_transient_error_is_a_fault_within_the_retry_budget(rig_factory):
    import time

    rig = rig_factory()
    armed = {"on": False}
    rig.runtime.on_tick = lambda tick, t: armed.update(on=tick >= 150)
    state = _inject_send_errors(rig.links["r"], _enobufs, lambda s: armed["on"])
    t0 = time.perf_counter()
    stats = rig.run(3.0)
    assert time.perf_counter() - t0 < 30
    assert stats.fault and "transient error persisted" in stats.fault and state["failed"] >= 2  # retried
    assert len(read_log(rig)) == 151
    assert CMD_OFF in rig.sim_motors["l"].commands and not rig.sim_motors["l"].on


def test_send_retries_are_bounded_and_only_for_transient_errors():
    import can

    bus = _FakeBus(fail=lambda n: can.CanOperationError("Failed to transmit: Network is down", errno.ENETDOWN))
    link = MotorLink(bus, 1, kt_nm_per_a=3.13, send_retries=5, send_retry_s=0.01)
    with pytest.raises(MotorFault, match="Network is down"):
        link.send_torque(1.0)
    assert bus.attempts == 1  # not transient: no retry
    bus = _FakeBus(fail=lambda n: _enobufs())
    # budgets with room for a loaded machine's late wake-ups: the counts are what is checked here
    link = MotorLink(bus, 1, kt_nm_per_a=3.13, send_retries=3, send_retry_s=1.0)
    with pytest.raises(MotorFault, match="transient error persisted"):
        link.send_torque(1.0)
    assert bus.attempts == 4  # one try and three retries, no more
    bus = _FakeBus(fail=lambda n: _enobufs())
    link = MotorLink(bus, 1, kt_nm_per_a=3.13, send_retries=3, send_retry_s=0.0)
    with pytest.raises(MotorFault):
        link.send_torque(1.0)
    assert bus.attempts == 1  # no time budget, no retry
    bus = _FakeBus(fail=lambda n: _enobufs() if n <= 2 else None)
    link = MotorLink(bus, 1, kt_nm_per_a=3.13, send_retries=3, send_retry_s=0.5)
    assert link.send_torque(1.0) == 2 and len(bus.sent) == 1 and link.retried_sends == 2
    buffer_full = can.CanOperationError("Transmit buffer full")  # socketcan's own wording, no errno
    from uniexo_pi.motor import is_transient_send_error

    assert is_transient_send_error(buffer_full) and is_transient_send_error(OSError(errno.EAGAIN, "again"))
    assert not is_transient_send_error(OSError(errno.ENETDOWN, "down"))


def test_can_receive_error_is_a_fault_not_an_exception(rig_factory):
    import can

    rig = rig_factory()
    link = rig.links["l"]
    real = link.bus.recv
    armed = {"on": False}
    rig.runtime.on_tick = lambda tick, t: armed.update(on=tick == 120)

    def recv(*a, **k):
        if armed["on"]:
            raise can.CanOperationError("Error receiving: Network is down", errno.ENETDOWN)
        return real(*a, **k)

    link.bus.recv = recv
    stats = rig.run(3.0)
    assert stats.fault and "receive failed" in stats.fault and len(read_log(rig)) == 121


# --- exit codes and the restart policy -----------------------------------------------------------


def _hardware_yaml(tmp_path) -> Path:
    p = tmp_path / "device.yaml"
    p.write_text(
        "imu:\n  backend: ble\n  characteristic: uuid\n  pelvis: {address: 'AA:01'}\n"
        "  thigh_l: {address: 'AA:02', sensor_id: 2}\n  thigh_r: {address: 'AA:03', sensor_id: 3}\n"
        f"log: {{dir: '{tmp_path / 'logs'}', format: csv}}\n"
    )
    return p


def test_motor_errors_at_start_exit_with_the_no_restart_code(bundle_dir, tmp_path, monkeypatch, capsys):
    import uniexo_pi.cli as cli

    monkeypatch.setattr(cli.signal, "signal", lambda *a: None)  # keep pytest's own handlers
    rig = Rig(bundle_dir)
    try:
        rig.sim_motors["r"].error_bits = 0x0004
        monkeypatch.setattr(cli, "build_sources", lambda cfg: (rig.imus, rig.links))
        code = cli.main(
            ["run", "--bundle", str(bundle_dir), "--config", str(_hardware_yaml(tmp_path)), "--duration", "1"]
        )
    finally:
        rig.close()
    assert code == cli.EXIT_MOTOR_FAULT == 3  # was an uncaught RuntimeError: exit 1, restarted by systemd
    assert "low voltage" in capsys.readouterr().out and rig.sim_motors["r"].torque_commands == 0


def test_internal_error_in_the_session_is_not_restarted(bundle_dir, tmp_path, monkeypatch, capsys):
    import uniexo_pi.cli as cli
    from uniexo_pi.runtime import Runtime

    rig = Rig(bundle_dir)

    def broken(self, duration_s=None):
        raise ZeroDivisionError("a bug")

    try:
        monkeypatch.setattr(cli.signal, "signal", lambda *a: None)
        monkeypatch.setattr(cli, "build_sources", lambda cfg: (rig.imus, rig.links))
        monkeypatch.setattr(Runtime, "run", broken)
        code = cli.main(["run", "--bundle", str(bundle_dir), "--config", str(_hardware_yaml(tmp_path))])
    finally:
        rig.close()
    assert code == cli.EXIT_INTERNAL and "internal error, motors off" in capsys.readouterr().err
    assert rig.sim_motors["l"].commands[-1] == CMD_OFF


@pytest.mark.parametrize(
    "yaml_text, field",
    [
        ("imu: {backend: sim}\n", "imu.backend"),  # was accepted, then ignored (BLE with empty addresses)
        (
            "imu: {backend: ble, characteristic: u, pelvis: {address: a}, thigh_l: {address: b}, "
            "thigh_r: {address: c}}\n"
            "motors: {interface: virtual}\n",
            "motors.interface",
        ),
    ],
)
def test_run_refuses_simulated_backends(bundle_dir, tmp_path, capsys, yaml_text, field):
    from uniexo_pi.cli import EXIT_BAD_INPUT, main

    p = tmp_path / "device.yaml"
    p.write_text(yaml_text)
    assert main(["run", "--bundle", str(bundle_dir), "--config", str(p)]) == EXIT_BAD_INPUT
    assert f"[{field}]" in capsys.readouterr().err


def test_unit_file_prevents_restart_on_every_code_that_needs_a_person():
    from uniexo_pi import cli

    line = next(x for x in UNIT.read_text().splitlines() if x.startswith("RestartPreventExitStatus="))
    codes = {int(c) for c in line.split("=", 1)[1].split() if c.isdigit()}
    assert codes == {cli.EXIT_BAD_INPUT, cli.EXIT_MOTOR_FAULT, cli.EXIT_INTERNAL}
    assert cli.EXIT_NOT_READY not in codes and "Restart=on-failure" in UNIT.read_text()


# --- the device's own torque limit (issue 34) ----------------------------------------------------


def test_a_bundle_above_the_devices_torque_limit_is_refused(tmp_path, weights, monkeypatch, capsys):
    """Was: the bundle's tau_max was the only limit; a raised one drove about 25 N*m (the current cap) into the hip."""
    from pi_testkit import write_bundle

    import uniexo_pi.cli as cli

    strong = write_bundle(tmp_path / "strong", weights, tau_max=25.0)
    with pytest.raises(DeployError, match=r"\[output\.tau_max\]: 25 N\*m exceeds this device's limit"):
        Rig(strong)
    opened = []
    monkeypatch.setattr(cli, "build_sources", lambda cfg: opened.append(cfg))
    code = cli.main(["run", "--bundle", str(strong), "--config", str(_hardware_yaml(tmp_path))])
    err = capsys.readouterr().err
    assert code == cli.EXIT_BAD_INPUT and "safety.tau_max_nm = 15 N*m" in err and "refused" in err
    assert opened == [] and not (tmp_path / "logs").exists()  # nothing opened, no empty session log


def test_the_motor_link_holds_the_devices_torque_limit():
    bus = _FakeBus()
    link = MotorLink(bus, 1, kt_nm_per_a=3.13, direction=1, iq_limit_a=8.0, tau_limit_nm=15.0)
    for tau in (25.0, -25.0, 10.0):
        link.send_torque(tau)
    iq = [_iq(f) for f in bus.sent]
    assert iq[0] == pytest.approx(15.0 / 3.13, abs=0.01) and iq[1] == pytest.approx(-15.0 / 3.13, abs=0.01)
    assert iq[2] == pytest.approx(10.0 / 3.13, abs=0.01)  # was 8 A (25 N*m) for the first two


def test_the_controller_clamps_to_the_device_limit_even_unchecked(bundle_dir):
    """A caller that skips the check (HIL tools, a test) still gets the smaller of the two limits."""
    from uniexo_pi.config import SafetyConfig
    from uniexo_pi.controller import Controller

    bundle = load_bundle(bundle_dir)
    safety = SafetyConfig(tau_max_nm=20.0)
    assert Controller(bundle, safety, 100.0).tau_max == 15.0
    with pytest.raises(DeployError, match=r"\[output\.tau_max\]"):
        Controller(bundle, SafetyConfig(tau_max_nm=10.0), 100.0)


@pytest.mark.parametrize(
    "section, key, value, field",
    [
        ("safety", "tau_max_nm", 100.0, "safety.tau_max_nm"),
        ("safety", "tau_max_nm", math.nan, "safety.tau_max_nm"),
        ("motors", "iq_limit_a", 300.0, "motors.iq_limit_a"),  # 939 N*m of current cap
        ("motors", "kt_nm_per_a", 50.0, "motors.iq_limit_a"),
        ("motors", "status_every", 10**9, "motors.status_every"),  # error bits never read
    ],
)
def test_torque_and_status_ranges_hold(section, key, value, field):
    from uniexo_pi.config import config_from_dict

    with pytest.raises(DeployError) as err:
        config_from_dict({"imu": {"backend": "sim"}, section: {key: value}})
    assert err.value.field == field
