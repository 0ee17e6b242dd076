"""Shared test fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_MOCAP = REPO.parent / "shared" / "mocap"


def pytest_collection_modifyitems(items) -> None:
    """The smoke-repro group first: under xdist it is the longest unit of work, so it must start at once."""
    items.sort(key=lambda item: item.get_closest_marker("xdist_group") is None)


@pytest.fixture(scope="session")
def shared_mocap() -> Path:
    if not SHARED_MOCAP.is_dir():
        pytest.skip(f"real mocap folder {SHARED_MOCAP} is absent (it lives beside the repository in the dev setup)")
    return SHARED_MOCAP


def scratch_checkout(dest: Path) -> Path:
    """Copy the working tree's files (tracked + untracked, not ignored) into a fresh git repo."""
    import shutil
    import subprocess

    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=REPO, check=True, capture_output=True
    ).stdout.split(b"\0")
    for rel in filter(None, (f.decode() for f in files)):
        src = REPO / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    env = {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t"}
    import os

    env = {**os.environ, **env}
    subprocess.run(["git", "init", "-q", "-b", "main"], cwd=dest, check=True, env=env)
    subprocess.run(["git", "add", "-A"], cwd=dest, check=True, env=env)
    subprocess.run(["git", "commit", "-qm", "scratch"], cwd=dest, check=True, env=env)
    return dest


def pipeline_env(checkout: Path, **extra: str) -> dict[str, str]:
    """Environment for running `dvc` in a scratch checkout with this venv and that checkout's code."""
    import os
    import sys

    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}:{env.get('PATH', '')}"
    env["PYTHONPATH"] = f"{checkout / 'src'}"
    env["MUJOCO_GL"] = "disable"
    env.pop("MLFLOW_TRACKING_URI", None)
    env.update(extra)
    return env


@pytest.fixture(scope="session")
def smoke_repro(tmp_path_factory) -> Path:
    """One smoke `dvc repro` of the whole pipeline in a scratch checkout (shared by all tests that need it)."""
    import subprocess

    checkout = scratch_checkout(tmp_path_factory.mktemp("smoke_repro"))
    # A first run: without the committed lock, every stage runs and logs. With it, DVC would rightly skip a stage
    # whose outputs are all in git (evaluate: reports/) once its inputs were regenerated bit for bit.
    (checkout / "dvc.lock").unlink()
    result = subprocess.run(
        ["dvc", "repro"], cwd=checkout, env=pipeline_env(checkout), capture_output=True, text=True, timeout=1500
    )
    (checkout / "repro.log").write_text(result.stdout + result.stderr)
    assert result.returncode == 0, f"dvc repro failed:\n{result.stdout[-4000:]}\n{result.stderr[-4000:]}"
    return checkout
