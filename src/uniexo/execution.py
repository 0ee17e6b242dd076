"""Which pipeline execution (one `dvc repro` / `dvc exp run`) a stage process belongs to.

DVC runs each stage as its own process, so the stages of one execution find each other through
the `dvc` process that started them: the nearest ancestor whose command line is dvc's, named by
its PID and its start time (a PID alone is reused). `UNIEXO_EXECUTION` overrides the key (a
wrapper or CI job that wants one parent across several dvc calls). No local state is kept: the
parent MLflow run is found again by its tag `uniexo.execution`. Linux (/proc) only; elsewhere every
stage run stands alone.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Execution:
    key: str  # "dvc-<pid>-<start ticks>" or $UNIEXO_EXECUTION
    name: str  # the DVC experiment name, else "repro-<start time>"
    pid: int | None  # the dvc process, if any
    pid_start: str | None


def process_start(pid: int) -> str | None:
    """The kernel's start time of `pid` (clock ticks since boot), or None if there is no such process."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]  # field 22; the command name may contain spaces


def process_alive(pid: int, start: str | None) -> bool:
    """Whether `pid` is still the same process (not a later one reusing the number)."""
    now = process_start(pid)
    return now is not None and (start is None or now == start)


def _parent_pid(pid: int) -> int | None:
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return None


def _is_dvc(pid: int) -> bool:
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return False
    names = [os.path.basename(a.decode(errors="replace")) for a in argv[:3]]
    return "dvc" in names or ("-m" in names and "dvc" in names)


def _wall_time(start_ticks: str) -> float:
    boot = next(
        float(line.split()[1]) for line in Path("/proc/stat").read_text().splitlines() if line.startswith("btime")
    )
    return boot + int(start_ticks) / os.sysconf("SC_CLK_TCK")


def current_execution(env: dict[str, str] | None = None) -> Execution | None:
    """The execution this process runs in, or None when it was started by hand (no dvc above it)."""
    env = dict(os.environ if env is None else env)
    exp_name = env.get("DVC_EXP_NAME") or None
    if env.get("UNIEXO_EXECUTION"):
        key = env["UNIEXO_EXECUTION"]
        return Execution(key=key, name=exp_name or key, pid=None, pid_start=None)
    pid = os.getppid()
    while pid and pid > 1:
        if _is_dvc(pid):
            start = process_start(pid)
            if start is None:
                return None
            stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(_wall_time(start)))
            return Execution(key=f"dvc-{pid}-{start}", name=exp_name or f"repro-{stamp}", pid=pid, pid_start=start)
        pid = _parent_pid(pid)
    return None
