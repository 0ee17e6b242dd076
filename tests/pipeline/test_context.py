"""stage_main: one StageContext per stage, the foreach item from argv, params logged, bad input exits 2."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from uniexo.pipeline.common import check_writable, stage_main
from uniexo.pipeline.context import StageContext


@pytest.fixture
def checkout(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    (tmp_path / "params.yaml").write_text("profile: smoke\nseed: 3\nstitch:\n  num_sequences: 5\n")
    return tmp_path


def test_foreach_item_from_argv_and_section(checkout, monkeypatch, capsys):
    seen: list[StageContext] = []
    monkeypatch.setattr(sys, "argv", ["stages/stitch.py", "walk"])
    stage_main("stitch", seen.append)
    (ctx,) = seen
    assert (ctx.stage, ctx.name, ctx.item) == ("stitch@walk", "stitch", "walk")
    assert ctx.section is ctx.cfg.stitch and ctx.section.num_sequences == 5 and ctx.cfg.seed == 3
    ctx.log("hello")
    assert "[stitch@walk] hello" in capsys.readouterr().out

    from mlflow.tracking import MlflowClient

    run = MlflowClient(tracking_uri=f"sqlite:///{checkout / 'mlflow.db'}").get_run(ctx.run.run_id)
    assert run.data.params["profile"] == "smoke" and run.data.params["seed"] == "3"
    assert run.data.params["stitch.num_sequences"] == "5"
    assert run.data.tags["uniexo.stage"] == "stitch@walk"


def test_plain_stage_without_a_section(checkout, monkeypatch):
    seen: list[StageContext] = []
    monkeypatch.setattr(sys, "argv", ["stages/train_predictor.py"])
    stage_main("train_predictor", seen.append)  # its params are the `predictor` section, read by name
    assert seen[0].item is None and seen[0].section is None and seen[0].stage == "train_predictor"


def test_input_error_exits_2_with_one_line(checkout, monkeypatch, capsys):
    from uniexo.errors import InputError

    def body(ctx):
        raise InputError("artifacts/experts/walk/model.pt", "missing", field="checkpoint")

    monkeypatch.setattr(sys, "argv", ["stages/train_expert.py", "walk"])
    with pytest.raises(SystemExit) as stop:
        stage_main("train_expert", body)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    (line,) = [ln for ln in err.splitlines() if "error" in ln.lower()]
    assert line.startswith("uniexo train_expert@walk: error:") and "model.pt [checkpoint]: missing" in line


def test_check_writable_names_the_folder(tmp_path):
    from uniexo.errors import InputError

    check_writable(tmp_path / "new" / "deeper")  # creatable: fine, and nothing is created yet
    assert not (tmp_path / "new").exists()
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match=r"\[--out\]: cannot be created: .*file is a file"):
        check_writable(tmp_path / "file" / "out")
    with pytest.raises(InputError, match="not writable"):
        check_writable(Path("/proc/self/out"))


def test_a_stage_start_removes_the_temp_folder_a_killed_run_of_it_left(checkout, monkeypatch, capsys):
    """A killed DAgger round leaves `.round_0.pid<N>-<host>.<x>.tmp` (gigabytes at paper sizes): the next start of
    the stage removes it before doing anything else, not only the next write into that folder."""
    from uniexo.io import _host_tag

    (checkout / "dvc.yaml").write_text(
        "stages:\n  dagger:\n    foreach: [0]\n    do:\n      cmd: x\n      outs:\n"
        "        - artifacts/dagger/round_${item}\n"
    )
    left = checkout / "artifacts" / "dagger" / f".round_0.pid999999999-{_host_tag()}.abc.tmp"
    (left / "round_0" / "aggregate").mkdir(parents=True)
    monkeypatch.setattr(sys, "argv", ["stages/dagger.py", "0"])
    stage_main("dagger", lambda ctx: None)
    assert not left.exists() and "removed 1 temp folder(s)" in capsys.readouterr().out


def test_a_non_finite_training_value_exits_1_with_one_line(checkout, monkeypatch, capsys):
    from uniexo.errors import NonFiniteError

    def body(ctx):
        raise NonFiniteError("dagger@1: epoch 2: student is not finite (3 of 9 values NaN or infinite)")

    monkeypatch.setattr(sys, "argv", ["stages/dagger.py", "1"])
    with pytest.raises(SystemExit) as stop:
        stage_main("dagger", body)
    assert stop.value.code == 1 and "Traceback" not in capsys.readouterr().err


def test_a_spent_time_budget_exits_3_writing_no_outputs(checkout, monkeypatch, capsys):
    from uniexo.errors import TimeBudgetReached

    def body(ctx):
        raise TimeBudgetReached(ctx.stage, 7, 100, "artifacts/training-state/train_expert@walk/last.pt")

    monkeypatch.setattr(sys, "argv", ["stages/train_expert.py", "walk"])
    with pytest.raises(SystemExit) as stop:
        stage_main("train_expert", body)
    err = capsys.readouterr().err
    assert stop.value.code == 3 and "Traceback" not in err and "after iteration 7 of 100" in err
