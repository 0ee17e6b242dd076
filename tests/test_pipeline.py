"""The smoke pipeline end to end: `dvc repro` in a scratch checkout, as a newcomer runs it."""

from __future__ import annotations

import json
import subprocess

import pytest
import torch
import yaml

from tests.conftest import pipeline_env

# One xdist worker runs the smoke repro and every test reading it (`make test` runs `-n 2 --dist loadgroup`);
# conftest.py moves these tests to the front so the repro starts first.
pytestmark = pytest.mark.xdist_group("smoke_repro")


def test_repro_writes_every_declared_output(smoke_repro):
    from uniexo.pipeline.dvcfile import stages as dvc_stages

    stages = dvc_stages(smoke_repro)  # foreach stages expanded, so train_expert@walk's outputs are checked too
    assert "train_expert@run" in stages
    for name, stage in stages.items():
        for out in stage.get("outs", []):
            path = out if isinstance(out, str) else next(iter(out))
            assert (smoke_repro / path).exists(), f"stage {name} did not write {path}"
        for metric in stage.get("metrics", []):
            path = metric if isinstance(metric, str) else next(iter(metric))
            assert json.loads((smoke_repro / path).read_text()), f"stage {name} wrote empty metrics {path}"


def test_repro_output_is_short_and_its_progress_lines_print_no_nan(smoke_repro):
    """Issue 36, a newcomer's terminal: the libraries quiet, one start line per stage, no nan, then the summary."""
    from uniexo.pipeline.dvcfile import stages as dvc_stages
    from uniexo.summary import WIDTH, stage_lines, summary

    log = (smoke_repro / "repro.log").read_text().splitlines()
    assert len(log) <= 300, f"{len(log)} lines"
    noise = ("load on device", "<RewardManager>", "Setting seed:", "Actor Model:", "Resolved observation sets")
    assert not [line for line in log if any(n in line for n in noise)]
    assert not [line for line in log if "nan" in line.lower().split()], "a progress line prints nan"
    for stage in dvc_stages(smoke_repro):
        assert any(line.startswith(f"uniexo {stage}: ") and line.endswith(" (smoke)") for line in log), stage
    assert all(s.status == "ran" and s.seconds for s in stage_lines(smoke_repro))  # all in this one execution
    assert max(map(len, summary(smoke_repro).splitlines())) <= WIDTH


def test_second_repro_is_up_to_date(smoke_repro):
    env = pipeline_env(smoke_repro)
    status = subprocess.run(["dvc", "status"], cwd=smoke_repro, env=env, capture_output=True, text=True, check=True)
    assert "up to date" in status.stdout, status.stdout
    again = subprocess.run(["dvc", "repro"], cwd=smoke_repro, env=env, capture_output=True, text=True, check=True)
    assert "Running stage" not in again.stdout, again.stdout
    shown = subprocess.run(
        ["dvc", "metrics", "show", "--json"], cwd=smoke_repro, env=env, capture_output=True, text=True, check=True
    )
    assert "reports/stitch.json" in shown.stdout


def test_one_mlflow_run_per_stage_with_params_and_metrics(smoke_repro):
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{smoke_repro / 'mlflow.db'}")
    exp = client.get_experiment_by_name("uniexo")
    runs = client.search_runs([exp.experiment_id])
    from uniexo.pipeline.dvcfile import stages as dvc_stages

    stages = dvc_stages(smoke_repro)  # foreach stages as DVC shows them: train_expert@walk, ...
    by_stage = {}
    for r in runs:
        if r.data.tags.get("uniexo.kind") != "execution":  # the one parent run of this `dvc repro`
            by_stage.setdefault(r.data.tags["dvc.stage"], []).append(r)
    assert set(by_stage) == set(stages)
    for name, rs in by_stage.items():
        assert len(rs) == 1, f"{name}: {len(rs)} runs"
        run = rs[0]
        assert run.info.status == "FINISHED"
        assert run.data.tags["profile"] == "smoke"
        assert len(run.data.tags["mlflow.source.git.commit"]) >= 40
        assert run.data.params["profile"] == "smoke"
        assert run.data.metrics, f"{name} logged no metrics"


def test_stitched_sequences_are_continuous(smoke_repro):
    report = json.loads((smoke_repro / "reports/stitch.json").read_text())
    assert report["sequences"] >= 1
    assert report["max_junction_jump_cm"] < 1.0


