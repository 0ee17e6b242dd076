"""`StageRun`: one MLflow run per stage execution, which never fails the stage it records.

Every call goes to the local journal as well as to MLflow; the first tracking failure turns the run offline, and at
the end the journal is saved to `.mlflow-pending/` with one line on stderr saying so.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

from uniexo import dataset_inputs, provenance
from uniexo.execution import current_execution, process_start
from uniexo.tracking.batch import _is_number, _log_inputs, _log_metrics, _log_params, _param_str
from uniexo.tracking.client import _now_ms, describe_error, tracking_client, tracking_uri
from uniexo.tracking.experiment import experiment_id, experiment_name
from uniexo.tracking.journal import PENDING_DIR, Journal, _rel, save_pending
from uniexo.tracking.runs import _parent_run, _process_tags, fail_dead_runs
from uniexo.tracking.views import UI_RUNS_VIEW, runs_view_url, ui_base
from uniexo.typed_config import to_flat_dict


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
        back = "the store is fixed" if where.startswith("sqlite:") else "the server is back"
        try:
            self.pending_path = save_pending(self.journal)
            saved = f"the run is saved in {_rel(self.pending_path)}; re-log it with `uniexo relog` once {back}"
        except Exception as err:  # noqa: BLE001 - e.g. a full disk: say so, still do not fail the stage
            saved = f"and saving it to {PENDING_DIR}/ failed too ({describe_error(err)}): this run's tracking is lost"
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
        self._client = tracking_client()
        exp_id = self._experiment_id = experiment_id(self._client, self.journal.experiment)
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
            self.journal.errors.append(describe_error(exc))

    # -- logging --------------------------------------------------------------------------
    def log_params(self, params: dict[str, Any]) -> None:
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
        found = [dataset_inputs.describe(p) for p in dataset_inputs.parquet_files(paths)]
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
