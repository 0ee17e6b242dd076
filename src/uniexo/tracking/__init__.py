"""MLflow tracking for stage runs: one run per stage execution, robust to a missing server.

Every call is recorded in a local journal as well as sent to MLflow. If the tracking server, its
database or its artifact store cannot be reached, the stage keeps going: its outputs are what
matter. At the end the journal (with copies of the artifacts) is written to `.mlflow-pending/`
and one line on stderr says so; `uniexo relog` replays pending journals later as ordinary runs
and soft-deletes the half-logged run a failure mid-run may have left on the server.

Default tracking URI: `sqlite:///<repo>/mlflow.db`; `MLFLOW_TRACKING_URI` overrides it (a team
server, see docs/team.md). Runs are tagged with the git commit, the DVC stage and the profile.

Modules: `stage_run` (the run a stage opens), `journal` (its local record and the pending folder), `relog`
(replaying pending journals), `client` (the server connection), `local_store` (the sqlite file, checked before
MLflow opens it), `experiment` (the experiment runs go to),
`views` (UI links and the saved runs view), `runs` (parent and dead runs), `batch` (params, metrics, inputs).
"""

# the client, experiment and one-line errors the stages use, also for the registry (uniexo.export.registry)
from uniexo.tracking.client import describe_error, tracking_client, tracking_uri
from uniexo.tracking.experiment import EXPERIMENT, EXPERIMENT_KIND, experiment_id, experiment_name
from uniexo.tracking.journal import PENDING_DIR, Journal, pending, save_pending
from uniexo.tracking.local_store import TrackingStoreError, check_sqlite_store
from uniexo.tracking.relog import RelogError, relog_pending
from uniexo.tracking.runs import fail_dead_runs
from uniexo.tracking.stage_run import StageRun
from uniexo.tracking.views import (
    RUNS_VIEW_COLUMNS,
    RUNS_VIEW_ID,
    RUNS_VIEW_NAME,
    RUNS_VIEW_OWNER,
    RUNS_VIEW_TAG_PREFIX,
    UI_RUNS_VIEW,
    UI_URL,
    ensure_runs_view,
    runs_view_state,
    runs_view_tag,
    runs_view_url,
    ui_base,
)

__all__ = [
    "EXPERIMENT",
    "EXPERIMENT_KIND",
    "PENDING_DIR",
    "RUNS_VIEW_COLUMNS",
    "RUNS_VIEW_ID",
    "RUNS_VIEW_NAME",
    "RUNS_VIEW_OWNER",
    "RUNS_VIEW_TAG_PREFIX",
    "UI_RUNS_VIEW",
    "UI_URL",
    "Journal",
    "RelogError",
    "StageRun",
    "TrackingStoreError",
    "check_sqlite_store",
    "describe_error",
    "ensure_runs_view",
    "experiment_id",
    "experiment_name",
    "fail_dead_runs",
    "pending",
    "relog_pending",
    "runs_view_state",
    "runs_view_tag",
    "runs_view_url",
    "save_pending",
    "tracking_client",
    "tracking_uri",
    "ui_base",
]
