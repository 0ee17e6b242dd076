import numpy as np

from uniexo_pi.imu import SimulatedLpms
from uniexo_pi.kinematics import hip_kinematics, synthesize_imu_streams


def _hips(T=300, dt=0.01):
    t = np.arange(T) * dt
    w = 2 * np.pi * 1.1
    angle = np.stack([0.3 + 0.5 * np.sin(w * t), 0.3 + 0.5 * np.sin(w * t + np.pi)], axis=1)
    vel = np.stack([0.5 * w * np.cos(w * t), 0.5 * w * np.cos(w * t + np.pi)], axis=1)
    return angle, vel


def test_relative_orientation_recovers_hip_flexion_exactly():
    angle, vel = _hips()
    s = synthesize_imu_streams(angle, vel, 0.01, yaw_rate=0.7, pelvis_pitch_amp=0.1)
    qp, wp = s["pelvis"]
    for j, leg in enumerate("lr"):
        qt, wt = s[f"thigh_{leg}"]
        a, v = hip_kinematics(qp, qt, wp, wt)
        np.testing.assert_allclose(a, angle[:, j], atol=1e-9)
        np.testing.assert_allclose(v, vel[:, j], atol=1e-9)
    # the pelvis alone moves (yaw and pitch): the absolute thigh orientation is not the hip angle
    qt, _ = s["thigh_l"]
    assert np.max(np.abs(2 * np.arctan2(-qt[:, 2], qt[:, 0]) - angle[:, 0])) > 0.05


def test_through_lpbus_bytes_float32_precision():
    angle, vel = _hips(120)
    s = synthesize_imu_streams(angle, vel, 0.01)
    srcs = {n: SimulatedLpms(n, *s[n], sensor_id=i + 1) for i, n in enumerate(s)}
    out = []
    for k in range(120):
        smp = [srcs[n].latest(k * 0.01) for n in ("pelvis", "thigh_l", "thigh_r")]
        a, v = hip_kinematics(
            smp[0].quat, np.stack([smp[1].quat, smp[2].quat]), smp[0].gyro, np.stack([smp[1].gyro, smp[2].gyro])
        )
        out.append(np.concatenate([a, v]))
        assert smp[0].t_sensor == round(k * 0.01 / 0.002) * 0.002
    out = np.array(out)
    np.testing.assert_allclose(out[:, :2], angle, atol=2e-6)
    np.testing.assert_allclose(out[:, 2:], vel, atol=2e-5)


def test_simulated_unit_faults():
    angle, vel = _hips(100)
    q, w = synthesize_imu_streams(angle, vel, 0.01)["pelvis"]
    src = SimulatedLpms("pelvis", q, w)
    src.dropouts.append((0.2, 0.5))
    src.corrupt_every = 7
    seen = []
    for k in range(100):
        smp = src.latest(k * 0.01)
        seen.append(smp.t_sensor if smp is not None else None)
    assert src.parser.bad_checksum == len([k for k in range(100) if k % 7 == 0 and not 20 <= k < 50])
    assert seen[45] == seen[25] or seen[45] < 0.2  # nothing new arrives inside the drop-out
    src2 = SimulatedLpms("pelvis", q, w)
    src2.nan_from = 0.1
    for k in range(30):
        last = src2.latest(k * 0.01)
    assert last.t_sensor < 0.1  # NaN frames are refused, the last good sample ages


def test_per_tick_float_version_equals_vectorised():
    from uniexo_pi.kinematics import hip_kinematics_tick

    angle, vel = _hips(50)
    s = synthesize_imu_streams(angle, vel, 0.01, yaw_rate=0.5, pelvis_pitch_amp=0.2)
    qp, wp = s["pelvis"]
    for k in range(0, 50, 7):
        a, v = hip_kinematics_tick(
            qp[k], (s["thigh_l"][0][k], s["thigh_r"][0][k]), wp[k], (s["thigh_l"][1][k], s["thigh_r"][1][k])
        )
        for j, leg in enumerate("lr"):
            ea, ev = hip_kinematics(qp[k], s[f"thigh_{leg}"][0][k], wp[k], s[f"thigh_{leg}"][1][k])
            assert abs(a[j] - ea) < 1e-12 and abs(v[j] - ev) < 1e-12
