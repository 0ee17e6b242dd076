"""Flashing against a local fake Pi: a directory as its home and a stub `ssh` on PATH."""

import json
import os
import stat
from pathlib import Path

import pytest

from uniexo.errors import InputError
from uniexo.export.bundle import export_bundle
from uniexo.export.flash import FlashTarget, flash

STUB_SSH = """#!/bin/bash
# stub ssh: drop options, log the call, run the remote command here with HOME at the fake Pi
while [[ $# -gt 0 ]]; do
  case "$1" in -p|-i|-o|-l) shift 2;; -*) shift;; *) break;; esac
done
host="$1"; shift
echo "$host :: $*" >> "$FAKE_PI/.ssh_calls"
cd "$FAKE_PI" && HOME="$FAKE_PI" PATH="$FAKE_PI_BIN:$PATH" exec bash -c "$*"
"""
STUB_SUDO = '#!/bin/bash\necho "sudo $*" >> "$FAKE_PI/.ssh_calls"\nexec "$@"\n'
STUB_SYSTEMCTL = '#!/bin/bash\necho "systemctl $*" >> "$FAKE_PI/.ssh_calls"\n'


def _script(path: Path, text: str) -> None:
    path.write_text(text)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)


@pytest.fixture
def fake_pi(tmp_path, monkeypatch):
    home, local_bin, pi_bin = tmp_path / "pi_home", tmp_path / "bin", tmp_path / "pi_bin"
    for d in (home, local_bin, pi_bin, home / "etc" / "systemd" / "system"):
        d.mkdir(parents=True)
    _script(local_bin / "ssh", STUB_SSH)
    _script(pi_bin / "sudo", STUB_SUDO)
    _script(pi_bin / "systemctl", STUB_SYSTEMCTL)
    monkeypatch.setenv("PATH", f"{local_bin}:{os.environ['PATH']}")
    monkeypatch.setenv("FAKE_PI", str(home))
    monkeypatch.setenv("FAKE_PI_BIN", str(pi_bin))
    return home


@pytest.fixture
def device_yaml(tmp_path):
    p = tmp_path / "device.yaml"
    p.write_text(HARDWARE_YAML)
    return p


HARDWARE_YAML = (
    "imu:\n  backend: ble\n  characteristic: uuid\n  pelvis: {address: 'AA:01'}\n"
    "  thigh_l: {address: 'AA:02', sensor_id: 2}\n  thigh_r: {address: 'AA:03', sensor_id: 3}\n"
)


def _target(home):
    # offline venv install on the fake Pi: no index, no deps (the real Pi installs them from PyPI)
    return FlashTarget(
        host="exo-pi",
        user="pi",
        key="/keys/id_ed25519",
        unit_dir=str(home / "etc/systemd/system"),
        pip_args=["--no-index", "--no-deps"],
    )


@pytest.mark.slow
def test_flash_installs_verifies_then_starts(checkpoint, tmp_path, fake_pi, device_yaml):
    m = export_bundle(checkpoint, tmp_path / "bundle")
    res = flash(tmp_path / "bundle", _target(fake_pi), device_config=device_yaml, echo=lambda s: None)
    root = fake_pi / "uniexo"
    bdir = root / "bundles" / m["bundle_sha256"]
    assert json.loads((bdir / "manifest.json").read_text())["bundle_sha256"] == m["bundle_sha256"]
    assert (root / "current").resolve() == bdir.resolve() and (root / "device.yaml").is_file()
    assert (root / "venv" / "bin" / "uniexo-pi").is_file()
    unit = (fake_pi / "etc/systemd/system/uniexo-exo.service").read_text()
    assert f"ExecStartPre={root}/venv/bin/uniexo-pi verify {root}/current" in unit and "LimitRTPRIO=95" in unit
    calls = (fake_pi / ".ssh_calls").read_text().splitlines()
    verify_at = next(i for i, c in enumerate(calls) if "uniexo-pi' verify" in c or "uniexo-pi verify" in c)
    restart_at = next(i for i, c in enumerate(calls) if c.startswith("systemctl restart"))
    assert verify_at < restart_at
    assert all(c.split(" :: ")[0] == "pi@exo-pi" for c in calls if " :: " in c)
    assert res["bundle_sha256"] == m["bundle_sha256"]


@pytest.mark.slow
def test_tampered_bundle_on_the_pi_never_starts(checkpoint, tmp_path, fake_pi, device_yaml, monkeypatch):
    import uniexo.export.flash as mod

    export_bundle(checkpoint, tmp_path / "bundle")
    real_copy = mod._copy_dir

    def copy_then_corrupt(run, target, src, remote):  # bytes flipped in transit
        real_copy(run, target, src, remote)
        p = Path(remote) / "policy.onnx"
        data = bytearray(p.read_bytes())
        data[100] ^= 0xFF
        p.write_bytes(bytes(data))

    monkeypatch.setattr(mod, "_copy_dir", copy_then_corrupt)
    with pytest.raises(RuntimeError, match="sha256"):
        flash(tmp_path / "bundle", _target(fake_pi), device_config=device_yaml, echo=lambda s: None)
    calls = (fake_pi / ".ssh_calls").read_text()
    assert "systemctl" not in calls and not (fake_pi / "uniexo" / "current").exists()


def test_dry_run_prints_every_command_and_touches_nothing(checkpoint, tmp_path, fake_pi, device_yaml):
    export_bundle(checkpoint, tmp_path / "bundle")
    lines = []
    res = flash(tmp_path / "bundle", _target(fake_pi), device_config=device_yaml, dry_run=True, echo=lines.append)
    assert all(line.startswith("[dry-run] ") for line in lines) and len(lines) == len(res["commands"]) >= 9
    text = "\n".join(lines)
    for needle in ("pip wheel", "-i /keys/id_ed25519", "venv", "uniexo-pi verify", "systemctl restart uniexo-exo"):
        assert needle in text
    assert not (fake_pi / ".ssh_calls").exists() and not (fake_pi / "uniexo").exists()


