"""The sqlite store is checked before MLflow opens it: an unusable one costs milliseconds, not ~100 s of retries.

The machine runs tests as root, which passes every permission bit: a read-only folder or file is simulated through
`os.access`, and the real refusal is `/proc`, a folder that takes no new file even from root (as a read-only mount).
"""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path

import pytest

from tests.test_tracking import STAGE, run_py
from uniexo.tracking import TrackingStoreError, check_sqlite_store, local_store, pending, tracking_client
from uniexo.tracking.local_store import sqlite_path

REFUSES_FILES = Path("/proc")  # procfs: no new files at its top, root included
REAL_ACCESS = os.access


def refuse_writes_to(monkeypatch, denied: Path) -> None:
    """`os.access` as a non-root user sees `denied` with its write bits off (one denied path at a time)."""

    def access(path, mode, *a, **k):
        if Path(path) == denied and mode & os.W_OK:
            return False
        return REAL_ACCESS(path, mode, *a, **k)

    monkeypatch.setattr(local_store.os, "access", access)


@pytest.mark.parametrize(
    ("uri", "path"),
    [
        ("sqlite:///mlflow.db", Path("mlflow.db")),
        ("sqlite:////srv/runs/mlflow.db", Path("/srv/runs/mlflow.db")),
        ("sqlite://", None),
        ("sqlite:///:memory:", None),
        ("http://127.0.0.1:5000", None),
        ("postgresql://u@host/db", None),
    ],
)
def test_the_database_file_of_a_uri(uri, path):
    assert sqlite_path(uri) == path


def test_a_usable_store_passes_and_leaves_no_probe(tmp_path):
    check_sqlite_store(f"sqlite:///{tmp_path / 'mlflow.db'}")  # not there yet: MLflow creates it
    (tmp_path / "mlflow.db").write_bytes(b"")
    check_sqlite_store(f"sqlite:///{tmp_path / 'mlflow.db'}")
    check_sqlite_store("http://127.0.0.1:1")  # not a file: the HTTP client's own short retries apply
    assert [p.name for p in tmp_path.iterdir()] == ["mlflow.db"]


@pytest.mark.parametrize(
    ("where", "expected"),
    [
        ("missing/mlflow.db", "its folder {tmp}/missing does not exist"),
        ("afile/sub/mlflow.db", "{tmp}/afile is a file, not a folder"),
        ("afile/mlflow.db", "{tmp}/afile is a file, not a folder"),
        ("adir", "{tmp}/adir is a folder, not a database file"),
    ],
)
def test_a_missing_folder_or_a_file_in_its_place_is_named(tmp_path, where, expected):
    (tmp_path / "afile").write_text("not a folder\n")
    (tmp_path / "adir").mkdir()
    with pytest.raises(TrackingStoreError) as err:
        check_sqlite_store(f"sqlite:///{tmp_path / where}")
    assert str(err.value).startswith(expected.format(tmp=tmp_path))


def test_a_read_only_folder_or_database_is_refused(tmp_path, monkeypatch):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    refuse_writes_to(monkeypatch, tmp_path)
    with pytest.raises(TrackingStoreError, match=re.escape(f"its folder {tmp_path} is not writable")):
        check_sqlite_store(uri)
    (tmp_path / "mlflow.db").write_bytes(b"")
    refuse_writes_to(monkeypatch, tmp_path / "mlflow.db")
    with pytest.raises(TrackingStoreError, match=re.escape(f"the database {tmp_path / 'mlflow.db'} is read-only")):
        check_sqlite_store(uri)


@pytest.mark.skipif(not REFUSES_FILES.is_dir(), reason="no /proc on this system")
def test_a_folder_that_refuses_new_files_is_refused_though_access_says_writable():
    with pytest.raises(TrackingStoreError, match="its folder /proc is not writable"):
        check_sqlite_store("sqlite:////proc/mlflow.db")


def test_the_check_runs_before_mlflow_connects(tmp_path, monkeypatch):
    import mlflow.tracking

    def connect(*a, **k):
        raise AssertionError("MLflow was asked to connect")

    monkeypatch.setattr(mlflow.tracking, "MlflowClient", connect)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'missing' / 'mlflow.db'}")
    with pytest.raises(TrackingStoreError, match="does not exist"):
        tracking_client()
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    monkeypatch.setenv("MLFLOW_REGISTRY_URI", f"sqlite:///{tmp_path / 'afile' / 'registry.db'}")
    (tmp_path / "afile").write_text("not a folder\n")
    with pytest.raises(TrackingStoreError, match="is a file, not a folder"):  # a registry of its own: checked too
        tracking_client()
    monkeypatch.delenv("MLFLOW_REGISTRY_URI")
    with pytest.raises(AssertionError, match="asked to connect"):  # a usable store does reach MLflow
        tracking_client()


@pytest.mark.skipif(not REFUSES_FILES.is_dir(), reason="no /proc on this system")
def test_a_stage_on_an_unusable_store_falls_back_in_seconds_with_one_line(tmp_path):
    """Was: about 100 s of SQLAlchemy retries per stage before the run went to `.mlflow-pending/`."""
    uri = "sqlite:////proc/mlflow.db"
    start = time.monotonic()
    res = run_py(tmp_path, STAGE, uri)
    assert time.monotonic() - start < 15, res.stderr
    assert res.returncode == 0 and "stage done" in res.stdout, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr  # no retry warnings, no traceback
    assert f"MLflow tracking at {uri} failed (TrackingStoreError: its folder /proc is not writable" in lines[0]
    assert "once the store is fixed" in lines[0]
    (journal,) = pending(tmp_path)
    assert json.loads(journal.read_text())["status"] == "FINISHED"