# One stage of each kind is re-run for the determinism check (the whole pipeline twice was ~10 min of CI):
# the data generator, the stitcher, PPO from scratch, a DAgger round with the student acting, and the later
# training stages where they exist.
RERUN = (
    "data",
    "stitch",
    "train_expert@backward",
    "dagger@1",
    "train_predictor",
    "coadapt",
    "evaluate",
    "export",
    "deploy",
)


def test_rerun_with_same_params_writes_identical_outputs(smoke_repro, tmp_path):
    """Reproducible stages: a stage run twice with the same params and seed writes the same outputs on CPU."""
    import shutil

    from uniexo.pipeline.dvcfile import stages as dvc_stages

    copy = tmp_path / "again"
    shutil.copytree(smoke_repro, copy, symlinks=True)
    env = pipeline_env(copy, MLFLOW_TRACKING_URI=f"sqlite:///{tmp_path / 'again.db'}")
    stages = [s for s in RERUN if s in dvc_stages(copy)]
    subprocess.run(
        ["dvc", "repro", "--force", "--single-item", *stages],
        cwd=copy,
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=1500,
    )

    def outs(root):
        lock = yaml.safe_load((root / "dvc.lock").read_text())["stages"]
        return {name: [(o["path"], o["md5"]) for o in lock[name].get("outs", [])] for name in stages}

    assert len(stages) >= 4
    assert outs(copy) == outs(smoke_repro)


def test_dashboard_opens_on_runs_grouped_by_execution_with_inputs(smoke_repro, tmp_path):
    """Issue 17, in headless Chromium against `mlflow server` over the smoke pipeline's runs."""
    import pytest
    from mlflow.tracking import MlflowClient

    from tests.dashboard import chromium, mlflow_server, rendered_dom

    if chromium() is None:
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    uri = f"sqlite:///{smoke_repro / 'mlflow.db'}"
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name("uniexo")
    (parent,) = client.search_runs([exp.experiment_id], filter_string="tags.`uniexo.kind` = 'execution'")
    stitch = next(r for r in client.search_runs([exp.experiment_id]) if r.data.tags.get("dvc.stage") == "stitch")
    assert stitch.data.tags["mlflow.parentRunId"] == parent.info.run_id
    with mlflow_server(uri, tmp_path / "artifacts") as url:
        runs_page = rendered_dom(f"{url}/#/experiments/{exp.experiment_id}/runs?workflowType=machine_learning")
        run_page = rendered_dom(
            f"{url}/#/experiments/{exp.experiment_id}/runs/{stitch.info.run_id}?workflowType=machine_learning"
        )
    assert "Send your first trace" not in runs_page and "Run Name" in runs_page
    assert parent.info.run_name in runs_page  # the execution is one row ...
    assert stitch.info.run_name not in runs_page  # ... its stage runs folded under it
    assert "artifacts/retarget/train.parquet" in run_page  # the stage's dataset input


def test_experts_are_trained_evaluated_and_logged_per_iteration(smoke_repro):
    from mlflow.tracking import MlflowClient

    from uniexo.rl.checkpoint import load_actor

    for skill in ("walk", "turn", "backward", "run"):
        report = json.loads((smoke_repro / f"reports/experts/{skill}.json").read_text())
        warm_up = 1  # the observation normalisers' warm-up rollout (rl.trainer.DeferredNormalization)
        assert report["skill"] == skill and report["iterations"] == 3 and report["total_steps"] == (3 + warm_up) * 8 * 2
        assert report["heldout/episodes"] >= 1 and 0.0 <= report["heldout/coverage"] <= 1.0
        assert {e["skill"] for e in report["heldout_episodes"]} == {skill}
        assert "train/steps_per_s" not in report  # wall-clock: MLflow only, so a re-run writes the same file
        actor, state = load_actor(smoke_repro / f"artifacts/experts/{skill}/model.pt")
        assert state["skill"] == skill and state["obs_dims"] == {"proprio": 471, "reference": 886, "scan": 117}
    client = MlflowClient(tracking_uri=f"sqlite:///{smoke_repro / 'mlflow.db'}")
    exp = client.get_experiment_by_name("uniexo")
    (run,) = client.search_runs([exp.experiment_id], "tags.`dvc.stage` = 'train_expert@walk'")
    assert run.data.tags["skill"] == "walk"
    history = client.get_metric_history(run.info.run_id, "steps_per_s")
    assert [m.step for m in history] == [1, 2, 3]  # one point per iteration: learning curves in the chart view
    assert client.list_artifacts(run.info.run_id, "checkpoint")


