"""Resume continues only the run a training state belongs to (`uniexo.rl.resume`)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from tests.rl.fake_env import FakeVecEnv, tiny_config
from uniexo.errors import InputError
from uniexo.rl.resume import identity_differences, resume_or_start, run_identity


def _trainer(cfg=None):
    from uniexo.rl.trainer import PpoTrainer

    return PpoTrainer(FakeVecEnv(seed=3), cfg or tiny_config(), "cpu", seed=7, echo=lambda m: None)


def _identity(cfg, data):
    return run_identity({"section": cfg, "seed": 7}, [data], code="code-v1")


def _finished_run(tmp_path, cfg, data):
    trainer = _trainer(cfg)
    state = resume_or_start(trainer, tmp_path / "state", False, _identity(cfg, data), print)
    trainer.learn(2, checkpoint_dir=state)
    return trainer


def test_a_changed_learning_rate_or_input_is_refused_naming_the_difference(tmp_path):
    data = tmp_path / "train.parquet"
    data.write_bytes(b"clips v1")
    cfg = tiny_config()
    _finished_run(tmp_path, cfg, data)

    faster = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, learning_rate=cfg.ppo.learning_rate * 10))
    with pytest.raises(InputError, match=r"section\.ppo\.learning_rate") as err:
        resume_or_start(_trainer(faster), tmp_path / "state", True, _identity(faster, data), print)
    assert "last.pt" in str(err.value) and "resume: false" in str(err.value)

    data.write_bytes(b"clips v2: one more clip")
    with pytest.raises(InputError, match=r"inputs\..*train\.parquet changed"):
        resume_or_start(_trainer(cfg), tmp_path / "state", True, _identity(cfg, data), print)


def test_the_same_run_resumes_and_more_iterations_continue_it(tmp_path):
    data = tmp_path / "train.parquet"
    data.write_bytes(b"clips v1")
    cfg = tiny_config()
    first = _finished_run(tmp_path, cfg, data)
    longer = dataclasses.replace(cfg, iterations=cfg.iterations + 2)  # how long is not what the run is
    lines = []
    again = _trainer(longer)
    resume_or_start(again, tmp_path / "state", True, _identity(longer, data), lines.append)
    assert again.iteration == first.iteration == 2 and "resumed from" in lines[0]
    assert all(torch.equal(a, b) for a, b in zip(again.alg.actor.parameters(), first.alg.actor.parameters()))


def test_no_state_is_said_and_a_fresh_run_moves_the_old_state_aside(tmp_path):
    data = tmp_path / "train.parquet"
    data.write_bytes(b"clips v1")
    cfg = tiny_config()
    lines = []
    resume_or_start(_trainer(cfg), tmp_path / "none", True, _identity(cfg, data), lines.append)
    assert "no training state" in lines[0]
    _finished_run(tmp_path, cfg, data)
    state = tmp_path / "state"
    old = (state / "last.pt").read_bytes()
    lines.clear()
    resume_or_start(_trainer(cfg), state, False, _identity(cfg, data), lines.append)
    assert not (state / "last.pt").exists()  # a later `resume: true` cannot pick it up ...
    assert (state / "previous.pt").read_bytes() == old and str(state / "previous.pt") in lines[0]  # ... but it is kept


def test_a_fresh_run_that_fails_before_saving_loses_no_earlier_state(tmp_path):
    """Was: `resume: false` deleted last.pt at stage start, so one failed `dvc repro` threw away a long run."""
    data = tmp_path / "train.parquet"
    data.write_bytes(b"clips v1")
    cfg = tiny_config()
    _finished_run(tmp_path, cfg, data)
    state = tmp_path / "state"
    old = (state / "last.pt").read_bytes()
    for _ in range(2):  # two fresh runs in a row that both fail at their first iteration
        trainer = _trainer(cfg)
        resume_or_start(trainer, state, False, _identity(cfg, data), print)

        def broken(*a, **k):
            raise RuntimeError("first iteration failed")

        trainer.alg.update = broken
        with pytest.raises(RuntimeError):
            trainer.learn(2, checkpoint_dir=state)
    assert (state / "previous.pt").read_bytes() == old


def test_the_identity_holds_the_library_versions():
    from uniexo.rl.resume import LIBRARIES

    identity = run_identity({"seed": 1}, [], code="c")
    assert set(identity["libraries"]) == set(LIBRARIES) and identity["libraries"]["torch"] == torch.__version__
    other = {**identity, "libraries": {**identity["libraries"], "mjlab": "0.0.1"}}
    assert identity_differences(identity, other)[0].startswith("libraries.mjlab:")


def test_a_state_without_identity_differs():
    assert identity_differences(None, {"config": {}})[0].startswith("(the state records no run identity")
    a = {"config": {"s": {"gamma": 0.99}}, "inputs": {}, "code": "x"}
    assert identity_differences(a, a) == []
    assert identity_differences(a, {**a, "code": "y"}) == ["code: 'x' -> 'y'"]


def test_a_time_budget_saves_the_state_and_a_resumed_run_ends_bit_for_bit(tmp_path):
    """`max_minutes` stops after the iteration that would let the next one overrun it, with the state saved; the
    resumed run (the budget lifted, as the next call does) ends where a straight run ends."""
    from uniexo.errors import TimeBudgetReached

    straight = _trainer(tiny_config(iterations=4))
    straight.learn()
    budgeted = _trainer(dataclasses.replace(tiny_config(iterations=4), max_minutes=1e-7))
    with pytest.raises(TimeBudgetReached, match=r"after iteration 1 of 4.*resume: true") as stop:
        budgeted.learn(checkpoint_dir=tmp_path)
    assert stop.value.iteration == 1 and (tmp_path / "last.pt").exists()
    resumed = _trainer(tiny_config(iterations=4))
    resumed.load(tmp_path / "last.pt")
    resumed.learn()
    for a, b in zip(straight.alg.actor.parameters(), resumed.alg.actor.parameters()):
        assert torch.equal(a, b)
