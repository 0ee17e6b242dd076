"""Runs on the server beyond a stage's own: the parent run of a pipeline execution, and runs whose process died.

Stage runs carry their host and process, so a later start can tell a killed run (never ended) from a live one.
"""

from __future__ import annotations

import os
import socket
from typing import Any

from uniexo import provenance
from uniexo.execution import process_alive


def _process_tags(pid: int, start: str | None) -> dict[str, str]:
    return {"uniexo.host": socket.gethostname(), "uniexo.pid": str(pid), "uniexo.pid_start": str(start)}


def _parent_run(client, exp_id: str, execution: dict[str, Any], start_ms: int) -> str:
    """The execution's parent run (found by its tag), created by the execution's first stage."""
    key = execution["key"]
    found = client.search_runs(
        [exp_id], filter_string=f"tags.`uniexo.execution` = '{key}' and tags.`uniexo.kind` = 'execution'", max_results=1
    )
    if found:
        client.update_run(found[0].info.run_id, status="RUNNING")
        return found[0].info.run_id
    tags = {
        "uniexo.kind": "execution",
        "uniexo.execution": key,
        "mlflow.runName": execution["name"],
        "mlflow.source.git.commit": provenance.describe(),
    }
    if execution.get("pid"):
        tags.update(_process_tags(execution["pid"], execution.get("pid_start")))
    if os.environ.get("DVC_EXP_NAME"):
        tags["dvc.exp_name"] = os.environ["DVC_EXP_NAME"]
    return client.create_run(exp_id, start_time=start_ms, tags=tags, run_name=execution["name"]).info.run_id


def fail_dead_runs(client, exp_id: str) -> list[str]:
    """Mark FAILED the RUNNING runs of this host whose process is gone (killed: it never ended its run)."""
    host = socket.gethostname()
    stale = []
    for run in client.search_runs(
        [exp_id], filter_string=f"attributes.status = 'RUNNING' and tags.`uniexo.host` = '{host}'", max_results=1000
    ):
        tags = run.data.tags
        pid = tags.get("uniexo.pid", "")
        start = tags.get("uniexo.pid_start")
        if pid.isdigit() and not process_alive(int(pid), None if start in (None, "None") else start):
            client.set_tag(
                run.info.run_id, "uniexo.failed_reason", f"process {pid} ended without closing the run (killed?)"
            )
            client.set_terminated(run.info.run_id, "FAILED")
            stale.append(run.info.run_id)
    return stale
