"""`uniexo summary` on the committed smoke outputs: at most 100 columns, every stage named, ran vs cached."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from uniexo import artifacts
from uniexo.pipeline.common import record_timing
from uniexo.pipeline.dvcfile import stages
from uniexo.summary import WIDTH, duration, stage_lines, summary

REPO = Path(__file__).resolve().parents[1]
STAGES = list(stages(REPO))


@pytest.fixture
def checkout(tmp_path) -> Path:
    """The committed smoke outputs (reports/, dvc.yaml, params.yaml) and no timings, as a fresh clone has them."""
    for name in ("dvc.yaml", "params.yaml"):
        shutil.copy2(REPO / name, tmp_path / name)
    shutil.copytree(REPO / "reports", tmp_path / "reports")
    return tmp_path


def test_summary_of_the_committed_outputs_fits_the_screen_and_names_every_stage(checkout):
    text = summary(checkout)
    lines = text.splitlines()
    assert max(map(len, lines)) <= WIDTH
    assert len(lines) <= 60  # one screen, with Tables II and III
    table = {line.split()[0]: line for line in lines if line.split() and line.split()[0] in STAGES}
    assert list(table) == STAGES  # every stage, in dvc.yaml's order
    for stage, line in table.items():
        assert " cached " in line, line  # a fresh clone ran nothing
        assert "no metrics yet" not in line and not line.rstrip().endswith(" -"), f"{stage} has no headline: {line}"
    assert "Table II" in text and "Table III" in text and "reports/index.html" in text and "make ui" in text


def test_headlines_read_the_metrics(checkout):
    walk = json.loads((checkout / artifacts.expert_metrics("walk")).read_text())
    rounds = [json.loads((checkout / artifacts.dagger_metrics(r)).read_text()) for r in range(4)]
    text = summary(checkout)
    assert f"held-out coverage {walk['heldout/coverage']:.3f}" in text
    for r, m in enumerate(rounds):
        assert f"student action MSE {m['student_action_mse_after']:.3f}" in text, r
    coadapt = json.loads((checkout / artifacts.stage_metrics("coadapt")).read_text())
    assert f"η⁺ {coadapt['eta_plus_initial']:.2f} -> {coadapt['eta_plus']:.2f}" in text


def test_ran_or_cached_from_the_timings_of_the_last_execution(checkout, monkeypatch):
    monkeypatch.chdir(checkout)
    monkeypatch.setenv("UNIEXO_EXECUTION", "first")  # the execution key of a `dvc repro` (uniexo.execution)
    record_timing("data", 2.0)
    record_timing("stitch", 3.0)
    monkeypatch.setenv("UNIEXO_EXECUTION", "second")
    record_timing("stitch", 75.0)
    by_stage = {s.stage: s for s in stage_lines(checkout)}
    assert (by_stage["stitch"].status, by_stage["stitch"].seconds) == ("ran", 75.0)
    assert (by_stage["data"].status, by_stage["data"].seconds) == ("cached", 2.0)  # an earlier execution
    assert by_stage["retarget"].status == "cached" and by_stage["retarget"].seconds is None
    later = json.loads((checkout / artifacts.stage_timing("stitch")).read_text())["finished"] + 1
    assert all(s.status == "cached" for s in stage_lines(checkout, since=later))  # `make repro`: nothing changed
    (checkout / artifacts.deploy_report()).unlink()
    assert {s.stage: s for s in stage_lines(checkout)}["deploy"].status == "not run"
    assert "1 ran (1 min 15 s)" in summary(checkout)


def test_durations():
    assert [duration(None), duration(4.3), duration(75), duration(3 * 3600 + 120)] == [
        "-",
        "4.3 s",
        "1 min 15 s",
        "3 h 02 min",
    ]


def test_cli_prints_it(checkout):
    r = subprocess.run(
        [sys.executable, "-m", "uniexo.cli", "summary", "--root", str(checkout), "--since", "0"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("uniexo pipeline, profile smoke") and "train_expert@run" in r.stdout
