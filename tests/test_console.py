"""The libraries' terminal output: muted by default, all of it with UNIEXO_VERBOSE=1."""

from __future__ import annotations

import pytest

from uniexo import console


@pytest.mark.parametrize(("value", "expected"), [("1", True), ("true", True), ("0", False), ("", False)])
def test_verbose_reads_the_environment(value, expected):
    assert console.verbose({console.VERBOSE_ENV: value}) is expected
    assert console.verbose({}) is False


@pytest.fixture
def restored():
    import warp
    from mjlab.envs import manager_based_rl_env

    level, printer = warp.config.log_level, manager_based_rl_env.print_info
    yield warp, manager_based_rl_env
    warp.config.log_level, manager_based_rl_env.print_info = level, printer


def test_quiet_simulation_mutes_warp_loads_and_mjlab_tables(restored, monkeypatch, capsys):
    warp, rl_env = restored
    monkeypatch.delenv(console.VERBOSE_ENV, raising=False)
    warp.config.log_level = warp.LOG_INFO
    console.quiet_simulation()
    assert warp.config.log_level == warp.LOG_WARNING
    rl_env.print_info("[INFO] <RewardManager> contains 6 active terms.")
    assert capsys.readouterr().out == ""


def test_verbose_keeps_their_output(restored, monkeypatch, capsys):
    warp, rl_env = restored
    monkeypatch.setenv(console.VERBOSE_ENV, "1")
    warp.config.log_level = warp.LOG_INFO
    console.quiet_simulation()
    assert warp.config.log_level == warp.LOG_INFO
    rl_env.print_info("Setting seed: 3")
    assert "Setting seed: 3" in capsys.readouterr().out