def test_dagger_rounds_grow_the_aggregate_and_retrain_the_student(smoke_repro):
    from uniexo.learning.aggregate import AggregateSet
    from uniexo.rl.checkpoint import load_actor

    reports = [json.loads((smoke_repro / f"reports/dagger/round_{r}.json").read_text()) for r in range(4)]
    assert [m["beta"] for m in reports] == [1.0, 0.0, 0.0, 0.0]
    assert reports[0]["acting_action_mse"] == 0.0  # the experts act in round 0: their own labels
    assert all(m["acting_action_mse"] > 0 for m in reports[1:])  # then the student acts
    totals = [m["pairs_total"] for m in reports]
    assert totals == [reports[0]["pairs_this_round"] * (r + 1) for r in range(4)]
    for r, m in enumerate(reports):
        agg = AggregateSet(smoke_repro / f"artifacts/dagger/round_{r}/aggregate")
        assert agg.num_pairs == m["pairs_total"] and sorted(agg.rounds) == list(range(r + 1))
    student, state = load_actor(smoke_repro / "artifacts/dagger/round_3/student.pt")
    assert state["round"] == 3 and type(student).__name__ == "UnifiedModel"
    # the student's action std is the experts' learned one (mean per action), not their initial 0.3: fine-tuning's
    # PPO starts from it and Eq. 7 never trains it
    skills = ("walk", "turn", "backward", "run")
    experts = [load_actor(smoke_repro / f"artifacts/experts/{s}/model.pt")[0] for s in skills]
    learned = torch.stack([e.distribution.std_param.detach() for e in experts]).mean(0)
    assert torch.allclose(student.distribution.std_param.detach(), learned) and not torch.allclose(
        learned, torch.full_like(learned, 0.3), rtol=0, atol=1e-7
    )


def test_finetune_selects_a_round_and_continues_the_student(smoke_repro):
    from uniexo.rl.checkpoint import load_actor

    report = json.loads((smoke_repro / "reports/finetune.json").read_text())
    rounds = [row["round"] for row in report["selection"]]
    assert rounds == [0, 1, 2, 3] and report["start_round"] in rounds
    best = max(report["selection"], key=lambda row: (row["track_rate"], row["coverage"], row["round"]))
    assert report["start_round"] == best["round"]
    assert report["set/clips/items"] >= 4 and report["set/sequences/items"] >= 1
    assert report["iterations"] == 2 and "train/steps_per_s" not in report
    policy, state = load_actor(smoke_repro / "artifacts/finetune/model.pt")
    assert type(policy).__name__ == "UnifiedModel" and state["start_round"] == report["start_round"]


def test_rollouts_are_recorded_and_the_predictor_is_trained_on_them(smoke_repro):
    from uniexo.policies.exo_controller import load_checkpoint
    from uniexo.predictor.rollouts import read_rollouts

    recorded = json.loads((smoke_repro / "reports/record_rollouts.json").read_text())
    rollouts = read_rollouts(smoke_repro / "artifacts/rollouts")
    assert len(rollouts) == recorded["rollouts"] and sum(r.steps for r in rollouts) == recorded["rows"]
    assert {r.split for r in rollouts} == {"train", "validation"} and recorded["rollouts/sequence"] >= 1
    assert all(recorded[f"peak_moment_nm/{s}"] > 0 for s in ("walk", "turn", "backward", "run"))
    assert recorded["inverse_dynamics/frames"] > 0
    report = json.loads((smoke_repro / "reports/predictor.json").read_text())
    ck = load_checkpoint(smoke_repro / "artifacts/predictor/model.pt")
    assert ck.meta["domain_randomization"] is True and ck.config.input_dim == 122
    assert ck.meta["skill_peaks_nm"]["walk"] == report["peak_moment_nm/walk"]
    for condition in ("clean", "randomized"):
        assert report[f"val/{condition}/all/mse"] >= 0 and report[f"val/smoothness/{condition}"] > 0
    assert (smoke_repro / "reports/figures/predictor_moments.png").stat().st_size > 0


