"""`uniexo dev deps`: it reports, checks and fixes dvc.yaml's code deps, as a subcommand of the project's CLI."""

from __future__ import annotations

import shutil
import subprocess
import sys

from tests.conftest import REPO


def uniexo(*args):
    return subprocess.run(
        [sys.executable, "-m", "uniexo.cli", *args], cwd=REPO, capture_output=True, text=True, timeout=300
    )


def _checkout(tmp_path):
    """The files the check reads: dvc.yaml, the entry points and the package."""
    shutil.copy2(REPO / "dvc.yaml", tmp_path / "dvc.yaml")
    for folder in ("stages", "src/uniexo"):
        shutil.copytree(REPO / folder, tmp_path / folder, ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def test_the_repository_passes_the_check():
    r = uniexo("dev", "deps", "--check")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "every stage's code deps are the code it runs" in r.stdout


def test_a_missing_and_a_needless_dep_fail_the_check_and_write_fixes_both(tmp_path):
    root = _checkout(tmp_path)
    text = (root / "dvc.yaml").read_text()
    assert "        - src/uniexo/training/dagger.py\n" in text
    broken = text.replace("        - src/uniexo/training/dagger.py\n", "", 1)  # dagger's collection code
    broken = broken.replace(
        "        - src/uniexo/motion\n", "        - src/uniexo/motion\n        - src/uniexo/dev\n", 1
    )
    (root / "dvc.yaml").write_text(broken)

    r = uniexo("dev", "deps", "--check", "--root", str(root))
    assert r.returncode == 1
    assert "dagger@0: missing ['src/uniexo/training/dagger.py']" in r.stdout
    assert "needless ['src/uniexo/dev']" in r.stdout

    r = uniexo("dev", "deps", "--write", "--root", str(root))
    assert r.returncode == 0, r.stdout + r.stderr
    assert uniexo("dev", "deps", "--check", "--root", str(root)).returncode == 0
    fixed = (root / "dvc.yaml").read_text()
    assert "src/uniexo/dev" not in fixed and "src/uniexo/training/dagger.py" in fixed


def test_dev_is_listed_and_its_help_is_light():
    r = uniexo("--help")
    assert r.returncode == 0 and "dev" in r.stdout
    r = uniexo("dev", "deps", "--help")
    assert r.returncode == 0 and "--write" in r.stdout and "--check" in r.stdout
