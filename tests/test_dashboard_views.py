"""The runs table opens on the "uniexo training" saved view: its columns are the ones a lab compares runs by."""

from __future__ import annotations

import pytest

from uniexo import tracking

VIEW_METRICS = [c[len("metrics.`") : -1] for c in tracking.RUNS_VIEW_COLUMNS if c.startswith("metrics.`")]


def test_view_metrics_are_ones_training_logs():
    """train/<k> and heldout/<k> come from the trainer's episode stats and the held-out summary (train_expert)."""
    from uniexo.eval.rollout import EpisodeResult, summarize
    from uniexo.rl.trainer import EpisodeStats

    episode = EpisodeResult(
        clip="c",
        skill="walk",
        episode=0,
        frames=10,
        steps=10,
        terminated=False,
        coverage=1.0,
        mean_tracking_error_m=0.0,
        mean_world_error_m=0.0,
        max_world_error_m=0.0,
        track=True,
    )
    logged = {
        *(f"train/{k}" for k in EpisodeStats(1, "cpu").summary()),
        *(f"heldout/{k}" for k in summarize([episode])),
        "steps_per_s",  # PpoTrainer, per iteration (step = iteration)
        "stage_seconds",  # pipeline.common.stage_main, every stage
    }
    assert VIEW_METRICS and set(VIEW_METRICS) <= logged


@pytest.mark.slow
def test_runs_page_opens_on_the_view_with_its_columns(tmp_path, monkeypatch):
    """Headless Chromium against `mlflow server` over a store of runs logged by StageRun (which saves the view)."""
    from mlflow.tracking import MlflowClient

    from tests.dashboard import chromium, mlflow_server, rendered_dom, table_column_ids

    if chromium() is None:
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    for i, skill in enumerate(("walk", "turn")):
        with _training_run(f"train_expert@{skill}") as run:
            run.log_metrics({m: 0.25 + i for m in VIEW_METRICS})
            run.log_metrics({"loss/value": 7.0})  # logged, not in the view
    exp_id = MlflowClient(tracking_uri=uri).get_experiment_by_name(tracking.experiment_name()).experiment_id
    with mlflow_server(uri, tmp_path / "artifacts") as url:
        view_url = tracking.runs_view_url(url, exp_id)
        assert view_url == run.runs_view_url().replace(tracking.UI_URL, url)  # what a stage prints
        on_view = rendered_dom(view_url, size="3200,1000")
        plain = rendered_dom(view_url.split("&viewStateShareKey=")[0], size="3200,1000")
    shown = table_column_ids(on_view)
    assert "Send your first trace" not in on_view and "Run Name" in on_view
    assert set(tracking.RUNS_VIEW_COLUMNS) <= shown, f"view columns missing: {set(tracking.RUNS_VIEW_COLUMNS) - shown}"
    assert "metrics.`loss/value`" not in shown
    assert "train_expert@turn" in on_view and tracking.RUNS_VIEW_NAME in on_view  # the stage tag's cells, the view
    assert not set(tracking.RUNS_VIEW_COLUMNS) & table_column_ids(plain)  # MLflow's default: none of them


def _training_run(stage: str) -> tracking.StageRun:
    """The StageRun a training stage makes (its params include the profile), outside any pipeline execution."""
    return tracking.StageRun(stage, params={"profile": "smoke", "seed": 0}, profile="smoke", execution=None)


def test_make_ui_prints_the_view_url():
    from pathlib import Path

    makefile = (Path(__file__).resolve().parents[1] / "Makefile").read_text()
    local = tracking.runs_view_url("sqlite:///mlflow.db", "1")  # the uniexo experiment of a local store
    assert f'echo "runs: {local}"' in makefile
