"""What every stage entry point shares: config loading, the MLflow run, a clean error exit."""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from uniexo.artifacts import stage_timing
from uniexo.config import load_config
from uniexo.errors import InputError, NonFiniteError, TimeBudgetReached
from uniexo.execution import current_execution
from uniexo.io import remove_stale_temps, write_json
from uniexo.pipeline.context import StageContext
from uniexo.pipeline.dvcfile import artifact_deps, params_sections, stage_outputs
from uniexo.pipeline.plan import start_line
from uniexo.tracking import StageRun

EXIT_TIME_BUDGET = 3  # a training stage stopped at its max_minutes, state saved (exit 2: bad input, 1: failure)


def stage_main(name: str, body: Callable[[StageContext], None], params: str | Path = "params.yaml") -> None:
    """Run `body(ctx)` as DVC stage `name` (item from `sys.argv[1]`); bad input exits 2 with one line."""
    item = sys.argv[1] if len(sys.argv) > 1 else None
    stage = f"{name}@{item}" if item is not None else name
    t0 = time.perf_counter()
    try:
        removed = [t for out in stage_outputs(stage) for t in remove_stale_temps(out)]
        if removed:  # a killed earlier run's half-written outputs (gigabytes for a DAgger round at paper sizes)
            print(f"[{stage}] removed {len(removed)} temp folder(s) a killed run left: {removed[0]} ...", flush=True)
        cfg = load_config(params, sections=params_sections(stage))  # only what it reads: see uniexo.sections
        for out in stage_outputs(stage) or ["artifacts/.", "reports/."]:  # before the work, not after hours of it
            check_writable(Path(out).parent, field="outs")
        print(f"uniexo {start_line(name, item, cfg)}", flush=True)
        section = getattr(cfg, name, None)
        logged = {"profile": cfg.profile, "seed": cfg.seed, **({name: section} if section is not None else {})}
        with StageRun(stage, params=logged, profile=cfg.profile) as run:
            run.log_inputs(artifact_deps(stage))
            body(StageContext(stage=stage, name=name, item=item, cfg=cfg, section=section, run=run))
            seconds = time.perf_counter() - t0
            run.log_metrics({"stage_seconds": seconds})
            record_timing(stage, seconds)
    except InputError as exc:
        print(f"uniexo {stage}: error: {exc}", file=sys.stderr)
        sys.exit(2)
    except NonFiniteError as exc:
        print(f"uniexo {stage}: error: {exc}", file=sys.stderr)
        sys.exit(1)
    except OSError as exc:  # a full disk, a folder made read-only meanwhile: one line, not a traceback
        print(f"uniexo {stage}: error: {exc}", file=sys.stderr)
        sys.exit(1)
    except TimeBudgetReached as exc:  # not a result: no outputs, DVC keeps the stage out of date
        print(f"uniexo {stage}: stopped: {exc}", file=sys.stderr)
        sys.exit(EXIT_TIME_BUDGET)
    url = run.dashboard_url()
    print(
        f"uniexo {stage}: done in {time.perf_counter() - t0:.1f} s"
        + (f"; runs of this execution: {url}" if url else "")
    )


def record_timing(stage: str, seconds: float, root: str | Path = ".") -> Path:
    """Note how long `stage` took and in which execution (one `dvc repro`), for `uniexo summary`."""
    execution = current_execution()
    path = Path(root) / stage_timing(stage)
    record = {"stage": stage, "seconds": seconds, "finished": time.time(), "execution": execution and execution.key}
    write_json(path, record)
    return path


def check_writable(folder: Path, field: str = "--out") -> None:
    """Fail before the work, not after it: files must be creatable in `folder` (or its nearest existing parent)."""

    probe = Path(folder).absolute()
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(folder, f"cannot be created: {probe} is a file, not a folder", field=field)
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        raise InputError(folder, f"not writable: cannot create files in {probe} ({exc.strerror})", field=field) from exc
