"""MLflow tracking for stage runs: one run per stage execution, robust to a missing server.

Every call is recorded in a local journal as well as sent to MLflow. If the tracking server, its
database or its artifact store cannot be reached, the stage keeps going: its outputs are what
matter. At the end the journal (with copies of the artifacts) is written to `.mlflow-pending/`
and one line on stderr says so; `uniexo relog` replays pending journals later as ordinary runs
and soft-deletes the half-logged run a failure mid-run may have left on the server.

Default tracking URI: `sqlite:///<repo>/mlflow.db`; `MLFLOW_TRACKING_URI` overrides it (a team
server, see docs/team.md). Runs are tagged with the git commit, the DVC stage and the profile.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uniexo import provenance

EXPERIMENT = "uniexo"  # default; MLflow's own MLFLOW_EXPERIMENT_NAME overrides it
PENDING_DIR = ".mlflow-pending"
# MLflow 3 opens an experiment without this tag on its GenAI onboarding page; with it, on the runs.
EXPERIMENT_KIND = {"mlflow.experimentKind": "custom_model_development"}
UI_URL = "http://127.0.0.1:5000"  # `make ui` for a local store
UI_RUNS_VIEW = "?workflowType=machine_learning"  # MLflow 3.18's UI keeps its GenAI/training switch in the URL
# MLflow 3.18 keeps the runs table's saved views (its "Views" menu) as experiment tags
# `mlflow.sharedViewState.<id>` = {"name", "createdAt", "updatedAt", "state": the table layout as JSON}, and the runs
# page opens one with `viewStateShareKey=<id>` in its URL (what the menu's "Copy link" gives). No view endpoint or
# client method exists: set_experiment_tag it is, as mlflow/demo/generators/saved_views.py does for trace views.
RUNS_VIEW_TAG_PREFIX = "mlflow.sharedViewState."
RUNS_VIEW_ID = "uniexo-training"
RUNS_VIEW_NAME = "uniexo training"
RUNS_VIEW_OWNER = "uniexo"  # our mark in the view's envelope: the UI's "Overwrite view" drops it (the view is theirs)
# The view's columns (MLflow's ids `<kind>.\`<key>\``) and widths, after the run name, start time and duration
# (always shown); the metrics are those train_expert logs (its final values, `steps_per_s` of the last iteration).
RUNS_VIEW_COLUMNS = {
    "tags.`dvc.stage`": 170,
    "params.`profile`": 80,
    "metrics.`train/mean_reward`": 150,
    "metrics.`train/mean_episode_length`": 190,
    "metrics.`heldout/coverage`": 150,
    "metrics.`heldout/termination_rate`": 190,
    "metrics.`steps_per_s`": 110,
    "metrics.`stage_seconds`": 120,
}
_ALWAYS_SHOWN = ("attributes.`Run Name`", "runDateAndNestInfo", "duration")  # the runs table's fixed column ids


def tracking_uri(root: Path | None = None) -> str:
    uri = os.environ.get("MLFLOW_TRACKING_URI")
    if uri:
        return uri
    root = root or Path.cwd()
    return f"sqlite:///{(root / 'mlflow.db').resolve()}"


def _client(root: Path | None = None):
    # A dead server should cost seconds, not minutes of retries: keep MLflow's HTTP retries short
    # unless the user chose otherwise.
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "2")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR", "1")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", "10")
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=tracking_uri(root))


def experiment_name() -> str:
    return os.environ.get("MLFLOW_EXPERIMENT_NAME") or EXPERIMENT


def _experiment_id(client, name: str | None = None) -> str:
    name = name or experiment_name()
    exp = client.get_experiment_by_name(name)
    if exp is not None:
        for key, value in EXPERIMENT_KIND.items():
            if exp.tags.get(key) != value:
                client.set_experiment_tag(exp.experiment_id, key, value)
        ensure_runs_view(client, exp.experiment_id, exp.tags)
        return exp.experiment_id
    view_key, view = runs_view_tag(_now_ms())
    kwargs: dict[str, Any] = {"tags": {**EXPERIMENT_KIND, view_key: view}}
    uri = client.tracking_uri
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


def runs_view_state() -> dict[str, Any]:
    """The runs table layout of the uniexo view, in the keys MLflow 3.18's "Save as new view" stores."""
    columns = list(RUNS_VIEW_COLUMNS)
    return {
        "selectedColumns": columns,
        "columnOrder": [*_ALWAYS_SHOWN, *columns, "attributes.`Dataset`"],
        "columnWidths": dict(RUNS_VIEW_COLUMNS),
    }


