"""`uniexo summary`: the pipeline on one screen, what `make repro` ends with.

`dvc metrics show` prints every number of every stage in one table (lines of 11,000 characters at the smoke
profile). This reads the same metrics files and prints at most 100 columns: each stage of dvc.yaml, whether
it ran or was cached, its wall time and one headline number; then Tables II and III in short and where to
look next. Wall times come from `artifacts/timings/` (`pipeline.common.record_timing`), so it also works after
`dvc exp run`; a stage with no record (outputs pulled or committed) shows none.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from uniexo import artifacts
from uniexo.eval import paper
from uniexo.pipeline.dvcfile import stages

WIDTH = 100
MISSING = "-"


@dataclass(frozen=True)
class StageLine:
    stage: str
    status: str  # "ran" (in this execution), "cached" (outputs up to date from before), "not run" (no metrics)
    seconds: float | None
    headline: str


def _read(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def metrics_file(name: str, item: str | None) -> Path:
    """The metrics file a stage writes (dvc.yaml's `metrics`, or its report for `deploy`)."""
    special = {
        "train_expert": lambda: artifacts.expert_metrics(item),
        "dagger": lambda: artifacts.dagger_metrics(item),
        "train_predictor": artifacts.predictor_metrics,
        "evaluate": lambda: artifacts.eval_metrics("human"),
        "export": artifacts.export_metrics,
        "deploy": artifacts.deploy_report,
    }
    return special[name]() if name in special else artifacts.stage_metrics(name)


def _deploy(m: dict) -> str:
    checks = m["checks"]
    failed = [k for k, ok in (("bundle", checks["bundle_verified"]), ("HIL", checks["hil"]["passed"])) if not ok]
    verdict = "checks passed" if not failed else f"checks FAILED: {', '.join(failed)}"
    return f"{verdict}, HIL {checks['hil']['missed_deadlines']} missed deadlines ({m['mode']})"


HEADLINES: dict[str, Callable[[dict], str]] = {
    "data": lambda m: f"{m['clips']} clips, {m['minutes']:.1f} min of motion",
    "retarget": lambda m: f"{m['clips']} clips, IK foot residual {m['ik_residual_feet_mm_mean_mean']:.1f} mm",
    "stitch": lambda m: f"{m['sequences']} sequences, worst junction {m['max_junction_jump_cm']:.2f} cm",
    "train_expert": lambda m: f"held-out coverage {m['heldout/coverage']:.3f}",
    "dagger": lambda m: f"student action MSE {m['student_action_mse_after']:.3f}",
    "finetune": lambda m: f"from round {m['start_round']}, tracking error {m['train/tracking_error_m']:.3f} m",
    "record_rollouts": lambda m: (
        f"{m['rollouts']} rollouts, moment vs mj_inverse r {m['inverse_dynamics/correlation']:.2f}"
    ),
    "train_predictor": lambda m: f"R² {m['val/clean/all/r2']:.2f} validation, {m['train/clean/all/r2']:.2f} train",
    "coadapt": lambda m: f"η⁺ {m['eta_plus_initial']:.2f} -> {m['eta_plus']:.2f}",
    "evaluate": lambda m: (
        f"unified coverage {m['unified']['mean']['coverage']:.1%}, MPJPE {m['unified']['mean']['mpjpe_mm']:.0f} mm"
    ),
    "export": lambda m: f"ONNX parity error {m['parity_max_abs_err']:.1e}",
    "deploy": _deploy,
}


def headline(name: str, metrics: dict | None) -> str:
    if metrics is None:
        return "no metrics yet"
    try:
        return HEADLINES[name](metrics) if name in HEADLINES else MISSING
    except (KeyError, TypeError, ValueError):  # an older metrics file: the summary still prints
        return MISSING


def stage_lines(root: Path, since: float | None = None) -> list[StageLine]:
    """One line per stage of `root`'s dvc.yaml. Ran: its last run finished at or after `since` (a Unix time), or
    with no `since`, in the execution (`dvc repro`) of the latest run recorded."""
    names = list(stages(root))
    timings = {s: _read(root / artifacts.stage_timing(s)) for s in names}
    if since is None:
        latest = max((t for t in timings.values() if t), key=lambda t: t.get("finished", 0), default=None)
        key = latest and latest.get("execution")
    lines = []
    for stage in names:
        name, _, item = stage.partition("@")
        metrics = _read(root / metrics_file(name, item or None))
        t = timings[stage]
        if t is None:
            ran = False
        elif since is not None:
            ran = t.get("finished", 0) >= since
        else:
            ran = t is latest or (key is not None and t.get("execution") == key)
        status = "ran" if ran else ("cached" if metrics is not None else "not run")
        lines.append(StageLine(stage, status, t.get("seconds") if t else None, headline(name, metrics)))
    return lines


def duration(seconds: float | None) -> str:
    if seconds is None:
        return MISSING
    if seconds < 60:
        return f"{seconds:.1f} s"
    minutes, s = divmod(round(seconds), 60)
    return f"{minutes} min {s:02d} s" if minutes < 60 else f"{minutes // 60} h {minutes % 60:02d} min"


def _fit(text: str, width: int = WIDTH) -> str:
    return text if len(text) <= width else text[: width - 3] + "..."


def stage_table(lines: list[StageLine]) -> list[str]:
    wide = max([len("stage")] + [len(s.stage) for s in lines])
    out = [f"{'stage':<{wide}}  {'status':<7} {'wall time':>10}  headline"]
    out += [_fit(f"{s.stage:<{wide}}  {s.status:<7} {duration(s.seconds):>10}  {s.headline}") for s in lines]
    ran = [s for s in lines if s.status == "ran"]
    total = sum(s.seconds or 0.0 for s in ran)
    cached = sum(s.status == "cached" for s in lines)
    out.append(f"{len(lines)} stages: {len(ran)} ran ({duration(total) if ran else 'none'}), {cached} cached")
    return out


def _pct(value: Any) -> str:
    return MISSING if not isinstance(value, (int, float)) or math.isnan(value) else f"{100 * value:.1f}"


def table_ii(human: dict | None) -> list[str]:
    """Table II, the mean over the skills: ours (paper)."""
    out = ["Table II, mean over the skills: ours (paper)"]
    out.append(f"  {'policy':<10} {'Track. %':>15} {'Upright %':>15} {'Cov. %':>15} {'MPJPE mm':>15}")
    for policy, theirs in paper.TABLE_II.items():
        ours = (human or {}).get(policy, {}).get("mean", {})
        mpjpe = ours.get("mpjpe_mm")
        values = [_pct(ours.get(k)) for k in ("track_rate", "upright_rate", "coverage")]
        values.append(f"{mpjpe:.0f}" if isinstance(mpjpe, (int, float)) else MISSING)
        cells = [f"{v} ({p:.1f})" for v, p in zip(values, theirs["mean"])]
        out.append(f"  {policy:<10} " + " ".join(f"{c:>15}" for c in cells))
    return out


def table_iii(exo: dict | None) -> list[str]:
    """Table III per skill: eta+ of the Stage-1 and Stage-2 controllers, ours (paper)."""
    out = ["Table III, positive-work fraction η⁺ %: ours (paper)"]
    out.append(f"  {'skill':<10} {'Stage 1':>15} {'Stage 2':>15}")
    for skill, theirs in paper.TABLE_III.items():
        cells = []
        for stage in ("stage1", "stage2"):
            ours = (exo or {}).get(stage, {}).get(skill, {}).get("eta_plus")
            cells.append(f"{_pct(ours)} ({theirs[stage][2]:.1f})")
        out.append(f"  {skill:<10} " + " ".join(f"{c:>15}" for c in cells))
    return out


def _profile(root: Path) -> str | None:
    try:
        return yaml.safe_load((root / "params.yaml").read_text()).get("profile")
    except (OSError, AttributeError, yaml.YAMLError):
        return None


def summary(root: str | Path = ".", since: float | None = None) -> str:
    """The whole summary as text, every line at most `WIDTH` columns."""
    root = Path(root)
    profile = _profile(root)
    out = [f"uniexo pipeline, profile {profile or MISSING}", ""]
    out += stage_table(stage_lines(root, since))
    out += ["", *table_ii(_read(root / artifacts.eval_metrics("human")))]
    out += ["", *table_iii(_read(root / artifacts.eval_metrics("exo")))]
    if profile == "smoke":
        out += ["", "smoke profile: policies trained for seconds; its numbers test the pipeline, not the method."]
    report = root / artifacts.report_html()
    out += [
        "",
        f"report     {report if report.exists() else str(report) + ' (not written yet: stage evaluate)'}",
        f"           open it: xdg-open {artifacts.report_html()} (macOS: open {artifacts.report_html()})",
        "dashboard  make ui, then http://127.0.0.1:5000 (MLflow: every stage's params, metrics, curves)",
        f"bundle     {artifacts.export_bundle()}/ (make deploy HOST=<pi> flashes it)",
        "all of it  dvc metrics show",
    ]
    return "\n".join(_fit(line) for line in out)
