"""Every safety behaviour by fault injection on the simulated IMUs and the simulated CAN bus."""

import numpy as np
import pyarrow.parquet as pq
import pytest
from pi_testkit import gait, read_log

from uniexo_pi.controller import ENVELOPE_L, MOTOR_FAULT, NONFINITE, RATE_LIMITED, REPLY_TIMEOUT, SOFT_START, STALE_IMU
from uniexo_pi.motor import CMD_COMM_TIMEOUT, CMD_OFF, CMD_STATUS1, CMD_TORQUE


def test_normal_session_soft_start_torque_reaches_motors_then_off(rig_factory):
    rig = rig_factory()
    stats = rig.run(4.0)
    df = read_log(rig)
    assert stats.fault is None and stats.missed_deadlines == 0 and stats.stale_ticks == 0
    for leg, sim in rig.sim_motors.items():
        assert sim.commands[0] == CMD_COMM_TIMEOUT and sim.comm_timeout_ms == 100
        assert sim.commands[-1] == CMD_OFF and not sim.on
        assert CMD_STATUS1 in sim.commands and sim.torque_commands >= 400
    g = df["gain"].to_numpy()
    assert g[40] < 0.2 and g[240] == 1.0 and np.all(np.diff(g[29:230]) >= 0)
    assert df["flags"].to_numpy()[35] & SOFT_START
    # measured torque = commanded torque quantised to 0.01 A, the right motor mirrored on the bus
    live = df.iloc[100:400]
    np.testing.assert_allclose(live["tau_meas_l"], live["tau_cmd_l"], atol=0.0157 + 1e-9)
    np.testing.assert_allclose(live["tau_meas_r"], live["tau_cmd_r"], atol=0.0157 + 1e-9)
    assert live["tau_cmd_l"].abs().max() > 0.1
    assert pq.read_schema(rig.log.path).metadata[b"bundle_sha256"].decode() == rig.bundle.sha256


def test_stale_imu_zeroes_torque_within_one_tick_and_restarts_softly(rig_factory):
    rig = rig_factory()
    rig.imus["thigh_l"].dropouts.append((3.0, 3.3))
    rig.run(4.5)
    df = read_log(rig)
    age = df["imu_age_thigh_l"].to_numpy()
    first = int(np.argmax(age > 0.05))
    assert 300 < first < 310
    assert df["tau_cmd_l"].iloc[first - 1] != 0 and df["tau_cmd_r"].iloc[first - 1] != 0
    stale = df.iloc[first : first + 20]
    assert (stale["tau_cmd_l"] == 0).all() and (stale["tau_cmd_r"] == 0).all()
    assert (stale["flags"] & STALE_IMU).all()
    back = df.iloc[340:]
    assert back["gain"].iloc[0] < 0.1 and back["gain"].max() > back["gain"].iloc[0]  # soft start again


def test_nonfinite_network_output_gives_zero(rig_factory):
    rig = rig_factory()
    ctrl = rig.runtime.controller
    real = ctrl.policy.moments
    ticks = {"n": 0}

    def flaky(x):
        ticks["n"] += 1
        m = real(x)
        return np.array([np.nan, m[1]]) if 250 <= ticks["n"] < 255 else m

    ctrl.policy.moments = flaky
    rig.run(3.5)
    df = read_log(rig)
    bad = df[(df["flags"] & NONFINITE) != 0]
    assert len(bad) == 5
    assert (bad["tau_cmd_l"] == 0).all() and (bad["tau_cmd_r"] == 0).all()
    assert np.isfinite(df["tau_cmd_l"]).all()


def test_envelope_zeroes_only_the_leg_outside(rig_factory):
    angle, vel = gait(800)
    angle[:, 0] += np.where((np.arange(800) >= 300) & (np.arange(800) < 350), 2.0, 0.0)  # beyond flexion limit
    rig = rig_factory(
        angle=angle, vel=vel, cfg_overrides={"imu": {"one_euro": {"mincutoff": 50.0, "beta": 0.0, "dcutoff": 1.0}}}
    )
    rig.run(4.0)
    df = read_log(rig)
    out = df[(df["flags"] & ENVELOPE_L) != 0]
    assert len(out) > 30
    assert (out["tau_cmd_l"] == 0).all() and (out["tau_cmd_r"].abs() > 0).any()


