"""Writing a run's params, metrics and dataset inputs: in chunks the server accepts, as values MLflow stores.

A stage run and a re-logged journal both write through these, so a replayed run matches a live one.
"""

from __future__ import annotations

import json
import math
from typing import Any


def _log_inputs(client, run_id: str, inputs: list[dict[str, str]]) -> None:
    from mlflow.entities import Dataset, DatasetInput, InputTag  # lazy: mlflow is slow to import

    client.log_inputs(
        run_id, [DatasetInput(Dataset(**d), tags=[InputTag("mlflow.data.context", "dvc dep")]) for d in inputs]
    )


def _log_params(client, run_id: str, params: dict[str, str]) -> None:
    from mlflow.entities import Param  # lazy: mlflow is slow to import

    items = [Param(k, v[:6000]) for k, v in params.items()]
    for i in range(0, len(items), 100):
        client.log_batch(run_id, params=items[i : i + 100])


def _log_metrics(client, run_id: str, rows: list[tuple[str, float, int, int]]) -> None:
    from mlflow.entities import Metric  # lazy: mlflow is slow to import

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
