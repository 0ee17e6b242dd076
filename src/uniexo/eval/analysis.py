"""What the figures of the unified policy show, from its traced evaluation episodes (plain arrays in, dicts out).

- `gait_summary`: per skill, hip/knee/ankle angles over the right-foot gait cycle of the policy and of the
  reference clips it tracked, stance fractions and the joint-angle peaks (paper Fig. "gait cycle" (a)).
- `muscle_profiles`: activation of the paper's eight muscle groups over the walking cycle (Fig. (b)).
- `latent_projection`: the skill latent projected by linear discriminant analysis (Fig. "z-space").
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from uniexo.eval.metrics import cycle_average, gait_cycles, peak, resample_cycle
from uniexo.model.myoleg import JOINT_NAMES
from uniexo.motion.schema import FPS

GAIT_JOINTS = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
# The paper's muscles (Fig. "gait cycle" (b)), right leg; a group is the mean of its MyoLeg muscles.
MUSCLE_GROUPS: dict[str, tuple[str, ...]] = {
    "GMax": ("glmax1_r", "glmax2_r", "glmax3_r"),
    "Ilio": ("iliacus_r", "psoas_r"),
    "RF": ("recfem_r",),
    "VL": ("vaslat_r",),
    "BFlh": ("bflh_r",),
    "MGas": ("gasmed_r",),
    "Sol": ("soleus_r",),
    "TA": ("tibant_r",),
}


def _stats(q: Sequence[np.ndarray], body: Sequence[np.ndarray]) -> dict:
    """Mean/std over every right-foot cycle of the plotted joints, the cycle count and the mean stance fraction."""
    cols = [JOINT_NAMES.index(j) for j in GAIT_JOINTS]
    rows, stance = [], []
    for qi, bi in zip(q, body):
        cycles, _, st = gait_cycles(bi, FPS)
        stance += st
        rows += [resample_cycle(np.asarray(qi)[:, cols], a, b) for a, b in cycles]
    arr = np.stack(rows) if rows else None
    return {
        "mean_std": (arr.mean(0), arr.std(0)) if arr is not None else None,
        "cycles": len(rows),
        "stance": float(np.mean(stance)) if stance else float("nan"),
    }


def _peaks(mean_std) -> dict[str, dict[str, float]] | None:
    if mean_std is None:
        return None
    out = {}
    for k, joint in enumerate(GAIT_JOINTS):
        value, phase = peak(mean_std[0][:, k])
        out[joint] = {"deg": float(np.rad2deg(value)), "phase_pct": phase}
    return out


def gait_summary(episodes: Sequence[Mapping], references: Sequence[Mapping], skills: Sequence[str]) -> dict[str, dict]:
    """Per skill: cycle mean/std (101, 3) rad of the policy and the reference, cycle counts, stance fractions and
    joint-angle peaks (deg, % of cycle). `episodes`/`references`: {"skill", "q" (T, 28), "body_pos" (T, 7, 3)}."""
    out = {}
    for skill in skills:
        mine = [[e for e in group if e["skill"] == skill] for group in (episodes, references)]
        pol, ref = (_stats([e["q"] for e in g], [e["body_pos"] for e in g]) for g in mine)
        out[skill] = {
            "policy": pol["mean_std"],
            "reference": ref["mean_std"],
            "cycles_policy": pol["cycles"],
            "cycles_reference": ref["cycles"],
            "stance_policy": pol["stance"],
            "stance_reference": ref["stance"],
            "peaks_policy": _peaks(pol["mean_std"]),
            "peaks_reference": _peaks(ref["mean_std"]),
        }
    return out


def muscle_profiles(episodes: Sequence[Mapping], muscle_names: Sequence[str], skill: str = "walk"):
    """(profiles {group: (101,) mean activation or None}, cycles, stance) over the skill's right-foot cycles.

    `episodes`: {"skill", "act" (T, 80), "body_pos"}; `muscle_names`: the 80 activation columns' muscles."""
    idx = {g: [list(muscle_names).index(m) for m in ms] for g, ms in MUSCLE_GROUPS.items()}
    per_cycle: list[np.ndarray] = []
    stance: list[float] = []
    for e in episodes:
        if e["skill"] != skill:
            continue
        cycles, _, st = gait_cycles(e["body_pos"], FPS)
        stance += st
        groups = np.stack([np.asarray(e["act"])[:, cols].mean(1) for cols in idx.values()], 1)
        per_cycle += [cycle_average(groups, [c])[0] for c in cycles]
    if not per_cycle:
        return {g: None for g in MUSCLE_GROUPS}, 0, float("nan")
    mean = np.mean(per_cycle, axis=0)
    stance_mean = float(np.mean(stance)) if stance else float("nan")
    return {g: mean[:, k] for k, g in enumerate(MUSCLE_GROUPS)}, len(per_cycle), stance_mean


def latent_projection(
    latents: Sequence[np.ndarray], labels: Sequence[str], sequence: np.ndarray | None, directions: int = 3
):
    """LDA of the per-frame latents (labelled by skill) onto min(directions, skills - 1) directions.

    Returns (points, frame labels, projected sequence or None, training accuracy), or None when fewer than
    two skills have frames (LDA needs two classes)."""
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis  # lazy: ~1.5 s; evaluate imports us at top

    x = np.concatenate([np.asarray(z, dtype=np.float64) for z in latents]) if latents else np.zeros((0, 1))
    y = np.concatenate([[lab] * len(z) for z, lab in zip(latents, labels)]) if latents else np.zeros(0)
    classes = sorted(set(y.tolist()))
    if len(classes) < 2 or len(x) <= len(classes):
        return None
    lda = LinearDiscriminantAnalysis(n_components=min(directions, len(classes) - 1, x.shape[1]))
    points = lda.fit_transform(x, y)
    seq = lda.transform(np.asarray(sequence, dtype=np.float64)) if sequence is not None and len(sequence) else None
    return points, y, seq, float(lda.score(x, y))
