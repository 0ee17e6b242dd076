"""The MLflow UI side: where a browser finds the runs, and the saved runs-table view that compares them.

MLflow 3.18 keeps the runs table's saved views (its "Views" menu) as experiment tags
`mlflow.sharedViewState.<id>` = {"name", "createdAt", "updatedAt", "state": the table layout as JSON}, and the runs
page opens one with `viewStateShareKey=<id>` in its URL (what the menu's "Copy link" gives). No view endpoint or
client method exists: set_experiment_tag it is, as mlflow/demo/generators/saved_views.py does for trace views.
"""

from __future__ import annotations

import json
from typing import Any

from uniexo.tracking.client import _now_ms

UI_URL = "http://127.0.0.1:5000"  # `make ui` for a local store
UI_RUNS_VIEW = "?workflowType=machine_learning"  # MLflow 3.18's UI keeps its GenAI/training switch in the URL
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


def ui_base(uri: str) -> str:
    """Where a browser finds the runs: the tracking server itself, or `make ui` for a local store."""
    return uri.rstrip("/") if uri.startswith(("http://", "https://")) else UI_URL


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
