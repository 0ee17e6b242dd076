import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from uniexo.errors import InputError
from uniexo.eval.device_logs import (
    REQUIRED_COLUMNS,
    Session,
    analyse_logs,
    analyse_session,
    positive_work_fraction,
    read_device_log,
    segment_strides,
)

DEPLOY_SRC = Path(__file__).resolve().parents[2] / "deploy" / "src"
sys.path.insert(0, str(DEPLOY_SRC))


def test_eta_plus_definition():
    t = np.arange(1000) * 0.01
    w = 2 * np.pi
    tau = np.stack([np.sin(w * t), np.sin(w * t)], 1)
    assert positive_work_fraction(tau, tau, 0.01) == pytest.approx(1.0)
    assert positive_work_fraction(tau, -tau, 0.01) == pytest.approx(0.0)
    # power sin(wt) sin(wt + phi): positive fraction (pi - phi) / pi for phi in [0, pi]... summed W_t over legs
    phi = np.pi / 3
    om = np.stack([np.sin(w * t + phi)] * 2, 1)
    p = np.sin(w * t) * np.sin(w * t + phi)
    assert positive_work_fraction(tau, om, 0.01) == pytest.approx(p.clip(0).sum() / np.abs(p).sum())
    # legs summed per step *before* the max: opposite legs cancel
    assert np.isnan(positive_work_fraction(np.stack([np.sin(w * t), -np.sin(w * t)], 1), tau, 0.01))


def _synthetic_session(f=1.0, seconds=10.0, A=10.0, B=2.0, phi=0.5):
    t = np.arange(int(seconds * 100)) * 0.01
    w = 2 * np.pi * f
    angle = 0.4 * np.sin(w * t)
    vel = 0.4 * w * np.cos(w * t)
    df = pd.DataFrame(
        {
            "t": t,
            "hip_angle_l": angle,
            "hip_angle_r": np.roll(angle, 50),
            "hip_vel_l": vel,
            "hip_vel_r": np.roll(vel, 50),
            "tau_cmd_l": A * np.cos(w * t - phi),
            "tau_cmd_r": np.roll(A * np.cos(w * t - phi), 50),
        }
    )
    return Session(Path("synthetic.parquet"), df, {"speed_mps": "1.25", "condition": "assist", "rate_hz": "100"})


def test_strides_work_and_peaks_known_answer():
    s = _synthetic_session()
    strides = segment_strides(s.data["hip_angle_l"].to_numpy(), 100.0)
    assert len(strides) == 9 and all(e - b == 100 for b, e in strides)
    m = analyse_session(s)
    # net work per stride: integral of A cos(wt - phi) * 0.4 w cos(wt) over one period = A * 0.4 w * cos(phi) / 2 * T
    expected = 10.0 * 0.4 * 2 * np.pi * np.cos(0.5) / 2 * 1.0
    assert m.net_work_j["l"] == pytest.approx(expected, rel=1e-2)
    assert m.flexion_peak_nm["l"] == pytest.approx(10.0, rel=1e-3) and m.extension_peak_nm["l"] == pytest.approx(
        -10.0, rel=1e-3
    )
    assert m.stride_s["l"] == pytest.approx(1.0) and m.hip_rom_deg["l"] == pytest.approx(np.degrees(0.8), rel=1e-2)
    assert m.cycles["r"]["torque"].shape == (m.strides["r"], 101)


def test_standing_has_no_strides():
    s = _synthetic_session()
    s.data["hip_angle_l"] = 0.1 + 0.001 * np.sin(np.arange(len(s.data)))
    assert segment_strides(s.data["hip_angle_l"].to_numpy(), 100.0) == []


def test_bad_logs(tmp_path):
    with pytest.raises(InputError, match="not found"):
        read_device_log(tmp_path / "nope.parquet")
    pd.DataFrame({"t": [0.0]}).to_csv(tmp_path / "x.csv", index=False)
    with pytest.raises(InputError, match="missing columns"):
        read_device_log(tmp_path / "x.csv")
    with pytest.raises(InputError, match="no session logs"):
        analyse_logs([], tmp_path)


def test_columns_match_the_device_log_schema():
    from uniexo_pi.log import COLUMNS

    assert set(REQUIRED_COLUMNS) <= set(COLUMNS)


def test_analysis_of_hil_replay_logs(tmp_path):
    """Treadmill-like sessions from the HIL replay: three speeds with assistance, one without."""
    import torch

    from uniexo.export.bundle import export_bundle
    from uniexo.policies.exo_controller import ExoController, save_checkpoint

    torch.manual_seed(0)
    save_checkpoint(tmp_path / "exo.pt", ExoController())
    export_bundle(tmp_path / "exo.pt", tmp_path / "bundle")
    from uniexo.export.hil import replay

    logs = []
    for i, (speed, f, assist) in enumerate(
        ((0.76, 0.8, True), (1.25, 0.95, True), (2.25, 1.4, True), (1.25, 0.95, False))
    ):
        t = np.arange(1000) * 0.01
        w = 2 * np.pi * f
        angle = np.stack([0.2 + 0.4 * np.sin(w * t), 0.2 + 0.4 * np.sin(w * t + np.pi)], 1)
        vel = np.stack([0.4 * w * np.cos(w * t), 0.4 * w * np.cos(w * t + np.pi)], 1)
        path = tmp_path / f"session{i}.{'csv' if i == 3 else 'parquet'}"
        res = replay(
            tmp_path / "bundle",
            angle,
            vel,
            path,
            tag=f"devlog{i}",
            device={"loop": {"assist": assist}, "motors": {"reply_timeout_s": 0.05}},
            metadata={"speed_mps": str(speed), "condition": "assist" if assist else "zero"},
        )
        assert res.stats.fault is None
        logs.append(path)
    metrics = analyse_logs(logs, tmp_path / "reports")
    for name in ("metrics.json", "torque_power_by_speed.png", "phase_portraits.png", "work_loops.png"):
        assert (tmp_path / "reports" / name).stat().st_size > 1000
    g = metrics["groups"]
    assert set(g) == {"0.76_assist", "1.25_assist", "2.25_assist", "1.25_zero"}
    run = g["2.25_assist"][0]
    assert run["stride_s"]["l"] == pytest.approx(1 / 1.4, abs=0.02)
    assert run["strides"]["l"] >= 10 and 0.0 <= run["eta_plus"] <= 1.0
    assert np.isfinite(run["net_work_j"]["r"]) and run["flexion_peak_nm"]["l"] <= 15.0 + 1e-6
    zero = g["1.25_zero"][0]
    assert np.isnan(zero["eta_plus"]) and zero["flexion_peak_nm"]["l"] == 0.0
    assert zero["hip_rom_deg"]["l"] == pytest.approx(np.degrees(0.8), rel=0.1)
