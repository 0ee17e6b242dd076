"""reports/index.html: Tables II/III beside the paper's, every figure embedded, and rendered by headless Chromium."""

from __future__ import annotations

import numpy as np
import pytest

from tests.dashboard import chromium, screenshot
from uniexo.config import load_config
from uniexo.eval import figures, paper
from uniexo.eval.report import build_report, write_report


def _metrics(with_exo: bool) -> dict:
    row = {
        "track_rate": 0.5,
        "track_full_rate": 0.25,
        "upright_rate": 0.75,
        "coverage": 0.9,
        "mpjpe_mm": 31.25,
        "world_error_mm": 101.0,
    }
    human = {s: {k: dict(row) for k in ("walk", "turn", "backward", "run", "mean")} for s in paper.TABLE_II}
    metrics = {
        "human": {**human, "distilled_round": 3},
        "robustness": {
            "push_upright_rate": {"unified": {"0": 1.0, "60": 0.25}},
            "stitched": {"no_fall_rate": 0.9, "track_rate": 0.5, "coverage": 0.8, "episodes": 10},
        },
        "gait": {"walk": {"cycles_policy": 3, "cycles_reference": 4, "stance_policy": 0.55, "stance_reference": 0.6}},
    }
    if with_exo:
        m = {"p_plus_w": 6.0, "p_minus_w": 0.4, "eta_plus": 0.944, "steps": 100}
        metrics["exo"] = {"stage1": {"walk": m}, "stage2": {"walk": m}}
    return metrics


@pytest.fixture()
def figure_dir(tmp_path):
    out = tmp_path / "figures"
    figures.plot_push({"unified": {"0": 1.0, "60": 0.25}}, paper.PUSH_UPRIGHT, out / "push_robustness.png")
    points = np.random.default_rng(0).normal(size=(20, 3))
    figures.plot_latent(points, ["walk", "run"] * 10, None, out / "latent_lda.png")
    from PIL import Image

    frames = [Image.fromarray(np.full((32, 48, 3), 40 * i, np.uint8)) for i in range(3)]
    frames[0].save(out / "motion_walk.gif", save_all=True, append_images=frames[1:], duration=40, loop=0)
    frames[0].save(out / "keyframes_walk.png")
    return out


def test_tables_show_ours_beside_the_papers(figure_dir):
    cfg = load_config()
    page = build_report(cfg, _metrics(with_exo=True), figure_dir, "osmesa", commit="abc123")
    assert "Walk (ours)" in page and "Walk (paper)" in page and "Mean (paper)" in page
    assert "<td>50.0</td><td>25.0</td><td>75.0</td><td>90.0</td><td>31.2</td>" in page  # ours, in % and mm
    assert "<td>95.8</td><td>–</td><td>93.8</td><td>97.8</td><td>28.9</td>" in page  # the paper's expert walk row
    assert page.count("<th>Track.</th><th>Track. (full clip)</th><th>Upright</th>") == 3  # the stricter: own column
    assert "Track. (full clip), ours only: Track. and the episode ran to the clip's end" in page  # and the caption
    assert "6.0/0.4" in page and "94.4" in page and "walk (paper)" in page  # Table III, ours and the paper's
    assert "τ is the delivered torque τ_cmd: the command τ_exo = 15 N·m clip(M, -1, 1) after its 6 Hz low-pass" in page
    assert "abc123" in page and f"profile <b>{cfg.profile}</b>" in page and "&quot;evaluate&quot;" in page
    assert page.count("data:image/") == 4 and "keyframes_walk.png" in page and "motion_walk.gif" in page
    without = build_report(cfg, _metrics(with_exo=False), figure_dir)
    assert "Not in this run" in without and "walk (ours)" not in without
    assert build_report(cfg, _metrics(True), figure_dir, commit="x") == build_report(
        cfg, _metrics(True), figure_dir, commit="x"
    )


@pytest.mark.skipif(chromium() is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_chromium_loads_every_figure(figure_dir, tmp_path):
    from tests.eval.report_probe import figures_loaded

    html = write_report(tmp_path / "index.html", load_config(), _metrics(with_exo=True), figure_dir, "osmesa")
    loaded = figures_loaded(html, tmp_path)
    assert loaded == [True] * 4, loaded
    shot = screenshot(html.as_uri(), tmp_path / "report.png", budget_ms=5000, size="1300,2000")
    assert shot.stat().st_size > 20_000


def test_checkpoints_table_names_each_policy_and_its_training(figure_dir):
    from uniexo.pipeline.evaluate import checkpoint_row

    rows = [
        checkpoint_row("experts/walk", "artifacts/experts/walk/model.pt", {"iteration": 120, "total_steps": 49152000}),
        checkpoint_row("distilled", "artifacts/dagger/round3/student.pt", {"round": 3, "pairs": 10}),
        checkpoint_row("exo/stage2", "artifacts/coadapt/exo.pt", {"iteration": 7, "predictor_meta": {"epochs": 4}}),
    ]
    assert rows[1] == {"policy": "distilled", "file": "artifacts/dagger/round3/student.pt", "round": 3}
    assert rows[2] == {"policy": "exo/stage2", "file": "artifacts/coadapt/exo.pt", "iteration": 7}
    page = build_report(load_config(), _metrics(True), figure_dir, checkpoints=rows, device="cuda:0: NVIDIA H100")
    assert "<td>49,152,000</td>" in page and "<td>120</td>" in page and "artifacts/coadapt/exo.pt" in page
    assert "device <b>cuda:0: NVIDIA H100</b>" in page
    assert "Checkpoints evaluated" in page
    assert "Not recorded." in build_report(load_config(), _metrics(True), figure_dir)
