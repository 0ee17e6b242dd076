import numpy as np
import pytest
import torch

from uniexo.errors import InputError
from uniexo.export.bundle import export_bundle, windows_from_motion
from uniexo.policies.exo_controller import ExoController, butter_lowpass_sos, load_checkpoint, predict_moment


def test_bundle_verifies_on_the_device_side_and_runs_the_same_numbers(checkpoint, tmp_path):
    from uniexo_pi.bundle import load_bundle
    from uniexo_pi.policy import OnnxPolicy, selftest

    manifest = export_bundle(checkpoint, tmp_path / "b")
    assert manifest["parity_max_abs_err"] <= 1e-5
    assert set(manifest["files"]) == {"policy.onnx", "sidecar.json", "parity_windows.npy", "parity_moments.npy"}
    assert len(manifest["git_commit"]) == 40 and manifest["source"]["run_ids"] == ["run-abc"]
    b = load_bundle(tmp_path / "b")  # sha256 of every file checked by uniexo_pi
    assert b.sha256 == manifest["bundle_sha256"]
    assert selftest(b) <= 1e-5
    np.testing.assert_allclose(b.sidecar.filter_sos, butter_lowpass_sos())
    assert b.sidecar.tau_max == 15.0 and b.sidecar.window_samples == 30
    ck = load_checkpoint(checkpoint)
    x = np.random.default_rng(5).normal(0, 1, (64, 122))
    np.testing.assert_allclose(OnnxPolicy(b).moments(x), predict_moment(ck.model, x), atol=1e-5)


def test_export_is_deterministic(checkpoint, tmp_path):
    a = export_bundle(checkpoint, tmp_path / "a")
    b = export_bundle(checkpoint, tmp_path / "b")
    assert a["bundle_sha256"] == b["bundle_sha256"]


def test_parity_failure_fails_the_export(checkpoint, tmp_path, monkeypatch):
    import uniexo.export.bundle as mod

    real = mod.onnx_moments
    monkeypatch.setattr(mod, "onnx_moments", lambda *a, **k: real(*a, **k) + 2e-5)
    with pytest.raises(InputError, match="parity failed"):
        export_bundle(checkpoint, tmp_path / "bad")
    assert not (tmp_path / "bad").exists()  # nothing half-written


def test_parity_windows_from_motion(tmp_path):
    from uniexo.export.hil import synthetic_gait_clips
    from uniexo.motion.schema import write_motion

    write_motion(tmp_path / "m.parquet", synthetic_gait_clips(2.0, 2.0))
    w = windows_from_motion(tmp_path / "m.parquet", max_windows=100)
    assert w.shape == (100, 122) and np.all(np.isfinite(w))


def test_bad_checkpoint(tmp_path):
    torch.save({"state_dict": ExoController().state_dict()}, tmp_path / "x.pt")
    with pytest.raises(InputError, match="config"):
        export_bundle(tmp_path / "x.pt", tmp_path / "out")
