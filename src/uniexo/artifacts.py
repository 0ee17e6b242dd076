"""Every path a pipeline stage reads or writes, named once.

Stage bodies, the CLI and the tests take their paths from here, and `tests/pipeline/test_dvc_yaml.py`
checks that every path `dvc.yaml` declares is one of these, so a renamed output cannot leave a
stage reading a file nobody writes. Paths are relative to the repository root (DVC runs stages
there). Large outputs live under `artifacts/` (DVC cache), metrics and figures under `reports/`.
"""

from __future__ import annotations

from pathlib import Path

ARTIFACTS = Path("artifacts")
REPORTS = Path("reports")
FIGURES = REPORTS / "figures"
SKILLS = ("walk", "turn", "backward", "run")  # the four experts (paper Sec. III-B)


# -- data ------------------------------------------------------------------------------------


def data_dir() -> Path:
    """Stage `data`: the collected, validated clips and their train/test split."""
    return ARTIFACTS / "data"


def data_manifest() -> Path:
    return data_dir() / "manifest.parquet"


def data_positions() -> Path:
    return data_dir() / "positions.parquet"


def data_angles() -> Path:
    return data_dir() / "angles.parquet"


def data_skipped() -> Path:
    """Clips left out with `data.on_bad_clip: skip` (written only when there are any)."""
    return data_dir() / "skipped.csv"


# -- retarget --------------------------------------------------------------------------------


def retarget_dir() -> Path:
    return ARTIFACTS / "retarget"


SPLITS = ("train", "validation", "test")  # validation: carved from the training clips; test: `evaluate` alone


def retarget_motion(split: str) -> Path:
    """MyoLeg references at 100 Hz of one split (`SPLITS`)."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    return retarget_dir() / f"{split}.parquet"


def retarget_train() -> Path:
    return retarget_motion("train")


def retarget_validation() -> Path:
    """Held out of training, for every check a stage makes (round selection, held-out coverage, parity, replay)."""
    return retarget_motion("validation")


def retarget_test() -> Path:
    """The test clips of Table II: read by `evaluate` only."""
    return retarget_motion("test")


def retarget_quality() -> Path:
    return retarget_dir() / "quality.parquet"


def gait_cycle_figure() -> Path:
    return FIGURES / "reference_gait_cycle.png"


# -- stitch ----------------------------------------------------------------------------------


def stitch_dir() -> Path:
    return ARTIFACTS / "stitch"


def stitch_sequences() -> Path:
    return stitch_dir() / "sequences.parquet"


def stitch_provenance() -> Path:
    return stitch_dir() / "provenance.parquet"


# -- training (coming stages) ----------------------------------------------------------------


def _skill(skill: str) -> str:
    if skill not in SKILLS:
        raise ValueError(f"skill must be one of {SKILLS}, got {skill!r}")
    return skill


def expert_dir(skill: str) -> Path:
    """Stage `train_expert@<skill>`: checkpoints of one skill's expert."""
    return ARTIFACTS / "experts" / _skill(skill)


def expert_checkpoint(skill: str) -> Path:
    """The final checkpoint of an expert (what DAgger loads as that skill's teacher)."""
    return expert_dir(skill) / "model.pt"


def expert_metrics(skill: str) -> Path:
    return REPORTS / "experts" / f"{_skill(skill)}.json"


def training_state_dir(stage: str) -> Path:
    """Resumable training state of a stage (`last.pt`): outside every DVC output, which DVC empties
    before a stage runs, so an interrupted run can be continued (`resume: true`)."""
    return ARTIFACTS / "training-state" / stage.replace("@", "-")


def stage_timing(stage: str) -> Path:
    """A stage's last run, its wall time and its execution (`uniexo summary`): outside every DVC output, as
    the training state, since a wall time is no result (two runs must write the same outputs)."""
    return ARTIFACTS / "timings" / f"{stage.replace('@', '-')}.json"


def dagger_round_dir(r: int | str) -> Path:
    """Stage `dagger@<r>`: the unified policy after DAgger round r (0-based)."""
    if not str(r).isdigit():
        raise ValueError(f"DAgger round must be a non-negative integer, got {r!r}")
    return ARTIFACTS / "dagger" / f"round_{int(r)}"


def dagger_metrics(r: int | str) -> Path:
    """Stage `dagger@<r>`: the round's action errors, set size and final losses."""
    return REPORTS / "dagger" / f"round_{int(r)}.json"


def finetune_dir() -> Path:
    return ARTIFACTS / "finetune"


def finetune_checkpoint() -> Path:
    """Stage `finetune`: the unified policy (encoder, latent, decoder) after PPO fine-tuning."""
    return finetune_dir() / "model.pt"


def finetune_selection() -> Path:
    """Stage `finetune`: every DAgger round's tracking success under action noise (the start is the best)."""
    return finetune_dir() / "selection.json"


