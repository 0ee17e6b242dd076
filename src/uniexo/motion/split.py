"""Train/test split per skill (paper Table I: about 9:1), with a similar spread in both sets.

Within a skill, clips are ordered by their heading change and then their length, cut into
consecutive groups of ~1/test_fraction clips, and one clip of each group (chosen with the seed)
goes to the test set: both sets then cover the same range of directions and lengths.
"""

from __future__ import annotations

import numpy as np


def split_clips(
    skills: list[str], heading_change: list[float], duration: list[float], test_fraction: float, seed: int
) -> list[str]:
    """Return "train" / "test" for each clip."""
    if not 0.0 <= test_fraction < 1.0:
        raise ValueError(f"test_fraction must be in [0, 1), got {test_fraction}")
    rng = np.random.default_rng(seed)
    out = ["train"] * len(skills)
    if test_fraction == 0.0:
        return out
    group = max(2, int(round(1.0 / test_fraction)))
    for skill in sorted(set(skills)):
        idx = [i for i, s in enumerate(skills) if s == skill]
        if len(idx) < 2:
            continue  # a single clip stays in training
        idx.sort(key=lambda i: (round(heading_change[i] / 15.0), duration[i], i))
        n_groups = max(1, int(round(len(idx) / group)))
        for chunk in np.array_split(np.array(idx), n_groups):
            out[int(rng.choice(chunk))] = "test"
    return out


def split_with_validation(
    skills: list[str],
    heading_change: list[float],
    duration: list[float],
    test_fraction: float,
    validation_fraction: float,
    seed: int,
) -> list[str]:
    """Return "train" / "validation" / "test" for each clip: the test clips first (`split_clips`, `seed`), then
    the validation clips carved from each skill's remaining clips the same way (`seed + 1`)."""
    out = split_clips(skills, heading_change, duration, test_fraction, seed)
    train = [i for i, s in enumerate(out) if s == "train"]
    carved = split_clips(
        [skills[i] for i in train],
        [heading_change[i] for i in train],
        [duration[i] for i in train],
        validation_fraction,
        seed + 1,
    )
    for i, s in zip(train, carved):
        out[i] = "validation" if s == "test" else "train"
    return out
