"""The experiment every run goes to: found or created, tagged to open on its runs, with the uniexo view saved.

A fresh local store keeps its artifacts beside its database, not wherever the first stage happened to run.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from uniexo.tracking.client import _now_ms
from uniexo.tracking.views import ensure_runs_view, runs_view_tag

EXPERIMENT = "uniexo"  # default; MLflow's own MLFLOW_EXPERIMENT_NAME overrides it
# MLflow 3 opens an experiment without this tag on its GenAI onboarding page; with it, on the runs.
EXPERIMENT_KIND = {"mlflow.experimentKind": "custom_model_development"}


def experiment_name() -> str:
    return os.environ.get("MLFLOW_EXPERIMENT_NAME") or EXPERIMENT


def experiment_id(client, name: str | None = None) -> str:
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
