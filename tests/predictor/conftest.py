"""Synthetic gait rollouts for the predictor tests: sinusoidal hips half a cycle apart, stance = hip extending."""

from __future__ import annotations

import numpy as np
import pytest


def gait_rollout(rid: int = 0, steps: int = 300, hz: float = 1.0, skill="walk", split="train", lag: float = 0.5):
    from uniexo.predictor.rollouts import Rollout

    t = np.arange(steps) / 100.0
    ph = 2 * np.pi * hz * t[:, None] + np.array([0.0, 2 * np.pi * lag])[None, :]
    angle = 0.4 * np.sin(ph)
    velocity = 0.4 * 2 * np.pi * hz * np.cos(ph)
    moment = 30.0 * np.sin(ph + 1.0)
    contact = np.cos(ph) < 0.2  # ~55 % stance, while the hip extends
    labels = np.array([skill] * steps) if isinstance(skill, str) else np.asarray(skill)
    return Rollout(
        rollout=rid,
        item=f"clip_{rid}",
        source="clip",
        split=split,
        terminated=False,
        skill=labels,
        angle=angle,
        velocity=velocity,
        moment=moment,
        contact=contact,
        phase=np.full((steps, 2), np.nan),
    )


@pytest.fixture
def rollout():
    return gait_rollout()