def test_local_bundle_is_verified_before_anything_is_sent(checkpoint, tmp_path, fake_pi):
    export_bundle(checkpoint, tmp_path / "bundle")
    (tmp_path / "bundle" / "sidecar.json").write_text("{}")
    with pytest.raises(InputError, match="sidecar.json"):
        flash(tmp_path / "bundle", _target(fake_pi), echo=lambda s: None)
    assert not (fake_pi / ".ssh_calls").exists()
    with pytest.raises(InputError, match="UNIEXO_PI_HOST"):
        os.environ.pop("UNIEXO_PI_HOST", None)
        FlashTarget.from_env()


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"host": "-oProxyCommand=touch /tmp/pwned"}, "host"),  # ssh would read it as an option
        ({"host": "exo-pi;reboot"}, "host"),
        ({"host": ""}, "host"),
        ({"user": "-lroot"}, "user"),
        ({"user": "pi@other-host"}, "user"),
        ({"user": "pi user"}, "user"),
        ({"port": 0}, "port"),
        ({"key": "-oProxyCommand=x"}, "key"),
        ({"service": "--now"}, "service"),
    ],
)
def test_flash_target_refuses_values_ssh_would_read_as_options(kw, field):
    with pytest.raises(InputError) as err:
        FlashTarget(**{"host": "exo-pi", "user": "pi", **kw})
    assert err.value.field == field


def test_flash_target_from_env_is_validated_too(monkeypatch):
    monkeypatch.setenv("UNIEXO_PI_HOST", "-oProxyCommand=x")
    with pytest.raises(InputError, match="host name"):
        FlashTarget.from_env()
    monkeypatch.setenv("UNIEXO_PI_HOST", "exo-pi.local")
    monkeypatch.setenv("UNIEXO_PI_USER", "-x")
    with pytest.raises(InputError, match="user name"):
        FlashTarget.from_env()
    for host in ("exo-pi.local", "192.168.1.20", "fe80::1", "[fe80::1%eth0]", "pi5"):
        assert FlashTarget(host=host, user="pi").host == host


@pytest.mark.parametrize("rsync", [False, True])
def test_every_ssh_and_rsync_command_ends_options_before_the_destination(
    checkpoint, tmp_path, fake_pi, device_yaml, monkeypatch, rsync
):
    import uniexo.export.flash as mod

    real_which = mod.shutil.which
    monkeypatch.setattr(
        mod.shutil,
        "which",
        lambda name: "/usr/bin/rsync" if name == "rsync" and rsync else (None if name == "rsync" else real_which(name)),
    )
    export_bundle(checkpoint, tmp_path / "bundle")
    lines = []
    flash(tmp_path / "bundle", _target(fake_pi), device_config=device_yaml, dry_run=True, echo=lines.append)
    ssh_lines = [x for x in lines if " ssh -p " in f" {x}" and not x.startswith("[dry-run] rsync")]
    assert len(ssh_lines) >= 7
    for x in ssh_lines:
        assert " -- pi@exo-pi" in x, x
    rsync_lines = [x for x in lines if x.startswith("[dry-run] rsync")]
    assert len(rsync_lines) == (4 if rsync else 0)
    for x in rsync_lines:
        assert " -- " in x and x.split(" -- ", 1)[1].split()[-1].startswith("pi@exo-pi:"), x


def test_dry_run_of_a_registry_version_that_does_not_exist_fails(checkpoint, tmp_path, fake_pi, monkeypatch):
    from uniexo.export.registry import register_bundle

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    monkeypatch.setenv("MLFLOW_REGISTRY_URI", uri)
    monkeypatch.chdir(tmp_path)
    m = export_bundle(checkpoint, tmp_path / "bundle")
    register_bundle(tmp_path / "bundle")
    lines = []
    with pytest.raises(InputError, match="no such registry version"):
        flash("models:/uniexo-exo-controller/7", _target(fake_pi), dry_run=True, echo=lines.append)
    assert lines == []  # refused before any command was planned
    res = flash("models:/uniexo-exo-controller/1", _target(fake_pi), dry_run=True, echo=lines.append)
    assert res["bundle_sha256"] == m["bundle_sha256"] and not (fake_pi / ".ssh_calls").exists()


@pytest.mark.parametrize(
    "extra, field",
    [
        ("motors: {interface: virtual}\n", "motors.interface"),  # no motors on it: the Pi refuses it at start
        ("motors: {iq_limit_a: 8.0, iq_limit_a: 80.0}\n", "iq_limit_a"),
        ("safety: {tau_max_nm: 10.0}\n", "output.tau_max"),  # the bundle's 15 N*m above this device's limit
        ("loop: {rate_hz: 50}\n", "window.rate_hz"),
    ],
)
def test_a_device_config_the_pi_would_refuse_is_refused_before_planning(checkpoint, tmp_path, fake_pi, extra, field):
    """Was: planned and flashed; the Pi refused it only after its unit had been replaced."""
    export_bundle(checkpoint, tmp_path / "bundle")
    cfg = tmp_path / "device.yaml"
    cfg.write_text(HARDWARE_YAML + extra)
    lines = []
    for dry_run in (True, False):
        with pytest.raises(InputError, match="device config rejected") as err:
            flash(tmp_path / "bundle", _target(fake_pi), device_config=cfg, dry_run=dry_run, echo=lines.append)
        assert err.value.field == field and "\n" not in str(err.value)
    assert lines == [] and not (fake_pi / ".ssh_calls").exists()
