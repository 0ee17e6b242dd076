"""Flash a bundle and the runtime onto the Pi over SSH.

Steps, each a command printed by `--dry-run`: resolve the bundle (a path or `models:/NAME/VERSION`)
and verify it locally; build a wheel of `deploy/`; copy wheel, bundle, systemd unit (and the device
config when given) with rsync over ssh (or a tar stream over ssh where rsync is absent); install
the wheel into a venv on the Pi; verify the bundle's sha256 *on the Pi* with the installed runtime;
point `current` at it; install and restart the systemd unit. Host, user and key come from the
arguments or the environment (UNIEXO_PI_HOST, UNIEXO_PI_USER, UNIEXO_PI_KEY), never from the repo.
They reach ssh and rsync as arguments, so they are checked first (a host such as
`-oProxyCommand=...` would be an option, not a host) and every command ends ssh's options with
`--` before the destination. A dry run of a registry URI still asks the registry that the
version exists (nothing is downloaded).
"""

from __future__ import annotations

import json
import logging
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from uniexo.errors import InputError
from uniexo.export.registry import registry_version, resolve_bundle
from uniexo_pi.bundle import load_bundle, verify_bundle
from uniexo_pi.cli import check_hardware_config
from uniexo_pi.config import load_config
from uniexo_pi.errors import DeployError

log = logging.getLogger(__name__)

REPO = Path(__file__).resolve().parents[3]
DEPLOY_DIR = REPO / "deploy"
UNIT_TEMPLATE = DEPLOY_DIR / "systemd" / "uniexo-exo.service.in"

# a DNS name or IPv4 address, or an IPv6 address (optionally in brackets); never a leading '-'
_HOST = re.compile(r"^(?:[A-Za-z0-9](?:[A-Za-z0-9.-]{0,252})|\[?[0-9A-Fa-f:.]+(?:%[A-Za-z0-9]+)?\]?)$")
_USER = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]{0,31}$")  # POSIX portable user names
_SERVICE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.@-]{0,200}$")


@dataclass
class FlashTarget:
    host: str
    user: str | None = None
    key: str | None = None
    port: int = 22
    remote_dir: str = "uniexo"  # relative to the remote user's home unless absolute
    service: str = "uniexo-exo"
    unit_dir: str = "/etc/systemd/system"
    python: str = "python3"
    pip_args: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        checks = [
            ("host", self.host, _HOST, "a host name or IP address"),
            ("user", self.user, _USER, "a user name (letters, digits, _ . -; not starting with - or a digit)"),
            ("service", self.service, _SERVICE, "a systemd unit name"),
        ]
        for name, value, pattern, expected in checks:
            if value is not None and not pattern.match(str(value)):
                raise InputError("deploy", f"{value!r} is not {expected}", field=name)
        if not isinstance(self.port, int) or not 1 <= self.port <= 65535:
            raise InputError("deploy", f"{self.port!r} is not a TCP port (1..65535)", field="port")
        if self.key is not None and (not self.key or self.key.startswith("-")):
            raise InputError("deploy", f"{self.key!r} is not a key file path", field="key")

    @classmethod
    def from_env(cls, host: str | None = None, user: str | None = None, key: str | None = None, **kw) -> "FlashTarget":
        host = host or os.environ.get("UNIEXO_PI_HOST")
        if not host:
            raise InputError("deploy", "no host: pass --host or set UNIEXO_PI_HOST", field="host")
        return cls(
            host=host, user=user or os.environ.get("UNIEXO_PI_USER"), key=key or os.environ.get("UNIEXO_PI_KEY"), **kw
        )

    @property
    def dest(self) -> str:
        return f"{self.user}@{self.host}" if self.user else self.host

    def ssh_base(self) -> list[str]:
        """ssh and its options; callers append `--`, the destination and the remote command."""
        cmd = ["ssh", "-p", str(self.port), "-o", "BatchMode=yes"]
        if self.key:
            cmd += ["-i", self.key]
        return cmd

    def ssh(self) -> list[str]:
        """ssh up to the destination, options ended by `--`: append the remote command."""
        return self.ssh_base() + ["--", self.dest]


