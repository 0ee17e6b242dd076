"""The libraries' terminal output: muted by default, all of it with UNIEXO_VERBOSE=1; warnings untouched."""

from __future__ import annotations

import pytest

from uniexo import console


@pytest.mark.parametrize(("value", "expected"), [("1", True), ("true", True), ("0", False), ("", False)])
def test_verbose_reads_the_environment(value, expected):
    assert console.verbose({console.VERBOSE_ENV: value}) is expected
    assert console.verbose({}) is False


@pytest.fixture
def libraries():
    import rsl_rl.algorithms.ppo
    import rsl_rl.utils.utils
    import warp
    from mjlab.envs import manager_based_rl_env

    level, printer = warp.config.log_level, manager_based_rl_env.print_info
    yield warp, manager_based_rl_env, rsl_rl.utils.utils
    warp.config.log_level, manager_based_rl_env.print_info = level, printer
    for module in (rsl_rl.algorithms.ppo, rsl_rl.utils.utils):
        module.__dict__.pop("print", None)


def _obs():
    import torch
    from tensordict import TensorDict

    return TensorDict({g: torch.zeros(1, 2) for g in ("proprio", "reference")}, batch_size=[1])


def test_quiet_libraries_mutes_warp_loads_mjlab_tables_and_rsl_rl_printouts(libraries, monkeypatch, capsys):
    warp, rl_env, rsl_utils = libraries
    monkeypatch.delenv(console.VERBOSE_ENV, raising=False)
    warp.config.log_level = warp.LOG_INFO
    console.quiet_libraries()
    assert warp.config.log_level == warp.LOG_WARNING
    rl_env.print_info("[INFO] <RewardManager> contains 6 active terms.")
    groups = rsl_utils.resolve_obs_groups(_obs(), {"actor": ["proprio"], "critic": ["reference"]}, ["actor"])
    assert groups["actor"] == ["proprio"]  # it still works ...
    assert capsys.readouterr().out == ""  # ... silently


def test_verbose_keeps_their_output(libraries, monkeypatch, capsys):
    warp, rl_env, rsl_utils = libraries
    monkeypatch.delenv(console.VERBOSE_ENV, raising=False)
    console.quiet_libraries()  # a first env, quiet; then the user asks for everything
    monkeypatch.setenv(console.VERBOSE_ENV, "1")
    console.quiet_libraries()
    assert warp.config.log_level == warp.LOG_INFO
    rl_env.print_info("Setting seed: 3")
    rsl_utils.resolve_obs_groups(_obs(), {"actor": ["proprio"], "critic": ["reference"]}, ["actor"])
    out = capsys.readouterr().out
    assert "Setting seed: 3" in out and "Resolved observation sets" in out
