"""The evaluation's figures (paper "Results"), each drawn from plain arrays and saved atomically as PNG.

Every function takes the numbers the figure shows (the same ones its CSV in reports/plots holds), so
the figures can be drawn and tested without an env. Colours follow the paper: policy red, reference
black dashed, stance shaded.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from uniexo.io import atomic_path

POLICY, REFERENCE, EMG = "tab:red", "black", "tab:green"
STAGE_COLOURS = {"experts": "tab:blue", "distilled": "tab:orange", "unified": "tab:red"}
GAIT_JOINTS = (
    ("hip_flexion_r", "Hip flexion"),
    ("knee_angle_r", "Knee flexion"),
    ("ankle_angle_r", "Ankle dorsiflexion"),
)


def pyplot():
    """matplotlib's pyplot on the Agg backend: figures are files here (CI and the GPU host have no display)."""
    import matplotlib  # lazy: matplotlib is slow; pipeline.evaluate/train_predictor import this module

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: after matplotlib.use, which must come first

    return plt


def save(fig, path: str | Path, dpi: int = 100) -> Path:
    """Write `fig` as PNG atomically (no timestamp in the file: reruns write the same bytes)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None})
    pyplot().close(fig)
    return path


def _note(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=8, color="0.4", wrap=True)


def plot_gait_cycles(per_skill: Mapping[str, Mapping], path: str | Path) -> Path:
    """Fig. "gait cycle" (a): hip, knee, ankle angles (deg) over the cycle, one row per skill.

    `per_skill[skill]`: "policy" and "reference" (mean, std) arrays (101, 3) in radians or None,
    "stance_policy" / "stance_reference" fractions (NaN if unknown), "cycles_policy" / "cycles_reference".
    """
    plt = pyplot()
    skills = list(per_skill)
    fig, axes = plt.subplots(len(skills), 3, figsize=(11, 2.6 * len(skills)), squeeze=False, constrained_layout=True)
    x = np.linspace(0, 100, 101)
    for r, skill in enumerate(skills):
        s = per_skill[skill]
        stance = s.get("stance_policy")
        stance = s.get("stance_reference") if stance is None or not np.isfinite(stance) else stance
        for c, (_, label) in enumerate(GAIT_JOINTS):
            ax = axes[r, c]
            if stance is not None and np.isfinite(stance):
                ax.axvspan(0, 100 * stance, color="0.9", zorder=0)
            for key, colour, style in (("reference", REFERENCE, "--"), ("policy", POLICY, "-")):
                if s.get(key) is None:
                    continue
                mean, std = (np.rad2deg(a[:, c]) for a in s[key])
                ax.plot(x, mean, style, color=colour, label=f"{key} (n={s.get(f'cycles_{key}', 0)})")
                ax.fill_between(x, mean - std, mean + std, color=colour, alpha=0.12, lw=0)
            if s.get("policy") is None:
                _note(ax, "no complete policy gait cycle")
            ax.set_title(f"{skill}: {label}", fontsize=9)
            ax.set_xlim(0, 100)
            if r == len(skills) - 1:
                ax.set_xlabel("gait cycle (%)")
            if c == 0:
                ax.set_ylabel("angle (deg)")
        if axes[r, 0].get_legend_handles_labels()[0]:
            axes[r, 0].legend(fontsize=7, loc="best")
    fig.suptitle("Gait cycle of the unified policy (red) and its reference (black dashed), stance shaded", fontsize=10)
    return save(fig, path)


def plot_muscles(
    profiles: Mapping[str, np.ndarray | None],
    emg_peaks: Mapping[str, Mapping],
    stance: float | None,
    path: str | Path,
    cycles: int = 0,
    note: str = "green dashed: published EMG peak timing",
) -> Path:
    """Fig. "gait cycle" (b): activation of each muscle group over the walking cycle, normalised to its peak,
    with the published EMG peak timing marked where a source gives one (`emg_peaks[name]["peak_pct"]`, labelled
    with its `cite`); `note` (whose EMG it is) ends the title."""
    plt = pyplot()
    names = list(profiles)
    fig, axes = plt.subplots(2, (len(names) + 1) // 2, figsize=(12, 4.6), squeeze=False, constrained_layout=True)
    x = np.linspace(0, 100, 101)
    for ax, name in zip(axes.flat, names):
        if stance is not None and np.isfinite(stance):
            ax.axvspan(0, 100 * stance, color="0.9", zorder=0)
        prof = profiles[name]
        if prof is None:
            _note(ax, "no complete\nwalking cycle")
        else:
            ax.plot(x, prof / max(float(np.max(prof)), 1e-9), color=POLICY)
        ref = emg_peaks.get(name)
        if ref is not None:
            ax.axvline(ref["peak_pct"], color=EMG, ls="--", lw=1.2)
            if ref.get("cite"):
                ax.text(0.98, 0.04, ref["cite"], transform=ax.transAxes, ha="right", fontsize=7, color=EMG)
        ax.set_title(name, fontsize=9)
        ax.set_xlim(0, 100)
        ax.set_ylim(0, 1.05)
        ax.set_xlabel("gait cycle (%)", fontsize=8)
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    fig.suptitle(
        f"Muscle activation over the walking cycle (n={cycles} cycles, normalised per muscle)\ngreen dashed: {note}",
        fontsize=10,
    )
    return save(fig, path)


def plot_push(
    curves: Mapping[str, Mapping[str, float]],
    paper: Mapping[str, Mapping[str, float]],
    path: str | Path,
    labels: Mapping[str, str] | None = None,
) -> Path:
    """Fig. "push": upright rate (%) of each stage against the push impulse (N s), the paper's points beside."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.6), constrained_layout=True)
    for stage, curve in curves.items():
        xs = [float(k) for k in curve]
        colour = STAGE_COLOURS.get(stage)
        label = (labels or {}).get(stage, stage)
        ax.plot(xs, [100 * v for v in curve.values()], "o-", color=colour, label=f"{label} (ours)")
        if stage in paper:
            pts = paper[stage]
            xs, ys = [float(k) for k in pts], list(pts.values())
            ax.plot(xs, ys, "s", mfc="none", color=colour, label=f"{label} (paper)")
    ax.set_xlabel("push impulse (N·s)")
    ax.set_ylabel("upright (%)")
    ax.set_ylim(-2, 102)
    ax.legend(fontsize=7)
    ax.set_title("Upright rate under pelvis pushes", fontsize=10)
    return save(fig, path)