def runs_view_tag(now_ms: int, created_ms: int | None = None) -> tuple[str, str]:
    """The experiment tag (key, value) that is the saved view."""
    envelope = {
        "name": RUNS_VIEW_NAME,
        "createdAt": created_ms or now_ms,
        "updatedAt": now_ms,
        "state": json.dumps(runs_view_state(), separators=(",", ":")),
        "createdBy": RUNS_VIEW_OWNER,
    }
    return RUNS_VIEW_TAG_PREFIX + RUNS_VIEW_ID, json.dumps(envelope, separators=(",", ":"))


def ensure_runs_view(client, exp_id: str, tags: dict[str, str]) -> bool:
    """Save the uniexo view on the experiment if it lacks it or has an older uniexo version; True if written.

    A view a lab overwrote from the UI (it no longer carries our mark) is theirs: it is left as they saved it.
    """
    key, value = runs_view_tag(_now_ms())
    current = tags.get(key)
    if current is not None:
        try:
            saved = json.loads(current)
        except ValueError:
            saved = None
        if not isinstance(saved, dict) or saved.get("createdBy") != RUNS_VIEW_OWNER:
            return False
        if saved.get("state") == json.loads(value)["state"]:
            return False
        key, value = runs_view_tag(_now_ms(), created_ms=saved.get("createdAt"))
    client.set_experiment_tag(exp_id, key, value)
    return True


def runs_view_url(uri: str, exp_id: str) -> str:
    """The runs page of the experiment opened on the uniexo view."""
    return f"{ui_base(uri)}/#/experiments/{exp_id}/runs{UI_RUNS_VIEW}&viewStateShareKey={RUNS_VIEW_ID}"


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


