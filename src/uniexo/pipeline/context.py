"""What a stage body receives: one object, so foreach stages (`train_expert@walk`) need no special case.

Bodies read their params as `ctx.section.<key>` (or `ctx.cfg.<section>.<key>` for another
section, `ctx.cfg.seed`): `tests/pipeline/test_dvc_yaml.py` reads those accesses and checks them
against the `params` that `dvc.yaml` lists for the stage, so a key a stage reads is always one
DVC watches, and a key it ignores (e.g. `retarget.workers`) never re-runs it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from uniexo.tracking import StageRun


@dataclass
class StageContext:
    stage: str  # DVC stage name as dvc shows it, e.g. "train_expert@walk" or "data"
    name: str  # "train_expert"
    item: str | None  # the foreach item ("walk", "2"), None for plain stages
    cfg: Any  # the typed params of the sections the stage reads (`uniexo.config.config_class`)
    section: Any  # getattr(cfg, name) or None
    run: StageRun  # the MLflow run: log_params / log_metrics(step=) / log_artifact / set_tags

    def log(self, message: str) -> None:
        """One progress line, flushed so `dvc repro` shows it as it happens."""
        print(f"[{self.stage}] {message}", flush=True)