def plot_latent(
    points: np.ndarray,
    labels: Sequence[str],
    sequence: np.ndarray | None,
    path: str | Path,
    accuracy: float | None = None,
) -> Path:
    """Fig. "z-space": the latent projected by LDA on (up to) three directions, coloured by skill; one stitched
    sequence as a line coloured by time."""
    plt = pyplot()
    points = np.asarray(points, dtype=np.float64)
    fig = plt.figure(figsize=(6.4, 5.0), constrained_layout=True)
    dims = points.shape[1] if points.ndim == 2 else 0
    ax = fig.add_subplot(projection="3d") if dims >= 3 else fig.add_subplot()
    if dims == 0:
        _note(ax, "too few skills or frames for a projection")
    else:
        pad = lambda a: a if a.shape[1] >= 2 else np.concatenate([a, np.zeros((len(a), 1))], 1)  # noqa: E731
        pts = pad(points)
        labels = np.asarray(labels)
        for skill in dict.fromkeys(labels):
            sel = labels == skill
            ax.scatter(*pts[sel, : min(3, pts.shape[1])].T, s=4, alpha=0.5, label=str(skill))
        if sequence is not None and len(sequence) > 1:
            seq = pad(np.asarray(sequence, dtype=np.float64))[:, : min(3, pts.shape[1])]
            t = np.linspace(0, 1, len(seq))
            ax.scatter(*seq.T, c=t, cmap="viridis", s=6, marker="x", label="stitched sequence (time)")
        ax.legend(fontsize=7, markerscale=3)
        for i, setter in enumerate(("set_xlabel", "set_ylabel", "set_zlabel")[: min(3, pts.shape[1])]):
            getattr(ax, setter)(f"LD{i + 1}")
    title = "Skill latent of the unified policy (LDA)"
    fig.suptitle(title + (f"; LDA accuracy {100 * accuracy:.0f} %" if accuracy is not None else ""), fontsize=10)
    return save(fig, path)