class StageRun:
    """Context manager for one stage execution.

    >>> with StageRun("retarget", params=cfg, profile="smoke") as run:
    ...     run.log_metrics({"frames": 1234})
    """

    def __init__(
        self,
        stage: str,
        params: Any = None,
        profile: str = "smoke",
        tags: dict[str, str] | None = None,
        execution: Any = "auto",
    ):
        from uniexo.config import to_flat_dict
        from uniexo.execution import current_execution, process_start

        self.journal = Journal(stage=stage, run_name=f"{stage}-{time.strftime('%Y%m%d-%H%M%S')}")
        self.journal.tags = {
            "uniexo.stage": stage,
            "dvc.stage": os.environ.get("DVC_STAGE", stage),
            "profile": profile,
            "mlflow.source.git.commit": provenance.describe(),
            "mlflow.runName": self.journal.run_name,
            **_process_tags(os.getpid(), process_start(os.getpid())),
            **(tags or {}),
        }
        execution = current_execution() if execution == "auto" else execution
        if execution is not None:
            self.journal.execution = dict(execution.__dict__)
            self.journal.tags["uniexo.execution"] = execution.key
            if os.environ.get("DVC_EXP_NAME"):
                self.journal.tags["dvc.exp_name"] = os.environ["DVC_EXP_NAME"]
        self.journal.params = {k: _param_str(v) for k, v in to_flat_dict(params or {}).items()}
        self.journal.tracking_uri = tracking_uri()
        self.journal.experiment = experiment_name()
        self._client = None
        self._run_id: str | None = None
        self._experiment_id: str | None = None
        self.parent_run_id: str | None = None
        self.offline = False
        self.pending_path: Path | None = None

    # -- lifecycle ------------------------------------------------------------------------
    def __enter__(self) -> "StageRun":
        self.journal.start_ms = _now_ms()
        self._try(self._start)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # Never raises: the stage's own exception (if any) propagates unchanged, and a logging
        # failure after the work is done must not turn a finished stage into a failed one.
        self.journal.status = "FINISHED" if exc_type is None else "FAILED"
        self.journal.end_ms = _now_ms()
        if self._run_id is not None:
            self._try(lambda: self._client.set_terminated(self._run_id, self.journal.status, self.journal.end_ms))
        if self.parent_run_id is not None:  # the execution's status is its latest stage's
            self._try(lambda: self._client.set_terminated(self.parent_run_id, self.journal.status, self.journal.end_ms))
        if not self.offline:
            return
        self.journal.run_id = self._run_id
        where = self.journal.tracking_uri
        try:
            self.pending_path = save_pending(self.journal)
            saved = (
                f"the run is saved in {_rel(self.pending_path)}; re-log it with `uniexo relog` once the server is back"
            )
        except Exception as err:  # noqa: BLE001 - e.g. a full disk: say so, still do not fail the stage
            saved = f"and saving it to {PENDING_DIR}/ failed too ({_describe(err)}): this run's tracking is lost"
        outcome = "the stage's outputs are intact" if exc_type is None else "the stage itself failed too"
        print(
            f"uniexo {self.journal.stage}: warning: MLflow tracking at {where} failed ({self.journal.errors[0]}); "
            f"{outcome}, {saved}.",
            file=sys.stderr,
            flush=True,
        )

    @property
    def run_id(self) -> str | None:
        return self._run_id

    def dashboard_url(self) -> str | None:
        """The MLflow UI page of this run's execution (its parent run), or of the run itself."""
        run_id = self.parent_run_id or self._run_id
        if self.offline or run_id is None:
            return None
        return f"{ui_base(self.journal.tracking_uri)}/#/experiments/{self._experiment_id}/runs/{run_id}{UI_RUNS_VIEW}"

    def runs_view_url(self) -> str | None:
        """The experiment's runs, opened on the uniexo view (the columns to compare runs by)."""
        if self.offline or self._experiment_id is None:
            return None
        return runs_view_url(self.journal.tracking_uri, self._experiment_id)

    def _start(self) -> None:
        self._client = _client()
        exp_id = self._experiment_id = _experiment_id(self._client, self.journal.experiment)
        fail_dead_runs(self._client, exp_id)
        if self.journal.execution:
            self.parent_run_id = _parent_run(self._client, exp_id, self.journal.execution, self.journal.start_ms)
            self.journal.tags["mlflow.parentRunId"] = self.parent_run_id
        run = self._client.create_run(
            exp_id, start_time=self.journal.start_ms, tags=self.journal.tags, run_name=self.journal.run_name
        )
        self._run_id = run.info.run_id
        _log_params(self._client, self._run_id, self.journal.params)

    def _try(self, fn) -> None:
        if self.offline:
            return
        try:
            fn()
        except Exception as exc:  # noqa: BLE001 - any tracking failure must not fail the stage
            self.offline = True
            self.journal.errors.append(_describe(exc))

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

    def log_inputs(self, paths: list[str | Path]) -> None:
        """Log the Parquet tables among `paths` (a stage's DVC deps) as the run's dataset inputs."""
        from uniexo.dataset_inputs import describe, parquet_files

        found = [describe(p) for p in parquet_files(paths)]
        self.journal.inputs.extend(found)
        if self._run_id and found:
            self._try(lambda: _log_inputs(self._client, self._run_id, found))

    def log_artifact(self, path: str | Path, artifact_path: str | None = None) -> None:
        """Log a small file as an artifact (large outputs are DVC's: log their paths as params)."""
        self.journal.artifacts.append((str(Path(path).resolve()), artifact_path))
        if self._run_id:
            self._try(lambda: self._client.log_artifact(self._run_id, str(path), artifact_path))

    def link_runs(self, stages: list[str], prefix: str = "uniexo.evaluated.") -> dict[str, str]:
        """Tag this run with the latest finished run of each DVC stage in `stages` (`<prefix><stage>` = run id, `@`
        written `:` as MLflow keys allow), the runs whose outputs it read: the dashboard leads from an
        evaluation to what it evaluated."""
        found: dict[str, str] = {}

        def look() -> None:
            for stage in stages:
                runs = self._client.search_runs(
                    [self._experiment_id],
                    filter_string=f"tags.`dvc.stage` = '{stage}' and attributes.status = 'FINISHED'",
                    order_by=["attributes.start_time DESC"],
                    max_results=1,
                )
                if runs:
                    found[stage] = runs[0].info.run_id

        if self._run_id:
            self._try(look)
        if found:
            self.set_tags({f"{prefix}{stage.replace('@', ':')}": run_id for stage, run_id in found.items()})
        return found


def ui_base(uri: str) -> str:
    """Where a browser finds the runs: the tracking server itself, or `make ui` for a local store."""
    return uri.rstrip("/") if uri.startswith(("http://", "https://")) else UI_URL


