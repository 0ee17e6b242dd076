"""MLflow tracking for stage runs: one run per stage execution, robust to a missing server.

Every call is recorded in a local journal as well as sent to MLflow. If the tracking server (or
database) cannot be reached, the stage keeps going: its outputs are what matter. At the end the
journal is written to `.mlflow-pending/` and a warning says so; `uniexo relog` replays pending
journals later as ordinary runs.

Default tracking URI: `sqlite:///<repo>/mlflow.db`; `MLFLOW_TRACKING_URI` overrides it (a team
server, see docs/team.md). Runs are tagged with the git commit, the DVC stage and the profile.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
import uuid
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

EXPERIMENT = "uniexo"
PENDING_DIR = ".mlflow-pending"


def tracking_uri(root: Path | None = None) -> str:
    uri = os.environ.get("MLFLOW_TRACKING_URI")
    if uri:
        return uri
    root = root or Path.cwd()
    return f"sqlite:///{(root / 'mlflow.db').resolve()}"


def git_commit(root: Path | None = None) -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root or Path.cwd(), capture_output=True, text=True, timeout=10)
        commit = out.stdout.strip() if out.returncode == 0 else "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root or Path.cwd(), capture_output=True, text=True, timeout=10)
        return commit + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _client():
    # A dead server should cost seconds, not minutes of retries: keep MLflow's HTTP retries short
    # unless the user chose otherwise.
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "2")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR", "1")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", "20")
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=tracking_uri())


def _experiment_id(client, name: str = EXPERIMENT) -> str:
    exp = client.get_experiment_by_name(name)
    if exp is not None:
        return exp.experiment_id
    kwargs = {}
    uri = tracking_uri()
    if uri.startswith("sqlite:") and not os.environ.get("MLFLOW_ARTIFACT_ROOT"):
        # Local default: artifacts beside the database, not wherever the process happens to run.
        kwargs["artifact_location"] = (Path(uri.removeprefix("sqlite:///")).parent / "mlartifacts").resolve().as_uri()
    elif os.environ.get("MLFLOW_ARTIFACT_ROOT"):
        kwargs["artifact_location"] = os.environ["MLFLOW_ARTIFACT_ROOT"]
    try:
        return client.create_experiment(name, **kwargs)
    except Exception:  # another process created it first
        exp = client.get_experiment_by_name(name)
        if exp is None:
            raise
        return exp.experiment_id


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


class StageRun:
    """Context manager for one stage execution.

    >>> with StageRun("retarget", params=cfg, profile="smoke") as run:
    ...     run.log_metrics({"frames": 1234})
    """

    def __init__(self, stage: str, params: Any = None, profile: str = "smoke", tags: dict[str, str] | None = None):
        from uniexo.config import to_flat_dict

        self.journal = Journal(stage=stage, run_name=f"{stage}-{time.strftime('%Y%m%d-%H%M%S')}")
        self.journal.tags = {
            "uniexo.stage": stage,
            "dvc.stage": os.environ.get("DVC_STAGE", stage),
            "profile": profile,
            "mlflow.source.git.commit": git_commit(),
            "mlflow.runName": self.journal.run_name,
            **(tags or {}),
        }
        self.journal.params = {k: _param_str(v) for k, v in to_flat_dict(params or {}).items()}
        self._client = None
        self._run_id: str | None = None
        self.offline = False

    # -- lifecycle ------------------------------------------------------------------------
    def __enter__(self) -> "StageRun":
        self.journal.start_ms = _now_ms()
        self._try(self._start)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.journal.status = "FINISHED" if exc_type is None else "FAILED"
        self.journal.end_ms = _now_ms()
        if self._run_id is not None:
            self._try(lambda: self._client.set_terminated(self._run_id, self.journal.status, self.journal.end_ms))
        if self.offline:
            path = save_pending(self.journal)
            warnings.warn(
                f"MLflow logging for stage {self.journal.stage!r} failed ({self.journal.errors[0]}); the stage's outputs "
                f"are intact and the run was saved to {path}: run `uniexo relog` once {tracking_uri()} is reachable.",
                RuntimeWarning,
                stacklevel=2,
            )
            print(f"warning: MLflow unreachable, run saved to {path} (re-log with `uniexo relog`)", file=sys.stderr)

    @property
    def run_id(self) -> str | None:
        return self._run_id

    def _start(self) -> None:
        self._client = _client()
        exp_id = _experiment_id(self._client)
        run = self._client.create_run(exp_id, start_time=self.journal.start_ms, tags=self.journal.tags, run_name=self.journal.run_name)
        self._run_id = run.info.run_id
        _log_params(self._client, self._run_id, self.journal.params)

    def _try(self, fn) -> None:
        if self.offline:
            return
        try:
            fn()
        except Exception as exc:  # noqa: BLE001 - any tracking failure must not fail the stage
            self.offline = True
            self.journal.errors.append(f"{type(exc).__name__}: {str(exc).splitlines()[0][:300] if str(exc) else ''}")

    # -- logging --------------------------------------------------------------------------
    def log_params(self, params: dict[str, Any]) -> None:
        from uniexo.config import to_flat_dict

        flat = {k: _param_str(v) for k, v in to_flat_dict(params).items()}
        self.journal.params.update(flat)
        if self._run_id:
            self._try(lambda: _log_params(self._client, self._run_id, flat))

    def set_tags(self, tags: dict[str, str]) -> None:
        self.journal.tags.update({k: str(v) for k, v in tags.items()})
        if self._run_id:
            self._try(lambda: [self._client.set_tag(self._run_id, k, str(v)) for k, v in tags.items()])

    def log_metrics(self, metrics: dict[str, float], step: int = 0) -> None:
        ts = _now_ms()
        rows = [(k, float(v), int(step), ts) for k, v in metrics.items() if _is_number(v)]
        self.journal.metrics.extend(rows)
        if self._run_id and rows:
            self._try(lambda: _log_metrics(self._client, self._run_id, rows))

    def log_artifact(self, path: str | Path, artifact_path: str | None = None) -> None:
        """Log a small file as an artifact (large outputs are DVC's: log their paths as params)."""
        self.journal.artifacts.append((str(Path(path).resolve()), artifact_path))
        if self._run_id:
            self._try(lambda: self._client.log_artifact(self._run_id, str(path), artifact_path))


def _log_params(client, run_id: str, params: dict[str, str]) -> None:
    from mlflow.entities import Param

    items = [Param(k, v[:6000]) for k, v in params.items()]
    for i in range(0, len(items), 100):
        client.log_batch(run_id, params=items[i:i + 100])


def _log_metrics(client, run_id: str, rows: list[tuple[str, float, int, int]]) -> None:
    from mlflow.entities import Metric

    items = [Metric(k, v, ts, step) for k, v, step, ts in rows]
    for i in range(0, len(items), 500):
        client.log_batch(run_id, metrics=items[i:i + 500])


def _param_str(v: Any) -> str:
    return json.dumps(v) if isinstance(v, (list, tuple, dict)) else str(v)


def _is_number(v: Any) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def _now_ms() -> int:
    return int(time.time() * 1000)


# -- pending journals -------------------------------------------------------------------------


def save_pending(journal: Journal, root: Path | None = None) -> Path:
    from uniexo.io import write_json

    directory = (root or Path.cwd()) / PENDING_DIR
    path = directory / f"{journal.run_name}-{uuid.uuid4().hex[:8]}.json"
    write_json(path, journal.__dict__)
    return path


def relog_pending(root: Path | None = None) -> list[str]:
    """Replay every pending journal into the tracking server; return the new run ids."""
    directory = (root or Path.cwd()) / PENDING_DIR
    run_ids: list[str] = []
    for path in sorted(directory.glob("*.json")):
        data = json.loads(path.read_text())
        client = _client()
        exp_id = _experiment_id(client)
        tags = dict(data["tags"], **{"uniexo.relogged_from": path.name})
        run = client.create_run(exp_id, start_time=data["start_ms"], tags=tags, run_name=data["run_name"])
        rid = run.info.run_id
        _log_params(client, rid, data["params"])
        if data["metrics"]:
            _log_metrics(client, rid, [tuple(m) for m in data["metrics"]])
        for local, art_dir in data["artifacts"]:
            if Path(local).exists():
                client.log_artifact(rid, local, art_dir)
        client.set_terminated(rid, data["status"], data["end_ms"] or None)
        path.unlink()
        run_ids.append(rid)
    return run_ids