class Runner:
    """Runs or (dry-run) only prints commands; every command is recorded in `commands`."""

    def __init__(self, dry_run: bool = False, echo=print):
        self.dry_run, self.echo = dry_run, echo
        self.commands: list[str] = []

    def __call__(self, argv: list[str], *, stdin_from: list[str] | None = None, capture: bool = False) -> str:
        text = (shlex.join(stdin_from) + " | " if stdin_from else "") + shlex.join(argv)
        self.commands.append(text)
        self.echo(("[dry-run] " if self.dry_run else "+ ") + text)
        if self.dry_run:
            return ""
        if stdin_from:
            producer = subprocess.Popen(stdin_from, stdout=subprocess.PIPE)
            res = subprocess.run(argv, stdin=producer.stdout, capture_output=True, text=True)
            producer.stdout.close()
            producer.wait()
        else:
            res = subprocess.run(argv, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"command failed ({res.returncode}): {text}\n{res.stdout}{res.stderr}")
        return res.stdout


def build_wheel(out_dir: Path, run: Runner) -> Path:
    run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--quiet",
            "-w",
            str(out_dir),
            str(DEPLOY_DIR),
        ]
    )
    if run.dry_run:
        return out_dir / "uniexo_pi-0.1.0-py3-none-any.whl"
    wheels = sorted(out_dir.glob("uniexo_pi-*.whl"))
    if len(wheels) != 1:
        raise RuntimeError(f"expected one uniexo_pi wheel in {out_dir}, found {wheels}")
    return wheels[0]


def render_unit(root: str, user: str, bundle_sha256: str) -> str:
    return UNIT_TEMPLATE.read_text().format(root=root, user=user, bundle_sha256_short=bundle_sha256[:12])


def flash(
    bundle_ref: str | Path,
    target: FlashTarget,
    *,
    device_config: str | Path | None = None,
    dry_run: bool = False,
    echo=print,
) -> dict[str, object]:
    run = Runner(dry_run, echo)
    work = Path(tempfile.mkdtemp(prefix="uniexo-flash-"))
    try:
        bundle = (
            resolve_bundle(bundle_ref, work / "registry")
            if not (dry_run and str(bundle_ref).startswith("models:/"))
            else None
        )
        if bundle is not None:
            manifest = _verify_local(bundle)
            bhash = manifest["bundle_sha256"]
        else:  # dry run of a registry URI: the version must exist; nothing downloaded
            mv = registry_version(str(bundle_ref))
            bundle, bhash = Path(f"<download of {bundle_ref}>"), mv.tags.get("bundle_sha256") or "<bundle_sha256>"
            run.echo(f"[dry-run] resolve {bundle_ref} via the MLflow registry (version {mv.version} exists)")
        if device_config is not None:
            check_device_config(device_config, bundle if bundle.is_dir() else None)
        wheel = build_wheel(work, run)
        ssh = target.ssh()
        # the remote home, asked once (a dry run assumes the usual /home/USER)
        home = f"/home/{target.user or 'pi'}" if dry_run else run(ssh + ['printf %s "$HOME"'], capture=True).strip()
        root = target.remote_dir if target.remote_dir.startswith("/") else f"{home}/{target.remote_dir}"
        bdir = f"{root}/bundles/{bhash}"
        unit_local = work / f"{target.service}.service"
        unit_local.write_text(render_unit(root, target.user or "pi", bhash))
        q = shlex.quote
        run(ssh + [f"mkdir -p {q(bdir)} {q(root + '/wheels')}"])
        _copy_dir(run, target, bundle, bdir)
        _copy_files(run, target, [wheel, unit_local] + ([Path(device_config)] if device_config else []), root)
        if device_config and Path(device_config).name != "device.yaml":
            run(ssh + [f"mv {q(root + '/' + Path(device_config).name)} {q(root + '/device.yaml')}"])
        pip = f"{root}/venv/bin/pip"
        extra = " ".join(q(a) for a in target.pip_args)
        run(ssh + [f"test -x {q(root + '/venv/bin/python')} || {q(target.python)} -m venv {q(root + '/venv')}"])
        run(
            ssh
            + [
                f"{q(pip)} install --quiet {extra} {q(root + '/wheels/' + wheel.name)} && "
                f"{q(pip)} install --quiet --no-deps --force-reinstall {extra} {q(root + '/wheels/' + wheel.name)}"
            ]
        )
        # the Pi checks the copied files against the manifest before anything is started
        out = run(ssh + [f"{q(root + '/venv/bin/uniexo-pi')} verify {q(bdir)}"], capture=True)
        if not dry_run and json.loads(out.strip().splitlines()[-1])["bundle_sha256"] != bhash:
            raise RuntimeError(f"the Pi verified a different bundle: {out}")
        run(
            ssh
            + [
                f"test -f {q(root + '/device.yaml')} || "
                f"{{ echo 'no {root}/device.yaml on the Pi: pass --device-config' >&2; exit 2; }}"
            ]
        )
        run(ssh + [f"ln -sfn {q(bdir)} {q(root + '/current')}"])
        unit = f"{target.unit_dir}/{target.service}.service"
        run(
            ssh
            + [
                f"sudo install -m 0644 {q(root + '/' + unit_local.name)} {q(unit)} && sudo systemctl daemon-reload && "
                f"sudo systemctl enable {q(target.service)} && sudo systemctl restart {q(target.service)}"
            ]
        )
        return {
            "host": target.host,
            "bundle_sha256": bhash,
            "remote_bundle": bdir,
            "unit": unit,
            "commands": run.commands,
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)


