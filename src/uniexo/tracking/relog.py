"""`uniexo relog`: replay the pending journals into the tracking server as ordinary runs.

Each journal is claimed before it is replayed, so two relogs at once never log a run twice, and the half-runs a
failure left on the server (the stage's own, or an earlier relog's) are soft-deleted once the replay succeeds.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

from uniexo.tracking.batch import _log_inputs, _log_metrics, _log_params
from uniexo.tracking.client import describe_error, tracking_client, tracking_uri
from uniexo.tracking.experiment import experiment_id
from uniexo.tracking.journal import PENDING_DIR, _rel, pending
from uniexo.tracking.runs import _parent_run


class RelogError(RuntimeError):
    """Re-logging stopped at a journal; those not yet re-logged stay pending."""

    def __init__(self, message: str, relogged: list[str]):
        super().__init__(message)
        self.relogged = relogged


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
            client = client or tracking_client(root)
            exp_id = experiment_id(client, data.get("experiment") or None)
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
                f"re-logging {_rel(path)} to {tracking_uri(root)} failed ({describe_error(exc)}); "
                f"{len(run_ids)} run(s) re-logged, {len(pending(root))} still pending",
                run_ids,
            ) from exc
        claimed.unlink()
        shutil.rmtree(directory / path.stem, ignore_errors=True)
        run_ids.append(rid)
    return run_ids
