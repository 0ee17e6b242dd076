"""What a training stage writes of its trainer's last iteration."""

from __future__ import annotations

from uniexo.training.metrics import TIMING_KEYS, final_train_metrics


def test_the_last_iteration_without_counters_and_wall_clock_times():
    history = [
        {"iteration": 0, "loss": 9.0},
        {"iteration": 1, "total_steps": 32, "loss": 1.5, "reward/x": 0.25, **{k: 7.0 for k in TIMING_KEYS}},
    ]
    assert final_train_metrics(history) == {"train/loss": 1.5, "train/reward/x": 0.25}
    with_timing = final_train_metrics(history, timing=True)  # the MLflow view keeps the wall-clock times
    assert with_timing == {"train/loss": 1.5, "train/reward/x": 0.25, **{f"train/{k}": 7.0 for k in TIMING_KEYS}}
