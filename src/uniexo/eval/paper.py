"""The paper's published numbers, printed beside ours in the report (never used to compute anything).

Table II (human policies, %/mm), Table III (exoskeleton, W / %), the push robustness points of the
text, the stitched-sequence no-fall rate and the stance fractions of the gait figure, as the paper
states them (../shared/paper, "Results").
"""

from __future__ import annotations

# Table II: skill -> (Track. %, Upright %, Cov. %, MPJPE mm) per stage; "mean" is the paper's bold row.
TABLE_II: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "experts": {
        "walk": (95.8, 93.8, 97.8, 28.9),
        "turn": (96.0, 94.8, 99.1, 24.7),
        "backward": (99.9, 99.8, 100.0, 26.3),
        "run": (100.0, 93.8, 100.0, 29.0),
        "mean": (97.9, 95.5, 99.2, 27.2),
    },
    "distilled": {
        "walk": (87.7, 85.1, 93.5, 34.3),
        "turn": (64.4, 64.6, 87.3, 39.5),
        "backward": (89.1, 76.4, 93.4, 40.0),
        "run": (96.1, 97.7, 96.3, 33.4),
        "mean": (84.3, 81.0, 92.6, 36.8),
    },
    "unified": {
        "walk": (93.2, 94.7, 94.2, 29.2),
        "turn": (99.7, 99.7, 99.5, 30.7),
        "backward": (92.1, 94.7, 83.4, 31.0),
        "run": (93.8, 98.9, 95.9, 33.2),
        "mean": (94.7, 97.0, 93.2, 31.0),
    },
}

# Table III: skill -> {stage: (P+ W, P- W, eta+ %)}, stage1 = predictor, stage2 = co-adapted.
TABLE_III: dict[str, dict[str, tuple[float, float, float]]] = {
    "walk": {"stage1": (7.0, 1.4, 82.9), "stage2": (6.0, 0.4, 94.4)},
    "turn": {"stage1": (3.4, 0.9, 79.7), "stage2": (3.3, 0.2, 95.3)},
    "backward": {"stage1": (3.3, 2.5, 57.1), "stage2": (3.7, 0.8, 82.3)},
    "run": {"stage1": (9.3, 2.1, 81.8), "stage2": (11.3, 0.7, 94.0)},
}

# "Robustness to perturbation": upright % at 0 and 40 N s.
PUSH_UPRIGHT: dict[str, dict[str, float]] = {
    "experts": {"0": 96.9, "40": 43.9},
    "distilled": {"0": 81.9, "40": 41.2},
    "unified": {"0": 97.3, "40": 68.8},
}

NO_FALL_STITCHED = 92.0  # % of stitched multi-skill sequences without a fall
STANCE_FRACTION = {"walk": 0.53, "run": 0.45, "backward": 0.51}  # of the policy's gait cycle
RUN_KNEE_SWING_PEAK_DEG = {"policy": 56.0, "reference": 62.0}
