"""Stage `train_predictor`: the Stage-1 kinematic hip-moment predictor (paper Sec. II-E), params `predictor`.

Reads the recorded rollouts (`record_rollouts`), makes the targets (6 Hz zero-phase low-pass of each leg's
net moment divided by its skill's peak over the training rollouts, `predictor.targets`), trains the per-leg
256-128 SiLU controller on the training rollouts with (or, `domain_randomization: false`, without) input
randomization (`predictor.train`), and scores it on the held-out rollouts (the test clips) with clean and
with randomized inputs: MSE and R^2 per skill and the output's smoothness. Outputs: the checkpoint in the
exo-controller format (`policies.exo_controller.save_checkpoint`, which export and co-adaptation read), the
normalisation constants as JSON, metrics, and a figure of predicted against target moment per skill.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uniexo import artifacts
from uniexo.errors import InputError
from uniexo.eval.figures import save as save_figure
from uniexo.io import atomic_path, write_json
from uniexo.pipeline.context import StageContext
from uniexo.predictor.rollouts import read_rollouts
from uniexo.predictor.targets import lowpass_sos, lowpass_zero_phase, normalised_target, normalisers, skill_peaks


def flat_scores(prefix: str, ev: dict) -> dict[str, float]:
    """{"val/clean/walk/mse": ..., "smoothness/clean": ...} from `predictor.train.evaluate`'s result."""
    out: dict[str, float] = {}
    for condition, res in ev.items():
        for skill, s in res["skills"].items():
            for key in ("mse", "r2", "rows"):
                if s[key] is not None:
                    out[f"{prefix}/{condition}/{skill}/{key}"] = s[key]
        out[f"{prefix}/smoothness/{condition}"] = res["smoothness"]
        out[f"{prefix}/smoothness/target"] = res["target_smoothness"]
    return out


def figure_rollouts(rollouts, skills=artifacts.SKILLS):
    """Per skill: the longest held-out rollout of only that skill (a training one if none is held out)."""
    chosen = {}
    for skill in skills:
        pure = [r for r in rollouts if set(r.skill.tolist()) == {skill}]
        held = [r for r in pure if r.split == "validation"] or pure
        if held:
            chosen[skill] = max(held, key=lambda r: (r.steps, -r.rollout))
    return chosen


def plot_predictions(panels: dict[str, dict], path: Path, seconds: float, trained_with_dr: bool) -> Path:
    """One panel per skill: target, prediction on clean and on randomized inputs (left leg), touchdowns marked."""
    import matplotlib  # slow import

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # slow import, after choosing the headless backend

    fig, axes = plt.subplots(
        len(artifacts.SKILLS), 1, figsize=(9, 2.2 * len(artifacts.SKILLS)), sharex=True, constrained_layout=True
    )
    for ax, skill in zip(axes, artifacts.SKILLS):
        p = panels.get(skill)
        if p is None:
            ax.text(0.5, 0.5, f"no {skill} rollout", ha="center", va="center", transform=ax.transAxes)
            ax.set_ylabel(skill)
            continue
        n = min(len(p["target"]), int(round(seconds * 100)))
        t = np.arange(n) / 100.0
        ax.plot(t, p["target"][:n], color="k", lw=2, label="target (6 Hz, / skill peak)")
        ax.plot(t, p["clean"][:n], color="C0", label="predicted, clean input")
        ax.plot(t, p["randomized"][:n], color="C1", alpha=0.8, label="predicted, randomized input")
        for td in np.flatnonzero(p["touchdown"][:n]):
            ax.axvline(td / 100.0, color="0.6", lw=0.8, ls=":")
        ax.set_ylabel(f"{skill}\nM (left hip)")
        ax.set_title(f"{p['item']} ({p['split']}, {p['steps']} frames)", fontsize=8, loc="left")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (s); dotted: left-foot touchdowns")
    fig.suptitle(
        f"Stage-1 predictor {'with' if trained_with_dr else 'without'} domain randomization: normalised hip moment"
    )
    return save_figure(fig, path, dpi=100)


@dataclass
class FittedPredictor:
    """A predictor fitted to rollouts, with what its checkpoint, metrics and figure need."""

    model: object
    history: list[dict]
    divisor: dict[str, float]  # per-skill moment normaliser (N*m): the training peak, standing takes stand_normaliser's
    sos: np.ndarray  # the target low-pass
    metrics: dict[str, float]
    meta: dict


