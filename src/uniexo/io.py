"""Atomic writes: a failed stage must leave no half-written artifact behind.

A write goes to a sibling temp folder ``.<name>.pid<PID>-<host tag>.<random>.tmp``, renamed into
place on success. A killed writer (SIGKILL, power loss) cannot remove its folder, so the next
write into the same folder removes the leftovers of writers that are gone: the pid in the name no
longer runs on this host (or was reused by a later process), or, for a folder without a pid
(written before it was recorded) or from another host, it is older than `STALE_AGE_S`. A
concurrent writer's live folder is never touched.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import socket
import tempfile
import time
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from uniexo.errors import InputError

STALE_AGE_S = 24 * 3600.0  # a pid-less temp folder this old belongs to no running write
_TEMP_WITH_PID = re.compile(r"\..+\.pid(\d+)-([0-9a-f]{8})\.[A-Za-z0-9_]+\.tmp")


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling path; rename it onto `path` only if the block succeeds.

    Works for files and directories (whatever the block creates at the temporary path).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(path)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.pid{os.getpid()}-{_host_tag()}.", suffix=".tmp", dir=path.parent))
    target = tmp / path.name
    moved: Path | None = None
    try:
        yield target
        if not target.exists():
            raise FileNotFoundError(f"atomic write of {path} produced nothing at {target}")
        if path.is_dir() and not path.is_symlink():
            # a folder cannot be renamed over a non-empty one: the old one moves into the temp folder first (a kill
            # between the two renames leaves it there, whole, until the stale-temp cleanup)
            moved = tmp / f"{path.name}.old"
            os.replace(path, moved)
        os.replace(target, path)  # a file is renamed over the old one: at every moment one of the two is there
        moved = None
    except BaseException as e:
        if moved is not None and moved.exists() and not path.exists():
            os.replace(moved, path)  # the new folder did not arrive: the old one goes back
        if isinstance(e, OSError) and e.errno == errno.ENOSPC:
            raise OSError(
                errno.ENOSPC,
                f"no space left on the device while writing {path} (nothing was written; "
                f"free space under {path.parent} and run the stage again)",
            ) from e
        raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def remove_stale_temps(path: str | Path, now: float | None = None) -> list[Path]:
    """Remove the temp folders killed writers left beside `path`; return what was removed.

    Folders with this host's pid go whatever file they were for (writers of unique names, such as pending
    MLflow journals, never write the same name twice); pid-less ones only for `path`'s own name.
    """
    path = Path(path)
    legacy = re.compile(rf"\.{re.escape(path.name)}\.[A-Za-z0-9_]+\.tmp")
    now = time.time() if now is None else now
    removed = []
    try:
        siblings = list(path.parent.iterdir())
    except FileNotFoundError:
        return removed
    for tmp in siblings:
        m = _TEMP_WITH_PID.fullmatch(tmp.name)
        if not (m or legacy.fullmatch(tmp.name)) or not tmp.is_dir() or tmp.is_symlink():
            continue
        try:
            made = tmp.stat().st_mtime
        except FileNotFoundError:  # its writer finished meanwhile
            continue
        if m and m.group(2) == _host_tag():
            stale = not _writer_alive(int(m.group(1)), made)
        else:  # no pid, or another host's (a shared or container-mounted folder): its pid means nothing here
            stale = now - made > STALE_AGE_S
        if stale:
            shutil.rmtree(tmp, ignore_errors=True)
            removed.append(tmp)
    return removed


def _host_tag() -> str:
    """8 hex digits naming this host (and container), so pids are only judged where they live."""
    return f"{zlib.crc32(socket.gethostname().encode()):08x}"


def _writer_alive(pid: int, made: float) -> bool:
    """Whether process `pid` runs and could have made a folder last changed at `made`.

    A process started after that time is a reused pid, not the writer (Linux: /proc start time).
    """
    if pid == os.getpid():
        return True
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: running
        pass
    started = _process_start_time(pid)
    return started is None or started <= made + 1.0


def _process_start_time(pid: int) -> float | None:
    """Wall-clock start time of `pid` from /proc, or None where /proc is not available."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        btime = next(
            float(line.split()[1]) for line in Path("/proc/stat").read_text().splitlines() if line.startswith("btime ")
        )
        ticks = float(stat.rsplit(")", 1)[1].split()[19])  # field 22 (starttime), after "pid (comm)"
        return btime + ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, StopIteration, IndexError, ValueError):
        return None


def read_checkpoint(path: str | Path, device: "Any" = "cpu", what: str = "checkpoint") -> Any:
    """`torch.load` with `weights_only=True`: tensors and plain data (dicts, lists, tuples, strings, numbers) only.

    A pickle that names any other object (a crafted file would run its code on load) is refused with an error
    naming the file; so are a truncated or foreign file and a missing one. Every checkpoint the pipeline writes
    holds plain data only, so each of its loads goes through here."""
    import pickle  # lazy: with torch, which imports both anyway; ~5 ms every stage's import of io need not pay
    import zipfile  # lazy: as pickle

    import torch  # lazy: torch is slow to import and every stage imports uniexo.io

    path = Path(path)
    if not path.is_file():
        raise InputError(path, f"{what} not found (was the stage that writes it run?)")
    try:
        return torch.load(path, map_location=device, weights_only=True)
    except pickle.UnpicklingError as e:
        first = str(e).strip().splitlines()[-1] if str(e).strip() else type(e).__name__
        raise InputError(
            path,
            f"refused to load this {what}: it holds objects other than tensors and plain data, "
            f"which loading would run as code ({first[:200]})",
        ) from None
    except (RuntimeError, EOFError, zipfile.BadZipFile, OSError, ValueError) as e:
        raise InputError(path, f"not a readable {what} (truncated or not written by torch.save): {e}") from None


def read_table(path: str | Path, what: str = "table") -> "Any":
    """`pyarrow.parquet.read_table`, with an error naming the file when it is missing or not Parquet."""
    import pyarrow as pa  # lazy: pyarrow is slow to import and every stage imports uniexo.io
    import pyarrow.parquet as pq  # lazy: as pyarrow

    path = Path(path)
    if not path.exists():
        raise InputError(path, f"{what} not found (run the stage that writes it: `dvc repro`)")
    try:
        return pq.read_table(path)
    except (pa.ArrowException, OSError) as e:
        raise InputError(path, f"not a readable Parquet {what} ({type(e).__name__}: {e})") from None


def write_json(path: str | Path, data: Any) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(value: Any) -> Any:
    import numpy as np  # lazy: numpy (~120 ms) is not on the import path of uniexo.config / pipeline.common

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot serialise {type(value).__name__} to JSON")


def write_parquet(path: str | Path, table: "Any", metadata: dict[str, str] | None = None) -> None:
    """Write a pyarrow Table atomically, merging `metadata` into its schema metadata."""
    import pyarrow.parquet as pq  # lazy: pyarrow is slow to import and every stage imports uniexo.io

    if metadata:
        merged = dict(table.schema.metadata or {})
        merged.update({k.encode(): v.encode() for k, v in metadata.items()})
        table = table.replace_schema_metadata(merged)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")