def test_rate_limit_bounds_the_command_slew(rig_factory):
    rig = rig_factory(cfg_overrides={"safety": {"rate_limit_nm_per_s": 20.0, "soft_start_s": 0.0}})
    rig.run(3.0)
    df = read_log(rig)
    assert ((df["flags"] & RATE_LIMITED) != 0).sum() > 10
    slew = np.abs(np.diff(df["tau_cmd_l"].to_numpy()[30:300]))  # before the soft stop
    # a filter's output slew is bounded by its input slew times the L1 norm of its impulse response
    from uniexo_pi.filters import SosFilter

    f = SosFilter(rig.bundle.sidecar.filter_sos, 1)
    h_l1 = sum(abs(f.step(np.array([1.0 if k == 0 else 0.0]))[0]) for k in range(500))
    assert 1.0 < h_l1 < 1.5
    assert slew.max() <= h_l1 * 20.0 * 0.01 + 1e-9
    assert slew.max() > 0.9 * 20.0 * 0.01  # and the limit is what binds


@pytest.mark.parametrize("fault", ["error_bits", "temperature"])
def test_motor_error_or_over_temperature_switches_both_motors_off(rig_factory, fault):
    rig = rig_factory()

    def inject(tick, t):
        if tick == 150:
            if fault == "error_bits":
                rig.sim_motors["r"].error_bits = 0x0010
            else:
                rig.sim_motors["r"].temperature_c = 85.0

    rig.runtime.on_tick = inject
    stats = rig.run(5.0)
    assert stats.fault and ("over current" in stats.fault or "over temperature" in stats.fault)
    for sim in rig.sim_motors.values():
        assert CMD_OFF in sim.commands and not sim.on
        last_off = len(sim.commands) - 1 - sim.commands[::-1].index(CMD_OFF)
        assert CMD_TORQUE not in sim.commands[last_off:]
    df = read_log(rig)
    assert (df["flags"].iloc[-1] & MOTOR_FAULT) and df["tau_cmd_l"].iloc[-1] == 0
    assert len(df) < 170  # the session ended at the fault


def test_reply_timeouts_are_counted_and_acted_on(rig_factory):
    rig = rig_factory()

    def inject(tick, t):
        rig.sim_motors["l"].drop_replies = 100 <= tick < 102 or tick >= 200

    rig.runtime.on_tick = inject
    stats = rig.run(5.0)
    df = read_log(rig)
    assert ((df["flags"] & REPLY_TIMEOUT) != 0).iloc[100:103].sum() >= 2  # short drop: counted, no fault
    assert stats.fault and "consecutive replies missing" in stats.fault
    assert stats.reply_timeouts["l"] >= 7 and stats.reply_timeouts["r"] == 0
    assert 204 <= len(df) <= 206
    assert CMD_OFF in rig.sim_motors["r"].commands


def test_motor_reporting_errors_at_start_is_refused(rig_factory):
    rig = rig_factory()
    rig.sim_motors["l"].error_bits = 0x0004
    with pytest.raises(RuntimeError, match="low voltage"):
        rig.runtime.start_motors()
    assert rig.sim_motors["l"].torque_commands == 0


def test_soft_stop_and_abort_and_exceptions_all_end_with_motors_off(rig_factory):
    rig = rig_factory(cfg_overrides={"safety": {"soft_stop_s": 0.5}})
    rig.runtime.on_tick = lambda tick, t: rig.runtime.stop_event.set() if tick == 300 else None
    rig.run(None)
    df = read_log(rig)
    assert 345 <= len(df) <= 355 and df["gain"].iloc[-1] == 0.0
    assert np.all(np.diff(df["gain"].to_numpy()[300:]) <= 0)
    assert rig.sim_motors["l"].commands[-1] == CMD_OFF

    rig2 = rig_factory()

    def boom(tick, t):
        if tick == 120:
            raise RuntimeError("sensor thread died")

    rig2.runtime.on_tick = boom
    with pytest.raises(RuntimeError, match="sensor thread died"):
        rig2.run(3.0)
    assert rig2.sim_motors["l"].commands[-1] == CMD_OFF and rig2.sim_motors["r"].commands[-1] == CMD_OFF

    rig3 = rig_factory()
    rig3.runtime.on_tick = lambda tick, t: rig3.runtime.abort_event.set() if tick == 80 else None
    rig3.run(None)
    assert rig3.sim_motors["r"].commands[-1] == CMD_OFF and len(read_log(rig3)) == 81


def test_motor_switches_itself_off_when_commands_stop():
    import time

    from uniexo_pi.motor import MotorLink, SimulatedMotor, comm_timeout_frame, open_bus

    sim = SimulatedMotor("commloss", 2)
    link = MotorLink(open_bus("virtual", "commloss"), 2, kt_nm_per_a=3.13)
    try:
        assert link.request(comm_timeout_frame(50), 0.05) is not None
        link.send_torque(5.0)
        assert link.recv(0.05) is not None and sim.on
        time.sleep(0.2)  # the Pi "hangs": no more commands
        assert not sim.on and sim.iq_a == 0.0
    finally:
        sim.close()
        link.close()
