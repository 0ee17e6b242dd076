"""A checkpoint names no code: only the project's model and distribution classes are built from one."""

from __future__ import annotations

import copy

import pytest
import torch

from tests.rl.fake_env import FakeVecEnv, tiny_config
from uniexo.errors import InputError

CALLS: list = []


def canary(*args, **kwargs):
    """What a crafted checkpoint would have run (os.system, say): it must never be called."""
    CALLS.append((args, kwargs))
    return torch.nn.Identity()


CANARY = "tests.rl.test_checkpoint:canary"


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    from uniexo.rl.checkpoint import save_policy
    from uniexo.rl.trainer import PpoTrainer

    trainer = PpoTrainer(FakeVecEnv(seed=1), tiny_config(iterations=1), "cpu", seed=0, echo=lambda m: None)
    path = save_policy(trainer, tmp_path_factory.mktemp("ck") / "model.pt")
    return torch.load(path, weights_only=True)


def _crafted(policy, edit):
    state = copy.deepcopy(policy)
    edit(state)
    return state


EDITS = {
    "model_class": lambda s: s.__setitem__("model_class", CANARY),
    "model_kwargs.distribution_cfg.class_name": lambda s: s["model_kwargs"]["distribution_cfg"].__setitem__(
        "class_name", CANARY
    ),
}


@pytest.mark.parametrize("field", sorted(EDITS))
def test_a_checkpoint_naming_other_code_is_refused_unrun(policy, tmp_path, field):
    """Was: `resolve_callable` imported and called whatever the file named, with the file's arguments."""
    from uniexo.rl.checkpoint import build_actor, load_actor

    path = tmp_path / "model.pt"
    torch.save(_crafted(policy, EDITS[field]), path)
    CALLS.clear()
    with pytest.raises(InputError) as err:
        load_actor(path)
    assert err.value.field == field and err.value.where == str(path) and CANARY in str(err.value)
    with pytest.raises(InputError):
        build_actor(_crafted(policy, EDITS[field]))
    assert CALLS == []


@pytest.mark.parametrize("field", sorted(EDITS))
def test_the_trainer_refuses_a_start_actor_naming_other_code(policy, field):
    from uniexo.rl.trainer import PpoTrainer

    CALLS.clear()
    with pytest.raises(InputError) as err:
        PpoTrainer(FakeVecEnv(seed=2), tiny_config(), "cpu", echo=lambda m: None, actor=_crafted(policy, EDITS[field]))
    assert err.value.field == field and CALLS == []


def test_the_coadapt_actor_refuses_a_human_or_exo_head_naming_other_code(policy):
    from uniexo.coadapt.actor import MODEL_CLASS
    from uniexo.rl.checkpoint import check_classes

    human = {k: policy[k] for k in ("model_class", "model_kwargs", "obs_groups", "num_actions")}
    joint = {
        "model_class": MODEL_CLASS,
        "model_kwargs": {"human": human, "exo": {}, "distribution_cfg": {"class_name": "GaussianDistribution"}},
    }
    check_classes(joint, "x")  # the project's own classes pass
    bad = copy.deepcopy(joint)
    bad["model_kwargs"]["human"]["model_class"] = CANARY
    with pytest.raises(InputError) as err:
        check_classes(bad, "x")
    assert err.value.field == "model_kwargs.human.model_class"
    bad = copy.deepcopy(joint)
    bad["model_kwargs"]["distribution_cfg"]["class_name"] = CANARY
    with pytest.raises(InputError) as err:
        check_classes(bad, "x")
    assert err.value.field == "model_kwargs.distribution_cfg.class_name"


def test_every_class_the_project_writes_is_allowed():
    from uniexo.coadapt.actor import MODEL_CLASS as COADAPT_CLASS
    from uniexo.coadapt.actor import exo_distribution_cfg
    from uniexo.rl.checkpoint import DISTRIBUTION_CLASSES, EXPERT_CLASS, MODEL_CLASSES
    from uniexo.rl.config import MODEL_CLASS
    from uniexo.training.student import STUDENT_CLASS

    assert {EXPERT_CLASS, MODEL_CLASS, STUDENT_CLASS, COADAPT_CLASS} <= MODEL_CLASSES
    assert exo_distribution_cfg(1.0)["class_name"] in DISTRIBUTION_CLASSES