def test_coadapt_trains_both_actors_from_their_starts_and_reports_eq9(smoke_repro):
    import torch

    from uniexo.envs.exo.rewards import TERMS
    from uniexo.policies.exo_controller import load_checkpoint
    from uniexo.rl.checkpoint import load_actor

    report = json.loads((smoke_repro / "reports/coadapt.json").read_text())
    assert report["iterations"] == 2 and [h["iteration"] for h in report["history"]] == [1, 2]
    for key in ("eta_plus", "eta_plus_initial", "mean_exo_reward", "mean_human_reward"):
        assert isinstance(report[key], float), key
    assert all(f"train/reward/{t}" in report for t in TERMS) and "train/steps_per_s" not in report
    human, _ = load_actor(smoke_repro / "artifacts/coadapt/human.pt")
    assert type(human).__name__ == "UnifiedModel"
    exo = load_checkpoint(smoke_repro / "artifacts/coadapt/exo.pt")
    start = load_checkpoint(smoke_repro / "artifacts/predictor/model.pt")
    assert exo.config.tau_max == 15.0 and exo.config.window_samples == start.config.window_samples
    assert not torch.equal(exo.model.mlp[0].weight, start.model.mlp[0].weight)  # the update moved the exo actor
    assert (smoke_repro / "artifacts/coadapt/critic.pt").exists()


def test_evaluate_reports_every_table_and_figure_and_chromium_loads_them(smoke_repro, tmp_path):
    from mlflow.tracking import MlflowClient

    from tests.dashboard import chromium

    human = json.loads((smoke_repro / "reports/metrics/human.json").read_text())
    assert set(human) >= {"experts", "distilled", "unified", "distilled_round"}
    for stage in ("experts", "distilled", "unified"):
        assert {"walk", "turn", "backward", "run", "mean"} <= set(human[stage])
        assert 0.0 <= human[stage]["mean"]["coverage"] <= 1.0 and human[stage]["mean"]["mpjpe_mm"] > 0
    robustness = json.loads((smoke_repro / "reports/metrics/robustness.json").read_text())
    assert set(robustness["push_upright_rate"]["unified"]) == {"0", "60"}  # the smoke impulses
    assert robustness["stitched"]["episodes"] >= 1
    exo = json.loads((smoke_repro / "reports/metrics/exo.json").read_text())
    assert set(exo) == {"stage1", "stage2"}
    figures = {p.name for p in (smoke_repro / "reports/figures/evaluate").iterdir()}
    assert {
        "gait_cycle.png",
        "muscle_activation.png",
        "push_robustness.png",
        "latent_lda.png",
        "exo_cycle.png",
        "work_loops.png",
    } <= figures
    page = (smoke_repro / "reports/index.html").read_text()
    assert (
        "Walk (paper)" in page
        and "Profile <b>smoke</b>" in page
        and page.count("data:image/") == sum(n.endswith((".png", ".gif")) for n in figures)
    )
    client = MlflowClient(tracking_uri=f"sqlite:///{smoke_repro / 'mlflow.db'}")
    exp = client.get_experiment_by_name("uniexo")
    (run,) = client.search_runs([exp.experiment_id], "tags.`dvc.stage` = 'evaluate'")
    (finetune,) = client.search_runs([exp.experiment_id], "tags.`dvc.stage` = 'finetune'")
    assert run.data.tags["uniexo.evaluated.finetune"] == finetune.info.run_id
    assert run.data.metrics["human/unified/mean/coverage"] == human["unified"]["mean"]["coverage"]
    if chromium() is not None:
        from tests.eval.report_probe import figures_loaded

        loaded = figures_loaded(smoke_repro / "reports/index.html", tmp_path)
        assert loaded and all(loaded), loaded


def test_export_bundles_the_coadapted_controller_and_deploy_plans_offline(smoke_repro):
    from uniexo_pi.bundle import verify_bundle

    export = json.loads((smoke_repro / "reports/export.json").read_text())
    assert export["controller"] == "coadapt" and export["parity_max_abs_err"] <= 1e-5
    assert verify_bundle(smoke_repro / "artifacts/export/bundle")["bundle_sha256"] == export["bundle_sha256"]
    deploy = json.loads((smoke_repro / "reports/deploy.json").read_text())
    assert deploy["mode"] == "plan" and deploy["host"] == "" and deploy["bundle_sha256"] == export["bundle_sha256"]
    assert deploy["checks"]["hil"]["passed"] and deploy["plan"]["commands"]