def fit_predictor(
    train, held, sec, seed: int, *, where: str, profile: str, log=print, on_epoch=None
) -> FittedPredictor:
    """The stage's fit: normalised 6 Hz targets from the training rollouts'
    per-skill peaks, the per-leg controller fitted on `train` and scored on `train` (clean) and `held`."""
    from uniexo.predictor.dataset import WINDOW_PADDING  # slow import (torch)
    from uniexo.predictor.train import evaluate, fit  # slow import (torch)

    if not train:
        raise InputError(where, "no training rollouts (split train)", field="split")
    sos = lowpass_sos(sec.target_lowpass_hz, sec.target_filter_order)
    peaks = skill_peaks([lowpass_zero_phase(r.moment, sos) for r in train], [r.skill for r in train])
    divisor = normalisers(peaks, sec.stand_normaliser, where=where)

    def targets(rs):
        return [normalised_target(r.moment, r.skill, sos, divisor) for r in rs]

    train_y = targets(train)
    rows = sum(r.steps for r in train)
    log(
        f"{len(train)} training rollouts ({rows} frames, {2 * rows} windows), {len(held)} held out; "
        f"randomization {'on' if sec.domain_randomization else 'off'}; peaks (N*m) "
        + ", ".join(f"{k} {v:.1f}" for k, v in sorted(peaks.items()))
    )
    t0 = time.perf_counter()

    def progress(row: dict) -> None:
        eta = (time.perf_counter() - t0) / row["epoch"] * (sec.epochs - row["epoch"])
        log(f"epoch {row['epoch']}/{sec.epochs}: loss {row['loss']:.4f}, ETA {eta:.0f} s")
        if on_epoch is not None:
            on_epoch(row)

    result = fit(train, train_y, sec, seed=seed, on_epoch=progress)
    model = result.model
    eval_seed = seed + sec.eval_seed_offset
    metrics: dict[str, float] = {
        "epochs": sec.epochs,
        "final_loss": result.history[-1]["loss"],
        "train/rollouts": len(train),
        "train/windows": 2 * rows,
        "val/rollouts": len(held),
        "domain_randomization": float(sec.domain_randomization),
    }
    metrics.update({f"peak_moment_nm/{k}": v for k, v in sorted(divisor.items())})
    metrics.update(flat_scores("train", {"clean": evaluate(model, train, train_y, sec, eval_seed)["clean"]}))
    if held:
        metrics.update(flat_scores("val", evaluate(model, held, targets(held), sec, eval_seed)))
    # no MLflow run id in the meta: a re-run with the same params must write the same file
    meta = {
        "stage": "train_predictor",
        "domain_randomization": sec.domain_randomization,
        "skill_peaks_nm": {k: float(v) for k, v in sorted(divisor.items())},
        "target_lowpass_hz": sec.target_lowpass_hz,
        "target_filter_order": sec.target_filter_order,
        "target_zero_phase": True,
        "window_padding": WINDOW_PADDING,
        "seed": seed,
        "epochs": sec.epochs,
        "profile": profile,
    }
    return FittedPredictor(model, result.history, divisor, sos, metrics, meta)


def run_train_predictor(ctx: StageContext) -> None:
    from uniexo.policies.exo_controller import save_checkpoint  # slow import (torch)
    from uniexo.predictor.dataset import rollout_windows  # slow import (torch)
    from uniexo.predictor.train import predict  # slow import (torch)

    sec = ctx.cfg.predictor
    seed = ctx.cfg.seed
    ctx.run.log_params({"predictor": sec})
    source = artifacts.rollouts()
    rollouts = read_rollouts(source)
    train = [r for r in rollouts if r.split == "train"]
    held = [r for r in rollouts if r.split == "validation"]
    fitted = fit_predictor(
        train,
        held,
        sec,
        seed,
        where=str(source),
        profile=ctx.cfg.profile,
        log=ctx.log,
        on_epoch=lambda row: ctx.run.log_metrics({"train/loss": row["loss"]}, step=row["epoch"]),
    )
    model, divisor, sos, metrics, meta = fitted.model, fitted.divisor, fitted.sos, fitted.metrics, fitted.meta
    eval_seed = seed + sec.eval_seed_offset
    with atomic_path(artifacts.predictor_dir()) as tmp:
        tmp.mkdir()
        save_checkpoint(tmp / "model.pt", model, meta=meta)
        write_json(
            tmp / "normalisation.json",
            {
                "input_mean": model.obs_mean.tolist(),
                "input_std": model.obs_std.tolist(),
                "skill_peaks_nm": meta["skill_peaks_nm"],
                "stand_normaliser": sec.stand_normaliser,
                "target_lowpass_hz": sec.target_lowpass_hz,
                "target_filter_order": sec.target_filter_order,
            },
        )

    panels = {}
    for skill, r in figure_rollouts(held + train).items():
        target = normalised_target(r.moment, r.skill, sos, divisor)[:, 0]
        clean = predict(model, rollout_windows(r, model.cfg)[:, 0])
        noisy = predict(model, rollout_windows(r, model.cfg, sec.randomization, np.random.default_rng(eval_seed))[:, 0])
        td = r.phase[:, 0] == 0.0  # the recorded gait phase restarts at each touchdown
        panels[skill] = {
            "target": target,
            "clean": clean,
            "randomized": noisy,
            "touchdown": td,
            "item": r.item,
            "split": r.split,
            "steps": r.steps,
        }
    figure = plot_predictions(panels, artifacts.predictor_figure(), sec.figure_seconds, sec.domain_randomization)
    write_json(artifacts.predictor_metrics(), metrics)
    ctx.run.log_metrics(metrics)
    ctx.run.set_tags({"domain_randomization": str(sec.domain_randomization).lower()})
    ctx.run.log_artifact(artifacts.predictor_checkpoint(), "checkpoint")
    ctx.run.log_artifact(artifacts.predictor_normalisation(), "checkpoint")
    ctx.run.log_artifact(figure, "figures")
    val = {k: v for k, v in metrics.items() if k.startswith("val/") and k.endswith("/all/r2")}
    ctx.log(
        f"final loss {metrics['final_loss']:.4f}; held-out R^2 "
        + (", ".join(f"{k.split('/')[1]} {v:.3f}" for k, v in val.items()) or "n/a")
        + f"; smoothness clean {metrics.get('val/smoothness/clean', float('nan')):.4f}, "
        f"randomized {metrics.get('val/smoothness/randomized', float('nan')):.4f} per step"
    )
