"""A reward term is one registry entry beside its function (`envs.reward_terms`): a new term needs its entry and
its params.yaml line and nothing else; params name terms the registry knows; the terms' own numbers and the
task's values reach the function by name, in registry order."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from tests.conftest import REPO
from uniexo.config import load_config
from uniexo.envs import rewards
from uniexo.envs.exo import rewards as exo_rewards
from uniexo.envs.reward_terms import RewardTerm, mjlab_terms
from uniexo.errors import InputError

PARAMS = REPO / "params.yaml"


def _params(tmp_path, edit) -> object:
    raw = yaml.safe_load(PARAMS.read_text())
    edit(raw)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def foot_slip(env, alpha: float):  # a made-up new term
    return alpha


def test_a_new_term_is_its_registry_entry_and_its_params_line(monkeypatch, tmp_path):
    from uniexo.envs.imitation_env_cfg import make_imitation_env_cfg
    from uniexo.motion.synthetic.reference import synthetic_clip
    from uniexo.training.task import build_task

    monkeypatch.setitem(rewards.TERMS, "foot_slip", RewardTerm(foot_slip, 0.3, {"alpha": 2.0}))
    with pytest.raises(InputError) as info:  # the registry has it, params.yaml not yet
        load_config(PARAMS, sections=("env",))
    assert info.value.field == "env.rewards.foot_slip" and "no value" in info.value.problem

    path = _params(tmp_path, lambda raw: raw["env"]["rewards"].update(foot_slip=[0.7, 9.0]))
    env = load_config(path, sections=("env",)).env
    clips = [synthetic_clip("walk_a", 1.0, speed=1.0, skill="walk")]
    cfg = make_imitation_env_cfg(build_task(env, clips, seed=0), clips)
    assert list(cfg.rewards)[-1] == "foot_slip"  # after the paper's terms, as the registry orders them
    term = cfg.rewards["foot_slip"]
    assert (term.func, term.weight, term.params) == (foot_slip, 0.7, {"alpha": 9.0})  # params.yaml's values


@pytest.mark.parametrize(
    "edit, key, problem",
    [
        (lambda r: r["env"]["rewards"].update(bogus=[1.0, 1.0]), "env.rewards.bogus", "not a reward term"),
        (lambda r: r["env"]["rewards"].pop("upright"), "env.rewards.upright", "no value"),
        (lambda r: r["env"]["rewards"].update(upright=[0.1]), "env.rewards.upright", "expected 2 items"),
        (
            lambda r: r["coadapt"]["exo"]["rewards"]["exo_power"].pop("gain"),
            "coadapt.exo.rewards.exo_power",
            "expected the keys ['gain', 'regularizer', 'weight']",
        ),
        (
            lambda r: r["coadapt"]["exo"]["rewards"]["exo_offload"].update(alpha=-0.1),
            "coadapt.exo.rewards.exo_offload.alpha",
            ">= 0",
        ),
        (
            lambda r: r["coadapt"]["exo"]["rewards"].update(exo_power_typo={"weight": 1.0}),
            "coadapt.exo.rewards.exo_power_typo",
            "not a reward term",
        ),
    ],
)
def test_params_name_the_registrys_terms_with_their_own_numbers(tmp_path, edit, key, problem):
    path = _params(tmp_path, edit)
    with pytest.raises(InputError) as info:
        load_config(path, sections=("env", "coadapt"))
    assert info.value.field == key and problem in info.value.problem
    assert str(path) in str(info.value)


def test_terms_get_their_numbers_and_the_context_they_ask_for_in_registry_order():
    def a(env, alpha):
        pass

    def b(env, gain, omega_scale):
        pass

    terms = {"a": RewardTerm(a, 1.0, {"alpha": 1.0}), "b": RewardTerm(b, 2.0, {"gain": 0.5}, switch="b_on")}
    values = {"b": (-3.0, {"gain": 0.1}), "a": (0.5, {"alpha": 7.0})}
    context = {"omega_scale": 8.0, "hip_columns": (1, 2)}
    on = mjlab_terms(terms, values, context, flags={"b_on": True})
    assert list(on) == ["a", "b"]
    assert (on["a"].weight, on["a"].params) == (0.5, {"alpha": 7.0})  # no context it does not take
    assert (on["b"].weight, on["b"].params) == (-3.0, {"gain": 0.1, "omega_scale": 8.0})
    assert list(mjlab_terms(terms, values, context, flags={"b_on": False})) == ["a"]


def test_the_root_velocity_term_is_switched_by_the_task():
    assert rewards.TERMS["root_velocity"].switch == "root_velocity_reward"
    assert [n for n, t in rewards.TERMS.items() if t.switch] == ["root_velocity"]
    assert all(t.switch is None for t in exo_rewards.TERMS.values())


def test_the_params_sections_load_the_registries_without_the_simulator():
    """The registries sit beside the mjlab terms, which take the simulator state lazily: loading `env` and
    `coadapt` (as every stage's start does) imports neither mujoco, mjlab nor warp."""
    probe = (
        "import sys; from uniexo.config import load_config; "
        f"load_config({str(PARAMS)!r}, sections=('env', 'coadapt')); "
        "print(','.join(m for m in ('mujoco', 'mjlab', 'warp') if m in sys.modules))"
    )
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.strip()
    assert loaded == ""
