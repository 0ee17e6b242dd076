"""Stage commands run the project's python, with or without an activated venv (issue 11)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

from tests.conftest import REPO
from uniexo.pipeline.dvcfile import stages

PLAIN_SHELL = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/tmp")}  # no venv, no PYTHONPATH
PROBE = "import sys, uniexo; print(sys.executable); print(uniexo.__file__)"


def test_every_stage_command_goes_through_the_wrapper():
    for name, stage in stages(REPO).items():
        assert stage["cmd"].startswith("sh stages/python.sh stages/"), (
            f"{name}: {stage['cmd']!r} depends on the shell's python"
        )


def test_wrapper_finds_uniexo_from_a_plain_shell():
    r = subprocess.run(
        ["sh", "stages/python.sh", "-c", PROBE], cwd=REPO, env=PLAIN_SHELL, capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[1].startswith(str(REPO / "src")), r.stdout


def test_wrapper_prefers_the_checkouts_venv_and_its_src(tmp_path):
    """A scratch checkout runs its own src/ (what DVC hashed), with its own .venv's interpreter."""
    (tmp_path / "stages").mkdir()
    shutil.copy2(REPO / "stages" / "python.sh", tmp_path / "stages" / "python.sh")
    (tmp_path / "src" / "uniexo").mkdir(parents=True)
    (tmp_path / "src" / "uniexo" / "__init__.py").write_text("")
    shim = tmp_path / ".venv" / "bin" / "python"
    shim.parent.mkdir(parents=True)
    shim.write_text(f'#!/bin/sh\necho venv-shim >&2\nexec {sys.executable} "$@"\n')
    shim.chmod(0o755)
    r = subprocess.run(
        ["sh", "stages/python.sh", "-c", PROBE],
        cwd=tmp_path,
        env=PLAIN_SHELL,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "venv-shim" in r.stderr
    assert r.stdout.splitlines()[1] == str(tmp_path / "src" / "uniexo" / "__init__.py")
    other = dict(PLAIN_SHELL, UNIEXO_PYTHON=sys.executable)
    r = subprocess.run(
        ["sh", "stages/python.sh", "-c", PROBE], cwd=tmp_path, env=other, capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0 and "venv-shim" not in r.stderr
