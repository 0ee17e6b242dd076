"""The seams into mjlab / MuJoCo Warp / rsl_rl internals: pinned versions, each seam's test exists."""

from __future__ import annotations

import ast
from importlib.metadata import version
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_installed_versions_equal_the_pins_the_seams_were_tested_against():
    from uniexo.envs.seams import PINS

    wrong = {pkg: (version(pkg), pin) for pkg, pin in PINS.items() if version(pkg) != pin}
    assert not wrong, (
        f"installed != pinned {wrong}: the private APIs listed in src/uniexo/envs/seams.py may have "
        "changed; run the test beside each seam there before trusting the env"
    )


def test_pins_match_pyproject():
    import tomllib

    from uniexo.envs.seams import PINS

    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    pinned = dict(d.split("==") for d in deps if "==" in d)
    assert {k: pinned[k] for k in PINS} == PINS


@pytest.mark.parametrize("seam", __import__("uniexo.envs.seams", fromlist=["SEAMS"]).SEAMS, ids=lambda s: s[1])
def test_every_seam_names_code_and_a_test_that_exist(seam):
    _, where, test = seam
    module, _, name = where.partition(":")
    source = (ROOT / "src" / "uniexo" / module).read_text()
    top = name.split(".")[0]
    assert f"def {top}" in source or f"class {top}" in source, f"{where}: not found"
    path, _, func = test.partition("::")
    tree = ast.parse((ROOT / path).read_text())
    assert func in {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}, f"{test}: no such test"


def test_training_vec_env_reports_every_reward_term():
    """`reward_manager._step_reward` has one column per active term, in `active_terms` order."""
    import torch
    from mjlab.managers.reward_manager import RewardManager

    src = Path(__import__("inspect").getsourcefile(RewardManager)).read_text()
    assert "self._step_reward = torch.zeros(" in src and "len(self._term_names)" in src
    from uniexo.rl.vecenv import reward_term_means

    manager = type("R", (), {"_step_reward": torch.tensor([[1.0, 3.0], [3.0, 5.0]])})()
    step = reward_term_means(manager, ["a", "b"])
    assert {k: float(v) for k, v in step.items()} == {"reward/a": 2.0, "reward/b": 4.0}