def _process_tags(pid: int, start: str | None) -> dict[str, str]:
    import socket

    return {"uniexo.host": socket.gethostname(), "uniexo.pid": str(pid), "uniexo.pid_start": str(start)}


def _parent_run(client, exp_id: str, execution: dict[str, Any], start_ms: int) -> str:
    """The execution's parent run (found by its tag), created by the execution's first stage."""
    key = execution["key"]
    found = client.search_runs(
        [exp_id], filter_string=f"tags.`uniexo.execution` = '{key}' and tags.`uniexo.kind` = 'execution'", max_results=1
    )
    if found:
        client.update_run(found[0].info.run_id, status="RUNNING")
        return found[0].info.run_id
    tags = {
        "uniexo.kind": "execution",
        "uniexo.execution": key,
        "mlflow.runName": execution["name"],
        "mlflow.source.git.commit": provenance.describe(),
    }
    if execution.get("pid"):
        tags.update(_process_tags(execution["pid"], execution.get("pid_start")))
    if os.environ.get("DVC_EXP_NAME"):
        tags["dvc.exp_name"] = os.environ["DVC_EXP_NAME"]
    return client.create_run(exp_id, start_time=start_ms, tags=tags, run_name=execution["name"]).info.run_id


def fail_dead_runs(client, exp_id: str) -> list[str]:
    """Mark FAILED the RUNNING runs of this host whose process is gone (killed: it never ended its run)."""
    import socket

    from uniexo.execution import process_alive

    host = socket.gethostname()
    stale = []
    for run in client.search_runs(
        [exp_id], filter_string=f"attributes.status = 'RUNNING' and tags.`uniexo.host` = '{host}'", max_results=1000
    ):
        tags = run.data.tags
        pid = tags.get("uniexo.pid", "")
        start = tags.get("uniexo.pid_start")
        if pid.isdigit() and not process_alive(int(pid), None if start in (None, "None") else start):
            client.set_tag(
                run.info.run_id, "uniexo.failed_reason", f"process {pid} ended without closing the run (killed?)"
            )
            client.set_terminated(run.info.run_id, "FAILED")
            stale.append(run.info.run_id)
    return stale


def _log_inputs(client, run_id: str, inputs: list[dict[str, str]]) -> None:
    from mlflow.entities import Dataset, DatasetInput, InputTag

    client.log_inputs(
        run_id, [DatasetInput(Dataset(**d), tags=[InputTag("mlflow.data.context", "dvc dep")]) for d in inputs]
    )


def _log_params(client, run_id: str, params: dict[str, str]) -> None:
    from mlflow.entities import Param

    items = [Param(k, v[:6000]) for k, v in params.items()]
    for i in range(0, len(items), 100):
        client.log_batch(run_id, params=items[i : i + 100])


def _log_metrics(client, run_id: str, rows: list[tuple[str, float, int, int]]) -> None:
    from mlflow.entities import Metric

    items = [Metric(k, v, ts, step) for k, v, step, ts in rows]
    for i in range(0, len(items), 500):
        client.log_batch(run_id, metrics=items[i : i + 500])


def _param_str(v: Any) -> str:
    return json.dumps(v) if isinstance(v, (list, tuple, dict)) else str(v)


def _is_number(v: Any) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def _now_ms() -> int:
    return int(time.time() * 1000)


_CAUSES = (  # what MLflow's long exception texts boil down to, first match wins
    ("Connection refused", "connection refused"),
    ("too many 500 error responses", "the server answered HTTP 500: is its database or artifact store down?"),
    ("timed out", "timed out"),
    ("Name or service not known", "host name not found"),
    ("Max retries exceeded", "no answer after retries"),
)


def _describe(exc: BaseException) -> str:
    """One short line for an exception: its type and the root cause, not MLflow's whole URL dump."""
    text = str(exc)
    for marker, cause in _CAUSES:
        if marker in text:
            return f"{type(exc).__name__}: {cause}"
    first = text.splitlines()[0] if text else ""
    return f"{type(exc).__name__}: {first[:200]}" if first else type(exc).__name__