def rollouts() -> Path:
    """Recorded hip kinematics and moments of the fine-tuned policy (predictor training data)."""
    return ARTIFACTS / "rollouts"


def rollout_metrics() -> Path:
    """Stage `record_rollouts`: row counts, per-skill peak moments, the mj_inverse comparison."""
    return stage_metrics("record_rollouts")


def predictor_dir() -> Path:
    return ARTIFACTS / "predictor"


def predictor_checkpoint() -> Path:
    """Stage `train_predictor`: the Stage-1 exo controller (`policies.exo_controller` checkpoint format)."""
    return predictor_dir() / "model.pt"


def predictor_normalisation() -> Path:
    """Stage `train_predictor`: input mean/std and the per-skill peak moments the targets were divided by."""
    return predictor_dir() / "normalisation.json"


def predictor_metrics() -> Path:
    """Stage `train_predictor`: held-out MSE / R^2 per skill and smoothness, clean and randomized inputs."""
    return stage_metrics("predictor")


def predictor_figure() -> Path:
    return FIGURES / "predictor_moments.png"


def coadapt_dir() -> Path:
    return ARTIFACTS / "coadapt"


def coadapt_human_checkpoint() -> Path:
    """Stage `coadapt`: the co-adapted human policy (a policy checkpoint, like `finetune_checkpoint`)."""
    return coadapt_dir() / "human.pt"


def coadapt_exo_checkpoint() -> Path:
    """Stage `coadapt`: the co-adapted exo controller (`policies.exo_controller` format; what the export bundles)."""
    return coadapt_dir() / "exo.pt"


def coadapt_critic_checkpoint() -> Path:
    """Stage `coadapt`: the shared critic of the two actors."""
    return coadapt_dir() / "critic.pt"


def export_bundle() -> Path:
    """The parity-checked ONNX bundle `uniexo export` writes and `make deploy` flashes."""
    return ARTIFACTS / "export" / "bundle"


def export_metrics() -> Path:
    """Stage `export`: which controller went into the bundle, its hash, parity error and registry version."""
    return stage_metrics("export")


def deploy_report() -> Path:
    """Stage `deploy`: the flash plan and the pre-flash checks (and, with a host, what was flashed)."""
    return REPORTS / "deploy.json"


# -- evaluate --------------------------------------------------------------------------------

EVAL_METRICS = ("human", "robustness", "gait", "latent", "exo")  # reports/metrics/<name>.json


def eval_metrics(name: str) -> Path:
    """Stage `evaluate`: one DVC metrics file per table or figure group (Table II, pushes, gait, latent, Table III)."""
    if name not in EVAL_METRICS:
        raise ValueError(f"evaluation metrics are {EVAL_METRICS}, got {name!r}")
    return REPORTS / "metrics" / f"{name}.json"


def eval_plots_dir() -> Path:
    """Stage `evaluate`: the data behind every figure as CSV (the curves `dvc plots show` draws)."""
    return REPORTS / "plots"


def eval_figures_dir() -> Path:
    """Stage `evaluate`: the figures (PNG), rendered key frames and the animation."""
    return FIGURES / "evaluate"


def report_html() -> Path:
    """Stage `evaluate`: the self-contained pipeline report (Tables II-III, figures, params, commit)."""
    return REPORTS / "index.html"


# -- reports ---------------------------------------------------------------------------------


def stage_metrics(stage: str) -> Path:
    """`reports/<stage>.json`: what a (non-foreach) stage measured, read by `dvc metrics show`."""
    return REPORTS / f"{stage}.json"


def declared_paths(dagger_rounds: int = 4) -> set[str]:
    """Every concrete path above (foreach items expanded), as dvc.yaml spells them."""
    fixed = [
        data_dir(),
        data_manifest(),
        data_positions(),
        data_angles(),
        data_skipped(),
        retarget_dir(),
        retarget_train(),
        retarget_validation(),
        retarget_test(),
        retarget_quality(),
        gait_cycle_figure(),
        stitch_dir(),
        stitch_sequences(),
        stitch_provenance(),
        finetune_dir(),
        rollouts(),
        predictor_dir(),
        predictor_checkpoint(),
        predictor_normalisation(),
        predictor_figure(),
        coadapt_dir(),
        export_bundle(),
    ]
    per_skill = [f(s) for s in SKILLS for f in (expert_dir, expert_checkpoint, expert_metrics)]
    rounds = [f(r) for r in range(dagger_rounds) for f in (dagger_round_dir, dagger_metrics)]
    reports = [
        stage_metrics(s)
        for s in ("data", "retarget", "stitch", "finetune", "record_rollouts", "predictor", "coadapt", "evaluate")
    ]
    evaluation = [
        *(eval_metrics(m) for m in EVAL_METRICS),
        eval_plots_dir(),
        eval_figures_dir(),
        report_html(),
        export_metrics(),
        deploy_report(),
    ]
    return {p.as_posix() for p in (*fixed, *per_skill, *rounds, *reports, *evaluation)}
