"""The end-to-end test: 60 s of walking and running through simulated IMUs, the real runtime loop and
simulated motors; the commanded torque equals the offline policy on the same windows."""

import numpy as np
import pyarrow.parquet as pq
import pytest

from uniexo.export.bundle import export_bundle
from uniexo.export.hil import offline_command, replay, replay_kinematics, synthetic_gait_clips


@pytest.fixture
def bundle(checkpoint, tmp_path):
    export_bundle(checkpoint, tmp_path / "bundle")
    return tmp_path / "bundle"


def test_hil_replay_matches_offline_policy(checkpoint, bundle, tmp_path):
    from uniexo.motion.schema import write_motion
    from uniexo_pi.controller import RATE_LIMITED

    write_motion(tmp_path / "train.parquet", synthetic_gait_clips(30.0, 30.0, seed=3))
    angle, vel, skill, source = replay_kinematics(tmp_path / "train.parquet")
    assert angle.shape == (6000, 2) and source.endswith("train.parquet") and set(skill) == {"walk", "run"}
    res = replay(
        bundle,
        angle,
        vel,
        tmp_path / "session.parquet",
        device={"safety": {"rate_limit_nm_per_s": 2000.0}, "motors": {"reply_timeout_s": 0.05}},
        tag="hil_e2e",
    )
    st = res.stats
    assert st.fault is None and st.missed_deadlines == 0 and st.stale_ticks == 0
    assert st.ticks >= 5990 and st.reply_timeouts == {"l": 0, "r": 0}
    df = pq.read_table(res.log_path).to_pandas()
    meta = pq.read_schema(res.log_path).metadata
    assert meta[b"bundle_sha256"].decode() == res.bundle_sha256
    # the runtime's kinematics are the replayed hip angles through LpBus (float32) and the One Euro filter
    from uniexo_pi.config import OneEuroConfig
    from uniexo_pi.filters import OneEuroFilter

    oe = OneEuroConfig()
    f = OneEuroFilter(4, oe.mincutoff, oe.beta, oe.dcutoff)
    expect = np.stack([f(np.concatenate([angle[k], vel[k]]), k * 0.01) for k in range(len(df))])
    np.testing.assert_allclose(df[["hip_angle_l", "hip_angle_r"]].to_numpy(), expect[:, :2], atol=1e-4)
    np.testing.assert_allclose(df[["hip_vel_l", "hip_vel_r"]].to_numpy(), expect[:, 2:], atol=1e-3)
    ref = offline_command(checkpoint, df)
    idx = ref["index"]
    assert len(idx) >= 5900
    np.testing.assert_allclose(df["moment_l"].to_numpy()[idx], ref["moment"][:, 0], atol=1e-5)
    np.testing.assert_allclose(df["moment_r"].to_numpy()[idx], ref["moment"][:, 1], atol=1e-5)
    full = df["gain"].to_numpy()[idx] == 1.0
    assert full.sum() > 5000 and not (df["flags"].to_numpy()[idx][full] & RATE_LIMITED).any()
    for j, leg in enumerate("lr"):
        dev = df[f"tau_cmd_{leg}"].to_numpy()[idx][full]
        off = ref["tau"][full, j]
        assert np.abs(dev).max() > 0.5  # a real command, not zeros
        np.testing.assert_allclose(dev, off, atol=2e-4)  # float32 network + filter rounding
    # measured torque at the motor within the 0.01 A current quantisation
    np.testing.assert_allclose(
        df["tau_meas_l"].to_numpy()[idx][full], df["tau_cmd_l"].to_numpy()[idx][full], atol=0.0157
    )


def test_replay_defaults_to_synthetic_when_no_motion_table(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    angle, vel, skill, source = replay_kinematics(None, walk_s=1.0, run_s=1.0)
    assert source == "synthetic" and angle.shape == (200, 2) and list(skill[:1]) == ["walk"]