def _rel(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


# -- pending journals -------------------------------------------------------------------------


def save_pending(journal: Journal, root: Path | None = None) -> Path:
    """Write the journal and copies of its artifacts (the originals may change before relog)."""
    import shutil

    from uniexo.io import write_json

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


class RelogError(RuntimeError):
    """Re-logging stopped at a journal; those not yet re-logged stay pending."""

    def __init__(self, message: str, relogged: list[str]):
        super().__init__(message)
        self.relogged = relogged


def pending(root: Path | None = None) -> list[Path]:
    return sorted(((root or Path.cwd()) / PENDING_DIR).glob("*.json"))


def _reclaim_stale_claims(directory: Path) -> None:
    """A relog killed midway leaves `<name>.relogging-<pid>`: hand it back to pending."""
    for claimed in directory.glob("*.relogging-*"):
        pid = claimed.suffix.removeprefix(".relogging-")
        if pid.isdigit() and not Path(f"/proc/{pid}").exists():
            claimed.rename(claimed.with_suffix(".json"))


def _read_journal(path: Path) -> dict[str, Any]:
    """A pending journal, or ValueError saying why it cannot be replayed (truncated, edited, not ours)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"not a readable JSON journal ({exc})") from exc
    missing = [
        k
        for k in ("tags", "params", "metrics", "artifacts", "status", "start_ms", "run_name")
        if not isinstance(data, dict) or k not in data
    ]
    if missing:
        raise ValueError(f"not a uniexo journal (missing {', '.join(missing)})")
    return data


def relog_pending(root: Path | None = None, corrupt: list[tuple[Path, str]] | None = None) -> list[str]:
    """Replay every pending journal into the tracking server; return the new run ids.

    Each journal is claimed by renaming it first, so two `uniexo relog` at once never log a run
    twice. If the server fails midway, the half-made run is deleted again, the journal goes back
    to pending and RelogError says how far it got. A journal that cannot be read is set aside as
    `<name>.json.corrupt` (appended to `corrupt` with the reason) and the others are still re-logged.
    """
    import shutil

    directory = (root or Path.cwd()) / PENDING_DIR
    _reclaim_stale_claims(directory)
    run_ids: list[str] = []
    client = None
    for path in pending(root):
        claimed = path.with_suffix(f".relogging-{os.getpid()}")
        try:
            path.rename(claimed)
        except FileNotFoundError:  # another relog took it
            continue
        rid = None
        try:
            data = _read_journal(claimed)
        except ValueError as exc:
            aside = path.with_name(path.name + ".corrupt")
            claimed.rename(aside)
            if corrupt is not None:
                corrupt.append((aside, str(exc)))
            continue
        try:
            client = client or _client(root)
            exp_id = _experiment_id(client, data.get("experiment") or None)
            tags = dict(data["tags"], **{"uniexo.relogged_from": path.name})
            if data.get("execution"):
                tags["mlflow.parentRunId"] = _parent_run(client, exp_id, data["execution"], data["start_ms"])
            run = client.create_run(exp_id, start_time=data["start_ms"], tags=tags, run_name=data["run_name"])
            rid = run.info.run_id
            # Remember it in the journal: if this attempt dies, the next one removes the half-run.
            data.setdefault("relog_attempts", []).append(rid)
            claimed.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
            _log_params(client, rid, data["params"])
            if data["metrics"]:
                _log_metrics(client, rid, [tuple(m) for m in data["metrics"]])
            for local, art_dir in data["artifacts"]:
                client.log_artifact(rid, str(directory / local), art_dir)
            if data.get("inputs"):
                _log_inputs(client, rid, data["inputs"])
            client.set_terminated(rid, data["status"], data["end_ms"] or None)
            if data.get("execution"):
                client.set_terminated(tags["mlflow.parentRunId"], data["status"], data["end_ms"] or None)
            # The half-logged original (if the server got that far) and half-runs of earlier attempts.
            for stale in [data.get("run_id"), *data["relog_attempts"][:-1]]:
                if stale:
                    try:
                        client.set_tag(stale, "uniexo.superseded_by", rid)
                        client.delete_run(stale)
                    except Exception:  # noqa: BLE001 - it may never have been created server-side
                        pass
        except Exception as exc:  # noqa: BLE001
            if rid is not None:
                try:
                    client.delete_run(rid)
                except Exception:  # noqa: BLE001
                    pass
            claimed.rename(path)
            raise RelogError(
                f"re-logging {_rel(path)} to {tracking_uri(root)} failed ({_describe(exc)}); "
                f"{len(run_ids)} run(s) re-logged, {len(pending(root))} still pending",
                run_ids,
            ) from exc
        claimed.unlink()
        shutil.rmtree(directory / path.stem, ignore_errors=True)
        run_ids.append(rid)
    return run_ids