def plot_exo_cycles(per_skill: Mapping[str, Mapping], path: str | Path) -> Path:
    """Fig. "exo cycle": right-leg torque (normalised to its peak) and power (W) over the gait cycle, Stage 1 and
    Stage 2, peaks marked. `per_skill[skill][stage]` = {"torque": (101,), "power": (101,)} or None; "stance"."""
    plt = pyplot()
    skills = list(per_skill)
    fig, axes = plt.subplots(
        2, max(len(skills), 1), figsize=(5 * max(len(skills), 1), 5.2), squeeze=False, constrained_layout=True
    )
    x = np.linspace(0, 100, 101)
    styles = {"stage1": ("tab:gray", "Stage 1 (predictor)"), "stage2": ("tab:red", "Stage 2 (co-adapted)")}
    for c, skill in enumerate(skills):
        s = per_skill[skill]
        for r, key in enumerate(("torque", "power")):
            ax = axes[r, c]
            if s.get("stance") is not None and np.isfinite(s["stance"]):
                ax.axvspan(0, 100 * s["stance"], color="0.9", zorder=0)
            drawn = False
            for stage, (colour, label) in styles.items():
                prof = (s.get(stage) or {}).get(key)
                if prof is None:
                    continue
                y = prof / max(float(np.max(np.abs(prof))), 1e-9) if key == "torque" else prof
                ax.plot(x, y, color=colour, label=label)
                i = int(np.argmax(y))
                ax.plot(x[i], y[i], "v", color=colour)
                drawn = True
            if not drawn:
                _note(ax, "no complete gait cycle")
            ax.axhline(0, color="0.6", lw=0.6)
            ax.set_title(f"{skill}: {'torque / peak' if key == 'torque' else 'power (W)'}", fontsize=9)
            ax.set_xlim(0, 100)
            if r == 1:
                ax.set_xlabel("gait cycle (%)")
        if axes[0, c].get_legend_handles_labels()[0]:
            axes[0, c].legend(fontsize=7)
    fig.suptitle(
        "Exoskeleton torque (delivered, after the 6 Hz low-pass) and power over the gait cycle, right leg, "
        "before/after co-adaptation",
        fontsize=10,
    )
    return save(fig, path)


def plot_work_loops(loops: Mapping[str, Mapping[str, tuple[np.ndarray, np.ndarray] | None]], path: str | Path) -> Path:
    """Torque (N m) against hip angle (deg) over the mean gait cycle, coloured by cycle phase; one column per
    skill, one row per controller. `loops[controller][skill]` = (angle rad (101,), torque (101,)) or None."""
    plt = pyplot()
    rows = list(loops)
    skills = list(dict.fromkeys(s for r in rows for s in loops[r]))
    size = (max(3.2 * len(skills), 6.4), 2.9 * max(len(rows), 1))  # wide enough for the title
    fig, axes = plt.subplots(
        max(len(rows), 1), max(len(skills), 1), figsize=size, squeeze=False, constrained_layout=True
    )
    for r, row in enumerate(rows):
        for c, skill in enumerate(skills):
            ax = axes[r, c]
            loop = loops[row].get(skill)
            if loop is None:
                _note(ax, "no complete gait cycle")
            else:
                angle, torque = np.rad2deg(loop[0]), loop[1]
                ax.scatter(angle, torque, c=np.linspace(0, 100, len(angle)), cmap="twilight", s=8)
                ax.plot(angle, torque, color="0.5", lw=0.6)
            ax.axhline(0, color="0.7", lw=0.5)
            ax.set_title(f"{row}: {skill}", fontsize=8)
            ax.set_xlabel("hip angle (deg)", fontsize=8)
            if c == 0:
                ax.set_ylabel("torque (N·m)", fontsize=8)
    fig.suptitle("Work loops: exoskeleton torque against hip angle (colour: gait-cycle phase)", fontsize=10)
    return save(fig, path)
