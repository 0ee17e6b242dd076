"""What a training stage reports of its trainer's history (`rl.trainer.PpoTrainer.history`)."""

from __future__ import annotations

from collections.abc import Sequence

# Per-iteration wall-clock metrics of the trainer: they go to MLflow only, since a stage's DVC metrics file must be
# the same on a re-run with the same seed.
TIMING_KEYS = ("steps_per_s", "rollout_s", "update_s")
COUNTERS = ("iteration", "total_steps")  # reported on their own, not as `train/...`


def final_train_metrics(history: Sequence[dict[str, float]], timing: bool = False) -> dict[str, float]:
    """The last iteration's metrics as `train/<key>`, without the counters, and without the wall-clock times
    unless `timing` (for MLflow, never for a DVC metrics file)."""
    skip = COUNTERS if timing else (*COUNTERS, *TIMING_KEYS)
    return {f"train/{k}": v for k, v in history[-1].items() if k not in skip}
