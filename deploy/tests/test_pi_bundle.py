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


# --- the bundle as a whole (issue 34) ------------------------------------------------------------


def _verify_cli(bundle_dir, capsys, *extra):
    from uniexo_pi.cli import main

    code = main(["verify", str(bundle_dir), *extra])
    return code, capsys.readouterr().err.strip()


def test_a_manifest_that_leaves_the_sidecar_out_is_refused(bundle_dir, capsys):
    """Was: only the listed files were checked, so a sidecar with tau_max raised passed `verify --selftest`."""
    from pi_testkit import resign

    def raise_tau(sc):
        sc["output"]["tau_max"] = 25.0

    names = ["policy.onnx", "parity_windows.npy", "parity_moments.npy"]
    resign(bundle_dir, names=names, edit_sidecar=raise_tau)
    with pytest.raises(BundleIntegrityError, match=r"sidecar\.json is not listed"):
        verify_bundle(bundle_dir)
    code, err = _verify_cli(bundle_dir, capsys, "--selftest")
    assert code == 2 and err.count("\n") == 0 and "sidecar.json is not listed" in err


def test_an_unlisted_file_a_link_or_a_folder_in_the_bundle_is_refused(bundle_dir, tmp_path):
    (bundle_dir / "extra.onnx").write_bytes(b"x")
    with pytest.raises(BundleIntegrityError, match=r"extra\.onnx: in the bundle but not in the manifest"):
        verify_bundle(bundle_dir)
    (bundle_dir / "extra.onnx").unlink()
    # a link keeps the hash of what it points at today
    outside = tmp_path / "outside.onnx"
    outside.write_bytes((bundle_dir / "policy.onnx").read_bytes())
    (bundle_dir / "policy.onnx").unlink()
    (bundle_dir / "policy.onnx").symlink_to(outside)
    with pytest.raises(BundleIntegrityError, match=r"policy\.onnx: is a link"):
        verify_bundle(bundle_dir)
    (bundle_dir / "policy.onnx").unlink()
    (bundle_dir / "policy.onnx").mkdir()
    with pytest.raises(BundleIntegrityError, match=r"policy\.onnx: is not a plain file"):
        verify_bundle(bundle_dir)


def test_the_bundle_folder_itself_may_be_a_link(bundle_dir, tmp_path):
    """The Pi's `current` is a link to bundles/<hash>."""
    (tmp_path / "current").symlink_to(bundle_dir)
    assert verify_bundle(tmp_path / "current")["bundle_sha256"] == load_bundle(bundle_dir).sha256


@pytest.mark.parametrize("name", ["../policy.onnx", "/tmp/policy.onnx", "sub/policy.onnx"])
def test_a_sidecar_file_outside_the_bundle_is_refused(bundle_dir, tmp_path, name):
    """Was: `onnx.file: ../x.onnx` loaded a graph nobody hashed."""
    from pi_testkit import resign

    (tmp_path / "policy.onnx").write_bytes((bundle_dir / "policy.onnx").read_bytes())

    def elsewhere(sc):
        sc["onnx"]["file"] = name

    resign(bundle_dir, edit_sidecar=elsewhere)
    with pytest.raises(DeployError, match=r"\[onnx\.file\]: .*not a file the manifest lists"):
        load_bundle(bundle_dir)


def test_a_manifest_file_name_outside_the_bundle_is_refused(bundle_dir):
    m = json.loads((bundle_dir / "manifest.json").read_text())
    m["files"]["../etc/passwd"] = "0" * 64
    (bundle_dir / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(BundleIntegrityError, match=r"\[files\]: file name '\.\./etc/passwd' is not a plain"):
        verify_bundle(bundle_dir)


def _write_external_data_onnx(bundle_dir, location: str) -> None:
    import onnx
    from onnx import TensorProto

    model = onnx.load(bundle_dir / "policy.onnx")
    w = next(t for t in model.graph.initializer if t.name == "W0")
    raw = w.raw_data
    (bundle_dir.parent / "w0.bin").write_bytes(raw)
    w.ClearField("raw_data")
    w.data_location = TensorProto.EXTERNAL
    for key, value in (("location", location), ("offset", "0"), ("length", str(len(raw)))):
        entry = w.external_data.add()
        entry.key, entry.value = key, value
    (bundle_dir / "policy.onnx").write_bytes(model.SerializeToString())


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda d: (d / "policy.onnx").write_bytes(b"not a graph"), "onnx.file"),
        (lambda d: _write_external_data_onnx(d, "../w0.bin"), "onnx.file"),
        (lambda d: np.save(d / "parity_windows.npy", np.array([{"a": 1}], dtype=object)), "parity.windows_file"),
        (lambda d: np.save(d / "parity_windows.npy", np.zeros((4, 7), np.float32)), "parity.windows_file"),
        (lambda d: np.save(d / "parity_moments.npy", np.full(16, np.nan)), "parity.moments_file"),
    ],
    ids=["garbage-onnx", "external-data-outside", "pickled-parity", "parity-shape", "parity-nan"],
)
def test_bad_graph_or_parity_data_is_one_line_naming_file_and_field(bundle_dir, capsys, make, field):
    """Was: a traceback and exit 1, which systemd restarts every 5 s."""
    from pi_testkit import resign

    make(bundle_dir)
    resign(bundle_dir)
    assert verify_bundle(bundle_dir)  # the hashes are right: the contents are what is wrong
    code, err = _verify_cli(bundle_dir, capsys, "--selftest")
    assert code == 2 and "\n" not in err and f"[{field}]" in err, err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda sc: sc["window"].__setitem__("samples", "thirty"), "window.samples"),
        (lambda sc: sc["output"].__setitem__("tau_max", [15.0]), "output.tau_max"),
        (lambda sc: sc["output"].__setitem__("tau_max", 1e6), "output.tau_max"),
        (lambda sc: sc["normalization"].__setitem__("mean", "zeros"), "normalization.mean"),
        (lambda sc: sc.__setitem__("window", [1, 2]), "window"),
        (lambda sc: sc["onnx"].__setitem__("file", 3), "onnx.file"),
        (lambda sc: sc["parity"].__setitem__("tolerance", None), "parity.tolerance"),
    ],
)
def test_a_wrong_type_or_range_in_the_sidecar_names_the_field(bundle_dir, capsys, edit, field):
    from pi_testkit import resign

    resign(bundle_dir, edit_sidecar=edit)
    with pytest.raises(DeployError) as err:
        load_bundle(bundle_dir)
    assert err.value.field == field and "sidecar.json" in err.value.where
    code, line = _verify_cli(bundle_dir, capsys)
    assert code == 2 and f"[{field}]" in line and "\n" not in line


@pytest.mark.parametrize(
    "victim, text, expected",
    [
        ("sidecar.json", "{not json", "sidecar.json: not valid JSON"),
        ("manifest.json", "[1, 2]", "manifest.json: expected a JSON object, got list"),
        ("manifest.json", "{not json", "manifest.json: not valid JSON"),
    ],
)
def test_invalid_json_or_a_list_manifest_is_one_line(bundle_dir, capsys, victim, text, expected):
    from pi_testkit import resign

    (bundle_dir / victim).write_text(text)
    if victim != "manifest.json":
        resign(bundle_dir)
    code, err = _verify_cli(bundle_dir, capsys)
    assert code == 2 and expected in err and "\n" not in err
