"""The local record of a stage run, and `.mlflow-pending/` where it waits when the server could not take it.

A journal holds everything the run logged (with copies of its artifacts), so `uniexo relog` can replay it later.
"""

from __future__ import annotations

import shutil
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uniexo.io import write_json

PENDING_DIR = ".mlflow-pending"


@dataclass
class Journal:
    """Everything a stage run logged, replayable into MLflow."""

    stage: str
    run_name: str
    tags: dict[str, str] = field(default_factory=dict)
    params: dict[str, str] = field(default_factory=dict)
    metrics: list[tuple[str, float, int, int]] = field(default_factory=list)  # key, value, step, timestamp_ms
    artifacts: list[tuple[str, str | None]] = field(default_factory=list)  # local path, artifact dir
    status: str = "RUNNING"
    start_ms: int = 0
    end_ms: int = 0
    errors: list[str] = field(default_factory=list)
    run_id: str | None = None  # the server-side run, if one was created before logging failed
    tracking_uri: str = ""
    experiment: str = ""
    execution: dict[str, Any] | None = None  # the pipeline execution (uniexo.execution.Execution) it nests under
    inputs: list[dict[str, str]] = field(default_factory=list)  # MLflow dataset inputs (uniexo.dataset_inputs)


def save_pending(journal: Journal, root: Path | None = None) -> Path:
    """Write the journal and copies of its artifacts (the originals may change before relog)."""
    directory = (root or Path.cwd()) / PENDING_DIR
    name = f"{journal.run_name}-{uuid.uuid4().hex[:8]}"
    data = dict(journal.__dict__)
    copied = []
    for local, art_dir in journal.artifacts:
        src = Path(local)
        if src.is_file():
            dst = directory / name / f"{len(copied)}" / src.name
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
            copied.append((str(dst.relative_to(directory)), art_dir))
        else:
            journal.errors.append(f"artifact {local} missing when saving the pending run")
    data["artifacts"] = copied
    path = directory / f"{name}.json"
    write_json(path, data)
    return path


def pending(root: Path | None = None) -> list[Path]:
    return sorted(((root or Path.cwd()) / PENDING_DIR).glob("*.json"))


def _rel(path: Path) -> str:
    """A pending journal's path as the user sees it: relative to where they ran the command, if under it."""
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)
