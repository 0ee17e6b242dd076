"""Each stage's start line says what it will do at what size, from only the params sections it loads."""

from __future__ import annotations

import pytest

from tests.conftest import REPO
from uniexo.config import load_config
from uniexo.dev.deps import stages as dvc_stages
from uniexo.pipeline.dvcfile import params_sections
from uniexo.pipeline.plan import PLANS, start_line

STAGES = sorted(dvc_stages(REPO))


def test_every_stage_has_a_plan():
    assert {name.split("@")[0] for name in STAGES} == set(PLANS)


@pytest.mark.parametrize("stage", STAGES)
def test_start_line_reads_only_what_the_stage_loads(stage):
    name, _, item = stage.partition("@")
    cfg = load_config(REPO / "params.yaml", sections=params_sections(stage, REPO))  # others raise on access
    line = start_line(name, item or None, cfg)
    assert line.startswith(f"{stage}: ") and line.endswith(f" ({cfg.profile})")
    assert "starting" not in line and len(line) <= 140, line


def test_start_lines_name_the_sizes():
    cfg = load_config(REPO / "params.yaml", overrides={"profile": "smoke"})
    expert = start_line("train_expert", "walk", cfg)
    t = cfg.train_expert
    assert f"{cfg.env.num_envs} envs x {t.num_steps_per_env} steps x {t.iterations} iterations" in expert
    assert "walk training clips" in expert
    assert start_line("dagger", "0", cfg).startswith("dagger@0: DAgger round 1 of 4: the experts act")
    assert "the student acts" in start_line("dagger", "3", cfg)
    assert "no host: no network" in start_line("deploy", None, cfg)
