import json

import numpy as np
import pytest
from pi_testkit import mlp_numpy, write_bundle

from uniexo_pi.bundle import load_bundle, verify_bundle
from uniexo_pi.errors import BundleIntegrityError, DeployError
from uniexo_pi.policy import OnnxPolicy, WindowBuffer, selftest


def test_verify_and_load(bundle_dir):
    manifest = verify_bundle(bundle_dir)
    b = load_bundle(bundle_dir)
    assert b.sha256 == manifest["bundle_sha256"] and len(b.sha256) == 64
    assert b.sidecar.window_samples == 30 and b.sidecar.tau_max == 15.0
    assert selftest(b) < 1e-5


@pytest.mark.parametrize("victim", ["policy.onnx", "sidecar.json", "parity_moments.npy"])
def test_tampered_file_is_refused(bundle_dir, victim):
    p = bundle_dir / victim
    data = bytearray(p.read_bytes())
    data[len(data) // 2] ^= 0x01
    p.write_bytes(bytes(data))
    with pytest.raises(BundleIntegrityError, match=victim):
        load_bundle(bundle_dir)


def test_missing_file_and_forged_hash(bundle_dir):
    m = json.loads((bundle_dir / "manifest.json").read_text())
    m["bundle_sha256"] = "0" * 64
    (bundle_dir / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(BundleIntegrityError, match="bundle_sha256"):
        verify_bundle(bundle_dir)
    (bundle_dir / "policy.onnx").unlink()
    with pytest.raises(BundleIntegrityError, match="missing"):
        verify_bundle(bundle_dir)
    with pytest.raises(BundleIntegrityError, match="manifest not found"):
        verify_bundle(bundle_dir / "nowhere")


def test_bad_sidecar_names_the_field(tmp_path, weights):
    with pytest.raises(DeployError, match=r"normalization\.std"):
        load_bundle(write_bundle(tmp_path / "b1", weights, std=np.zeros(122)))
    with pytest.raises(DeployError, match=r"filter\.sos"):
        load_bundle(write_bundle(tmp_path / "b2", weights, sos=[[1.0, 0, 0, 2.0, 0, 0]]))


def test_selftest_catches_a_graph_that_computes_differently(tmp_path, weights):
    d = write_bundle(tmp_path / "b", weights)
    np.save(d / "parity_moments.npy", np.load(d / "parity_moments.npy") + 1e-3)
    # re-sign so only the numbers are wrong, not the hashes
    from pi_testkit import write_bundle as _  # noqa: F401

    from uniexo_pi.bundle import bundle_hash, sha256_file, sums_text

    m = json.loads((d / "manifest.json").read_text())
    m["files"]["parity_moments.npy"] = sha256_file(d / "parity_moments.npy")
    m["bundle_sha256"] = bundle_hash(m["files"])
    (d / "manifest.json").write_text(json.dumps(m))
    (d / "SHA256SUMS").write_text(sums_text(m["files"]))
    with pytest.raises(BundleIntegrityError, match="parity"):
        selftest(load_bundle(d))


def test_onnx_policy_matches_numpy_mlp_with_normalisation(tmp_path, weights):
    rng = np.random.default_rng(3)
    mean, std = rng.normal(0, 1, 122), rng.uniform(0.5, 2.0, 122)
    b = load_bundle(write_bundle(tmp_path / "b", weights, mean=mean, std=std))
    x = rng.normal(0, 1, (2, 122))
    np.testing.assert_allclose(OnnxPolicy(b).moments(x), mlp_numpy(weights, (x - mean) / std), atol=2e-5)


def test_window_buffer_layout():
    n = 30
    buf = WindowBuffer(n)
    T = 45
    angle = np.stack([np.arange(T) * 0.01, -np.arange(T) * 0.02], axis=1)
    vel = np.stack([np.sin(np.arange(T)), np.cos(np.arange(T))], axis=1)
    for k in range(T):
        buf.push(angle[k], vel[k])
        assert buf.full == (k >= n - 1)
    x = buf.windows()
    sl = slice(T - n, T)
    np.testing.assert_allclose(x[0, :30], angle[sl, 0])
    np.testing.assert_allclose(x[0, 30:60], vel[sl, 0])
    np.testing.assert_allclose(x[0, 60:90], angle[sl, 1])
    np.testing.assert_allclose(x[0, 90:120], vel[sl, 1])
    np.testing.assert_allclose(x[0, 120:], [np.abs(vel[sl, 0]).mean(), np.abs(vel[sl, 1]).mean()])
    np.testing.assert_allclose(x[1, :30], angle[sl, 1])
    np.testing.assert_allclose(x[1, 120:], x[0, 121:119:-1])
