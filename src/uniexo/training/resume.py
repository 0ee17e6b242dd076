"""Resuming a training stage: its run's identity (`rl.resume`) from the params that shape what it learns."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from uniexo.rl.config import TrainConfig
from uniexo.rl.resume import resume_or_start as resume_run
from uniexo.rl.resume import run_identity
from uniexo.sections.env import EnvConfig


def resume_or_start(
    trainer,
    state_dir: Path,
    run: str,
    section: TrainConfig,
    env: EnvConfig,
    seed: int,
    inputs: Sequence[Path],
    log: Callable[[str], None],
    code: str | None = None,
) -> Path:
    """`state_dir`, after resuming `trainer` from its last state there when `section.resume` asks for it and the
    state is this run's: the same run name, params `section`, `env` params, seed, `inputs`, code (`code`: the
    stage's own fingerprint, `pipeline.dvcfile.code_fingerprint`) and library versions. A fresh run moves an old
    state aside (`rl.resume`), so that a later `resume: true` cannot pick it up."""
    identity = run_identity({"stage": run, "section": section, "env": env, "seed": seed}, inputs, code=code)
    return resume_run(trainer, state_dir, section.resume, identity, log)