def check_device_config(path: str | Path, bundle: Path | None = None):
    """The device.yaml to install, read as `uniexo-pi run` reads it on the Pi (real IMUs and motors only; the
    bundle within its torque limit and at its loop rate): refused here, before any command is planned, rather
    than by the Pi after its unit was replaced."""
    try:
        cfg = load_config(path)
        check_hardware_config(cfg, str(path))
        if bundle is not None:
            from uniexo_pi.controller import check_bundle_fits  # lazy: numpy, onnxruntime

            check_bundle_fits(load_bundle(bundle, verify=False), cfg.loop.rate_hz, cfg.safety, str(path))
    except DeployError as exc:
        raise InputError(exc.where, f"device config rejected: {exc.problem}", field=exc.field) from None
    return cfg


def _verify_local(bundle: Path) -> dict:
    """The Pi's own check (`uniexo_pi.bundle.verify_bundle`), before anything leaves this machine."""
    try:
        return verify_bundle(bundle)
    except DeployError as exc:
        raise InputError(bundle, f"{exc}; re-export the bundle") from exc


def _rsync_ssh(target: FlashTarget) -> str:
    return shlex.join(target.ssh_base())


def _copy_dir(run: Runner, target: FlashTarget, src: Path, remote: str) -> None:
    if shutil.which("rsync"):
        run(["rsync", "-az", "--delete", "-e", _rsync_ssh(target), "--", f"{src}/", f"{target.dest}:{remote}/"])
    else:
        run(target.ssh() + [f"tar -C {shlex.quote(remote)} -xf -"], stdin_from=["tar", "-C", str(src), "-cf", "-", "."])


def _copy_files(run: Runner, target: FlashTarget, files: list[Path], remote_dir: str) -> None:
    for f in files:
        dest = f"{remote_dir}/wheels" if f.suffix == ".whl" else remote_dir
        if shutil.which("rsync"):
            run(["rsync", "-az", "-e", _rsync_ssh(target), "--", str(f), f"{target.dest}:{dest}/"])
            continue
        run(
            target.ssh() + [f"tar -C {shlex.quote(dest)} -xf -"],
            stdin_from=["tar", "-C", str(f.parent), "-cf", "-", "--", f.name],
        )
