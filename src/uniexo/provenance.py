"""Which source a pipeline output came from: the git commit, and whether the checkout's sources differed from it.

The pipeline's own outputs (`dvc.lock`, `reports/`) change while `dvc repro` runs, so they do not make a
checkout "dirty" here: a stage run twice on the same sources records the same state (as it writes the same
outputs: same params and seed, same files on CPU), whichever stages ran before it.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any

PIPELINE_OUTPUTS = ("dvc.lock", "reports")  # tracked, but written by the pipeline itself
COMMIT_ENV = "UNIEXO_COMMIT"  # a checkout copied without its history (the GPU host's) names its commit here


def git_state(repo: Path | None = None) -> dict[str, Any]:
    """{"git_commit": HEAD or "unknown", "git_dirty": tracked sources differ from HEAD (None if unknown)};
    $UNIEXO_COMMIT, where set, is the commit (a copied checkout's `.git` may be older than its files)."""
    if os.environ.get(COMMIT_ENV):
        return {"git_commit": os.environ[COMMIT_ENV], "git_dirty": None}
    cwd = str(repo or Path.cwd())
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()
        excluded = [f":(exclude){p}" for p in PIPELINE_OUTPUTS]
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", *excluded],
            cwd=cwd,
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": "unknown", "git_dirty": None}
    return {"git_commit": commit, "git_dirty": bool(status.strip())}


def describe(repo: Path | None = None) -> str:
    """The commit as a report prints it: `<sha>`, `<sha>-dirty`, or `unknown`."""
    state = git_state(repo)
    return state["git_commit"] + ("-dirty" if state["git_dirty"] else "")
