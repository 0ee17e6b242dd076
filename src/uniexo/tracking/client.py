"""The tracking server: where it is, a client that gives up fast, and one line for why a call failed.

Every other module reaches MLflow through `tracking_client`, so a dead server or an unusable sqlite file costs
seconds and its failure is reported in words a user can act on, not MLflow's whole URL dump.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from uniexo.tracking.local_store import check_sqlite_store


def tracking_uri(root: Path | None = None) -> str:
    uri = os.environ.get("MLFLOW_TRACKING_URI")
    if uri:
        return uri
    root = root or Path.cwd()
    return f"sqlite:///{(root / 'mlflow.db').resolve()}"


def tracking_client(root: Path | None = None):
    # A dead server should cost seconds, not minutes of retries: keep MLflow's HTTP retries short
    # unless the user chose otherwise.
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "2")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR", "1")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", "10")
    uri = tracking_uri(root)
    # And an unusable sqlite file should cost milliseconds, not SQLAlchemy's ~100 s (the registry's too, if its own).
    for store in dict.fromkeys([uri, os.environ.get("MLFLOW_REGISTRY_URI") or uri]):
        check_sqlite_store(store)
    from mlflow.tracking import MlflowClient  # lazy: mlflow is slow to import

    return MlflowClient(tracking_uri=uri)


def _now_ms() -> int:
    """Now, in the milliseconds MLflow stamps runs, metrics and views with."""
    return int(time.time() * 1000)


_CAUSES = (  # what MLflow's long exception texts boil down to, first match wins
    ("Connection refused", "connection refused"),
    ("too many 500 error responses", "the server answered HTTP 500: is its database or artifact store down?"),
    ("timed out", "timed out"),
    ("Name or service not known", "host name not found"),
    ("Max retries exceeded", "no answer after retries"),
)


def describe_error(exc: BaseException) -> str:
    """One short line for an exception: its type and the root cause, not MLflow's whole URL dump."""
    text = str(exc)
    for marker, cause in _CAUSES:
        if marker in text:
            return f"{type(exc).__name__}: {cause}"
    first = text.splitlines()[0] if text else ""
    return f"{type(exc).__name__}: {first[:200]}" if first else type(exc).__name__
