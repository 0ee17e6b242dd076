"""Per-leg input windows and targets of the predictor, assembled with the controller's own `build_windows`.

Every step of a rollout gets a window: the first N - 1 steps (N = 30, 300 ms) see the rollout's first
sample repeated before it ("edge" padding, `WINDOW_PADDING`): the person was still before the record
began, as near enough at an episode start. Row (t, j) is leg j's window at step t (that leg first) and
its target is leg j's normalised moment at t; the two legs of every step are separate samples of the one
shared-weight network.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uniexo.policies.exo_controller import ExoControllerConfig, build_windows
from uniexo.predictor.augment import randomize
from uniexo.predictor.config import RandomizationConfig
from uniexo.predictor.rollouts import Rollout

WINDOW_PADDING = "edge"


def padded_windows(angle: np.ndarray, velocity: np.ndarray, cfg: ExoControllerConfig) -> np.ndarray:
    """(T, 2) angle and velocity -> (T, 2, 122): one window per step, the start padded with the first sample."""
    pad = ((cfg.window_samples - 1, 0), (0, 0))
    return build_windows(np.pad(angle, pad, mode="edge"), np.pad(velocity, pad, mode="edge"), cfg)


def rollout_windows(
    rollout: Rollout,
    cfg: ExoControllerConfig,
    randomization: RandomizationConfig | None = None,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """(T, 2, 122) windows of one rollout; with `randomization`, leg j's from its own randomized variant."""
    if randomization is None:
        return padded_windows(rollout.angle, rollout.velocity, cfg)
    if rng is None:
        raise ValueError("randomized windows need a seeded rng")
    variants = randomize(rollout.angle, rollout.velocity, rollout.contact, randomization, rng)
    return np.stack([padded_windows(a, v, cfg)[:, j] for j, (a, v) in enumerate(variants)], axis=1)


@dataclass
class WindowSet:
    """Flat samples over rollouts, steps and legs (row order: rollout, step, leg)."""

    x: np.ndarray  # (N, 122) float32
    y: np.ndarray  # (N,) float32 normalised target
    skill: np.ndarray  # (N,) str label of the step
    rollout: np.ndarray  # (N,) int position of the rollout in the input list
    leg: np.ndarray  # (N,) int 0 = l, 1 = r

    def __len__(self) -> int:
        return len(self.y)


def window_set(
    rollouts: list[Rollout],
    targets: list[np.ndarray],
    cfg: ExoControllerConfig,
    randomization: RandomizationConfig | None = None,
    rng: np.random.Generator | None = None,
) -> WindowSet:
    """All windows of `rollouts` with their (T, 2) `targets`; randomized afresh when `randomization` is given."""
    xs = [rollout_windows(r, cfg, randomization, rng).reshape(-1, cfg.input_dim) for r in rollouts]
    return WindowSet(
        x=np.concatenate(xs).astype(np.float32),
        y=np.concatenate([np.asarray(t, dtype=np.float32).reshape(-1) for t in targets]),
        skill=np.concatenate([np.repeat(np.asarray(r.skill, dtype=str), 2) for r in rollouts]),
        rollout=np.concatenate([np.full(2 * r.steps, k) for k, r in enumerate(rollouts)]),
        leg=np.concatenate([np.tile([0, 1], r.steps) for r in rollouts]),
    )
