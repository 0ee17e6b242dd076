"""Retraining the student on the aggregate set: Eq. 7 falls on a toy set whose teacher actions are a
fixed function of the observations; the latent starts each sequence at zeros."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

SIZES = {"reference": 4, "proprio": 3, "scan": 2}
T = 6


def _toy_rounds(n: int, r: int) -> dict:
    g = torch.Generator().manual_seed(r)
    obs = {k: torch.randn(n, T, s, generator=g) for k, s in SIZES.items()}
    w_ref = torch.linspace(-1, 1, SIZES["reference"] * 2).reshape(SIZES["reference"], 2)
    w_prop = torch.linspace(1, -1, SIZES["proprio"] * 2).reshape(SIZES["proprio"], 2)
    teacher = torch.tanh(obs["reference"] @ w_ref) + 0.5 * obs["proprio"] @ w_prop  # the skill reaches a via ref
    return {
        "obs": obs,
        "teacher_actions": teacher,
        "skill_id": torch.zeros(n, T, dtype=torch.long),
        "dones": torch.rand(n, T, generator=g) < 0.1,
    }


def _student(**kw):
    from uniexo.policies.unified import UnifiedModel

    torch.manual_seed(0)
    obs = TensorDict({k: torch.zeros(2, s) for k, s in SIZES.items()}, batch_size=[2])
    return UnifiedModel(
        obs, {"actor": list(SIZES)}, "actor", 2, latent_dim=4, encoder_hidden_dims=(32,), hidden_dims=(32, 32), **kw
    )


def test_eq7_falls_on_a_toy_aggregate(tmp_path):
    from uniexo.learning.aggregate import AggregateSet, append_round
    from uniexo.learning.distill import train_student

    append_round(tmp_path / "r0", 0, _toy_rounds(40, 0), shard_sequences=16)
    append_round(tmp_path / "r1", 1, _toy_rounds(24, 1), previous=tmp_path / "r0", shard_sequences=16)
    seen = []
    student = _student()
    history = train_student(
        student, AggregateSet(tmp_path / "r1"), epochs=30, batch_size=16, lr=3e-3, on_epoch=seen.append
    )
    assert len(history) == 30 and seen == history
    first, last = history[0], history[-1]
    assert first["sequences"] == 64 and first["pairs"] == 64 * T and first["batches"] == 4
    assert last["action_sq_error"] < 0.2 * first["action_sq_error"]
    assert last["loss"] < first["loss"] and last["kl"] > 0
    assert last["action_mse"] == pytest.approx(last["action_sq_error"] / 2)
    assert student.obs_normalizer.count.item() == 30 * 64 * T  # the normaliser learned from every batch


def test_sequences_start_from_a_zero_latent_and_reset_after_dones(tmp_path):
    from uniexo.learning.aggregate import AggregateSet, append_round

    append_round(tmp_path / "r0", 0, _toy_rounds(8, 0))
    batch = next(AggregateSet(tmp_path / "r0").iter_batches(8))
    obs = {g: v.float().transpose(0, 1) for g, v in batch["obs"].items()}
    dones = batch["dones"].transpose(0, 1)
    r = _student().unroll(obs, dones)
    assert torch.equal(r.z_prev[0], torch.zeros(8, 4))
    t, b = dones[:-1].nonzero()[0].tolist()
    assert torch.equal(r.z_prev[t + 1, b], torch.zeros(4)) and r.z_prev[1:][~dones[:-1]].abs().sum(-1).min() > 0


def test_student_groups_must_be_in_the_aggregate(tmp_path):
    from uniexo.learning.aggregate import AggregateSet, append_round
    from uniexo.learning.distill import train_student

    data = _toy_rounds(4, 0)
    del data["obs"]["scan"]
    append_round(tmp_path / "r0", 0, data)
    with pytest.raises(ValueError, match=r"reads \['scan'\]"):
        train_student(_student(), AggregateSet(tmp_path / "r0"), epochs=1, batch_size=2)
    with pytest.raises(ValueError, match="optimizer 'lbfgs'"):
        from uniexo.learning.distill import make_optimizer

        make_optimizer("lbfgs", _student().parameters(), 1e-3)


@pytest.mark.parametrize("poison", ["teacher", "lr"])
def test_a_nan_teacher_label_or_an_absurd_learning_rate_stops_the_round(tmp_path, poison):
    """An expert with a NaN weight labels NaN actions; a huge learning rate overflows the student: either way the
    round stops naming the stage and the epoch, instead of writing an all-NaN student for the next round."""
    from uniexo.errors import NonFiniteError
    from uniexo.learning.aggregate import AggregateSet, append_round
    from uniexo.learning.distill import train_student

    data = _toy_rounds(16, 0)
    if poison == "teacher":
        data["teacher_actions"][3, 2, 0] = float("nan")
    append_round(tmp_path / "r0", 0, data)
    student = _student()
    lr = 1e30 if poison == "lr" else 1e-3
    with pytest.raises(NonFiniteError, match=r"dagger@0: epoch \d+"):
        train_student(
            student, AggregateSet(tmp_path / "r0"), epochs=3, batch_size=8, lr=lr, where="dagger@0", max_grad_norm=None
        )
