"""Reference-motion report: joint angles over the gait cycle per skill, like the paper's Fig. 2a.

Cycles are segmented at the right foot's initial contact, found from the tracked foot bodies
(talus, toes) with the same contact rule as the source data (`uniexo.motion.gait_events`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uniexo.eval.figures import pyplot, save
from uniexo.model.myoleg import JOINT_NAMES, TRACKED_BODIES
from uniexo.motion.gait_events import gait_events, stance_fractions
from uniexo.motion.schema import FPS, MotionClip
from uniexo.motion.skeleton import NUM_SMPL_JOINTS, SMPL_INDEX
from uniexo.motion.skills import SKILLS

PLOTTED_JOINTS = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
CYCLE_POINTS = 101


def foot_joints_of(clip: MotionClip) -> np.ndarray:
    """An SMPL-layout array holding only the foot joints (talus as ankle, toes as foot) of a motion."""
    joints = np.zeros((clip.num_frames, NUM_SMPL_JOINTS, 3))
    for side, s in (("left", "l"), ("right", "r")):
        joints[:, SMPL_INDEX[f"{side}_ankle"]] = clip.body_pos[:, TRACKED_BODIES.index(f"talus_{s}")]
        joints[:, SMPL_INDEX[f"{side}_foot"]] = clip.body_pos[:, TRACKED_BODIES.index(f"toes_{s}")]
    return joints


def gait_cycles(clip: MotionClip) -> tuple[list[np.ndarray], np.ndarray]:
    """Joint angles (CYCLE_POINTS, 28) of each complete right-foot cycle, and every cycle's stance fraction."""
    events = gait_events(foot_joints_of(clip), FPS)
    strikes = events["right"]["heel_strike"]
    phase = np.linspace(0.0, 1.0, CYCLE_POINTS)
    cycles = []
    for a, b in zip(strikes[:-1], strikes[1:]):
        if b - a < 0.3 * FPS or b - a > 2.5 * FPS:
            continue  # not a stride (a stop, or a missed contact)
        t = np.linspace(0.0, 1.0, b - a + 1)
        cycles.append(np.stack([np.interp(phase, t, clip.q[a : b + 1, j]) for j in range(len(JOINT_NAMES))], axis=1))
    return cycles, stance_fractions(events)


def gait_cycle_summary(clips: list[MotionClip]) -> dict[str, dict]:
    """Per skill: mean/std of the plotted joints over the cycle, cycle count and stance fraction."""
    out: dict[str, dict] = {}
    for skill in SKILLS:
        cycles, stance = [], []
        for c in clips:
            if str(c.skill[0]) == skill:
                cyc, st = gait_cycles(c)
                cycles += cyc
                stance += list(st)
        if not cycles:
            continue
        arr = np.stack(cycles)
        out[skill] = {
            "cycles": len(cycles),
            "stance_fraction": float(np.mean(stance)) if stance else float("nan"),
            "mean": arr.mean(axis=0),
            "std": arr.std(axis=0),
        }
    return out


def plot_gait_cycles(summary: dict[str, dict], path: str | Path) -> Path:
    plt = pyplot()

    path = Path(path)
    fig, axes = plt.subplots(1, len(PLOTTED_JOINTS), figsize=(12, 3.6), constrained_layout=True)
    x = np.linspace(0, 100, CYCLE_POINTS)
    for ax, joint in zip(axes, PLOTTED_JOINTS):
        j = JOINT_NAMES.index(joint)
        for skill, s in summary.items():
            m, sd = np.rad2deg(s["mean"][:, j]), np.rad2deg(s["std"][:, j])
            (line,) = ax.plot(x, m, label=f"{skill} (n={s['cycles']}, stance {100 * s['stance_fraction']:.0f}%)")
            ax.fill_between(x, m - sd, m + sd, color=line.get_color(), alpha=0.15)
        ax.set_title(joint.replace("_r", " (right)"))
        ax.set_xlabel("gait cycle (%)")
        ax.set_ylabel("angle (deg)")
    axes[0].legend(fontsize=7)
    fig.suptitle("Retargeted reference motion: joint angles over the gait cycle")
    return save(fig, path, dpi=110)
