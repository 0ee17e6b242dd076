"""What every stage entry point shares: config loading, MLflow run, clean error exit."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uniexo.errors import InputError


def stage_main(name: str, body: "Callable[[Any, Any], None]", params: str | Path = "params.yaml") -> None:
    """Run `body(cfg, run)` as DVC stage `name`; bad input exits 2 with one clear line."""
    from uniexo.config import load_config
    from uniexo.tracking import StageRun

    t0 = time.perf_counter()
    try:
        cfg = load_config(params)
        section = getattr(cfg, name.split("@")[0], None)
        with StageRun(name, params={"profile": cfg.profile, "seed": cfg.seed, name: section}, profile=cfg.profile) as run:
            body(cfg, run)
            run.log_metrics({"stage_seconds": time.perf_counter() - t0})
    except InputError as exc:
        print(f"uniexo {name}: error: {exc}", file=sys.stderr)
        sys.exit(2)
    print(f"uniexo {name}: done in {time.perf_counter() - t0:.1f} s")


def log(stage: str, message: str) -> None:
    print(f"[{stage}] {message}", flush=True)
