import numpy as np
import pytest
import torch
from scipy.signal import sosfreqz

from uniexo.errors import InputError
from uniexo.policies.exo_controller import (
    ExoController,
    ExoControllerConfig,
    build_windows,
    butter_lowpass_sos,
    commanded_torque,
    load_checkpoint,
    predict_moment,
    save_checkpoint,
)


def _gait(T=200, f=1.0, phase=np.pi):
    t = np.arange(T) / 100.0
    w = 2 * np.pi * f
    angle = np.stack([0.4 * np.sin(w * t), 0.4 * np.sin(w * t + phase)], axis=1)
    vel = np.stack([0.4 * w * np.cos(w * t), 0.4 * w * np.cos(w * t + phase)], axis=1)
    return angle, vel


def test_paper_shape_122_inputs_256_128_silu():
    cfg = ExoControllerConfig()
    assert cfg.window_samples == 30 and cfg.input_dim == 122
    model = ExoController(cfg)
    linears = [m for m in model.mlp if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(122, 256), (256, 128), (128, 1)]
    assert sum(isinstance(m, torch.nn.SiLU) for m in model.mlp) == 2


def test_window_layout_this_leg_first():
    angle, vel = _gait(40)
    w = build_windows(angle, vel)
    assert w.shape == (40 - 29, 2, 122)
    k = 5  # window k ends at sample k + 29
    sl = slice(k, k + 30)
    np.testing.assert_allclose(w[k, 0, 0:30], angle[sl, 0])
    np.testing.assert_allclose(w[k, 0, 30:60], vel[sl, 0])
    np.testing.assert_allclose(w[k, 0, 60:90], angle[sl, 1])
    np.testing.assert_allclose(w[k, 0, 90:120], vel[sl, 1])
    np.testing.assert_allclose(w[k, 0, 120], np.abs(vel[sl, 0]).mean())
    np.testing.assert_allclose(w[k, 0, 121], np.abs(vel[sl, 1]).mean())
    # the right leg's row is the same layout with the legs swapped
    np.testing.assert_allclose(w[k, 1, 0:30], angle[sl, 1])
    np.testing.assert_allclose(w[k, 1, 120], w[k, 0, 121])


def test_shared_weights_give_mirror_symmetric_moments():
    torch.manual_seed(0)
    model = ExoController()
    angle, vel = _gait(130, phase=np.pi)
    w = build_windows(angle, vel)
    m = predict_moment(model, w)  # (K, 2)
    # a half-period (50 samples at 1 Hz) shift maps the left leg's kinematics onto the right's
    np.testing.assert_allclose(m[50:, 1], m[:-50, 0], atol=1e-5)
    # swapping the legs of the input swaps the outputs exactly
    ws = build_windows(angle[:, ::-1], vel[:, ::-1])
    np.testing.assert_allclose(predict_moment(model, ws)[:, ::-1], m, atol=1e-6)


def test_normalizer_and_checkpoint_roundtrip(tmp_path):
    torch.manual_seed(1)
    model = ExoController(ExoControllerConfig(tau_max=12.0))
    angle, vel = _gait(100)
    w = build_windows(angle, vel).reshape(-1, 122)
    model.set_normalizer(w)
    assert torch.all(model.obs_std >= 1e-3)
    save_checkpoint(tmp_path / "c.pt", model, meta={"stage": "test", "mlflow_run_id": "abc"})
    ck = load_checkpoint(tmp_path / "c.pt")
    assert ck.config.tau_max == 12.0 and ck.config.hidden_dims == (256, 128)
    assert ck.meta["mlflow_run_id"] == "abc"
    np.testing.assert_array_equal(predict_moment(ck.model, w), predict_moment(model, w))


def test_bad_checkpoints_name_the_problem(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_checkpoint(tmp_path / "missing.pt")
    torch.save({"state_dict": {}}, tmp_path / "nocfg.pt")
    with pytest.raises(InputError, match=r"\[config\]"):
        load_checkpoint(tmp_path / "nocfg.pt")
    torch.save({"state_dict": {}, "config": {"window_s": 0.3, "bogus": 1}}, tmp_path / "bad.pt")
    with pytest.raises(InputError, match="bogus"):
        load_checkpoint(tmp_path / "bad.pt")
    small = ExoController(ExoControllerConfig(hidden_dims=(8,)))
    torch.save({"state_dict": small.state_dict(), "config": {"hidden_dims": [16]}}, tmp_path / "mis.pt")
    with pytest.raises(InputError, match="state_dict"):
        load_checkpoint(tmp_path / "mis.pt")


def test_butterworth_6hz_and_command_mapping():
    sos = butter_lowpass_sos()
    w, h = sosfreqz(sos, worN=[6.0, 1.0, 30.0], fs=100.0)
    gain = np.abs(h)
    assert gain[0] == pytest.approx(1 / np.sqrt(2), rel=1e-6)  # -3 dB at the cutoff
    assert gain[1] > 0.99 and gain[2] < 0.1
    m = np.full((400, 2), 3.0)
    m[:, 1] = -0.5
    tau = commanded_torque(m)
    assert tau[0, 0] < 1.0  # causal: starts from zero state
    np.testing.assert_allclose(tau[-1], [15.0, -7.5], atol=1e-6)  # clip to +-1, DC gain 1


def test_bad_inputs():
    with pytest.raises(InputError):
        build_windows(np.zeros((10, 2)), np.zeros((10, 2)))
    with pytest.raises(InputError):
        build_windows(np.zeros((40, 3)), np.zeros((40, 3)))
    with pytest.raises(InputError, match="lowpass_hz"):
        ExoControllerConfig(lowpass_hz=60.0).validate()


@pytest.mark.parametrize(
    ("config", "key"),
    [
        ({"hidden_dims": ["wide"]}, "config.hidden_dims[0]"),  # was a bare ValueError from int("wide")
        ({"tau_max": -1.0}, "config.tau_max"),
        ({"tau_max": 1e6}, "config.tau_max"),  # was accepted: the export then wrote it into the bundle
        ({"lowpass_hz": 80.0}, "config.lowpass_hz"),
    ],
)
def test_bad_checkpoint_config_names_the_dotted_key(tmp_path, config, key):
    torch.save({"state_dict": {}, "config": config}, tmp_path / "c.pt")
    with pytest.raises(InputError) as err:
        load_checkpoint(tmp_path / "c.pt")
    assert err.value.field == key and err.value.where == str(tmp_path / "c.pt")


def test_the_torque_ceiling_is_the_pis():
    from uniexo.policies.exo_controller import TAU_MAX_CEILING_NM
    from uniexo_pi.bundle import MAX_TAU_NM

    assert TAU_MAX_CEILING_NM == MAX_TAU_NM
    with pytest.raises(InputError, match="tau_max"):
        ExoControllerConfig(tau_max=float("nan")).validate()
