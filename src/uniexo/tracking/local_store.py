"""The local sqlite store, checked before MLflow connects to it.

MLflow retries a database it cannot open ten times with growing sleeps (about 100 s per process, so half an hour
per smoke repro) before the stage falls back to `.mlflow-pending/`. These checks take milliseconds and say what is
wrong: the folder is missing, not a folder, or not writable, or the database file is read-only.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


class TrackingStoreError(RuntimeError):
    """The tracking store cannot be used; the message names the path and what is wrong with it."""


def sqlite_path(uri: str) -> Path | None:
    """The database file a `sqlite:` URI opens (relative paths from the working folder, as SQLite reads them);
    None for other URIs, an in-memory database or a SQLite `file:` URI (its options are SQLite's to read)."""
    if not uri.startswith("sqlite:"):
        return None
    from sqlalchemy.engine import make_url  # lazy: as mlflow, which parses the URI the same way

    database = make_url(uri).database
    if not database or database == ":memory:" or database.startswith("file:"):
        return None
    return Path(database)


def check_sqlite_store(uri: str) -> None:
    """Raise `TrackingStoreError` if the sqlite database of `uri` cannot be created or written; other URIs pass."""
    path = sqlite_path(uri)
    if path is None:
        return
    folder = path.parent
    if not folder.is_dir():
        blocker = next((p for p in (folder, *folder.parents) if p.exists()), None)
        if blocker is not None and not blocker.is_dir():
            raise TrackingStoreError(f"{blocker} is a file, not a folder")
        raise TrackingStoreError(f"its folder {folder} does not exist (create it first)")
    if path.is_dir():
        raise TrackingStoreError(f"{path} is a folder, not a database file")
    # SQLite writes its journal beside the database, so the folder must take new files even when the file exists.
    if not os.access(folder, os.W_OK | os.X_OK):
        raise TrackingStoreError(f"its folder {folder} is not writable")
    # os.access reads permission bits, which root passes: a root-squashed share or procfs refuses only the file itself.
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        why = err.strerror or err
        raise TrackingStoreError(f"its folder {folder} is not writable (creating a file there failed: {why})") from err
    if path.exists():
        if not os.access(path, os.W_OK):
            raise TrackingStoreError(f"the database {path} is read-only")
        try:
            with open(path, "r+b"):
                pass
        except OSError as err:
            why = err.strerror or err
            raise TrackingStoreError(f"the database {path} cannot be opened for writing ({why})") from err
