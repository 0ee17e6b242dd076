"""Retraining the unified student on the aggregate set with Eq. 7 (paper Sec. III-B).

Each batch holds whole 30-step sequences; the latent is carried through each sequence starting from
ZEROS (the policy's reset value, `policies.unified`) and reset to zeros after a stored done. Zeros rather
than the latent stored at the sequence start: that latent came from whoever acted (the expert in round 0,
an older student later), not from the student being trained, whose own z_{t-1} is what Eq. 7 conditions
on; a DAgger round that starts its rollout at env reset makes the two agree. Gradients flow through the
whole sequence (backpropagation through time over 30 steps), the KL prior's z_{t-1} included.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import torch

from uniexo.errors import check_finite
from uniexo.learning.aggregate import AggregateSet
from uniexo.learning.dagger import LAMBDA_KL, RHO, dagger_loss

OPTIMIZERS = {"adam": torch.optim.Adam, "adamw": torch.optim.AdamW, "sgd": torch.optim.SGD}


def make_optimizer(name: str, params, lr: float) -> torch.optim.Optimizer:
    """A torch optimiser by name (`OPTIMIZERS`)."""
    if name not in OPTIMIZERS:
        raise ValueError(f"optimizer {name!r}: expected one of {sorted(OPTIMIZERS)}")
    return OPTIMIZERS[name](params, lr=lr)


def train_student(
    student,
    aggregate: AggregateSet,
    epochs: int,
    batch_size: int,
    lr: float = 1e-4,
    optimizer: str | torch.optim.Optimizer = "adam",
    *,
    lambda_kl: float = LAMBDA_KL,
    rho: float = RHO,
    max_grad_norm: float | None = 1.0,
    update_normalizer: bool = True,
    seed: int = 0,
    device: str | torch.device = "cpu",
    on_epoch: Callable[[dict[str, Any]], None] | None = None,
    where: str = "distillation",
) -> list[dict[str, Any]]:
    """Fit `student` (a `UnifiedModel`) to the aggregate's teacher actions; return one metrics dict per epoch.

    `optimizer`: a name (a fresh optimiser at `lr`) or an optimiser to continue with (e.g. across rounds).
    `update_normalizer`: the student's empirical observation normaliser learns from every batch, as
    rsl_rl's models do from rollouts. Metrics: `loss` (Eq. 7), `action_sq_error` (its first term, summed
    over action dims), `action_mse` (per action dim), `kl`, `batches`, `sequences`, `pairs`, `seconds`.
    """
    if epochs < 1:
        raise ValueError(f"epochs must be >= 1, got {epochs}")
    missing = [g for g in student.obs_groups if g not in aggregate.obs_groups]
    if missing:
        raise ValueError(f"the student reads {missing}, not in the aggregate set's groups {aggregate.obs_groups}")
    opt = make_optimizer(optimizer, student.parameters(), lr) if isinstance(optimizer, str) else optimizer
    student.train()
    history = []
    for epoch in range(epochs):
        start = time.perf_counter()
        sums = {"loss": 0.0, "action_sq_error": 0.0, "kl": 0.0}
        batches = sequences = action_dims = 0
        for batch in aggregate.iter_batches(batch_size, seed=seed * 100003 + epoch):
            obs = {g: batch["obs"][g].to(device, torch.float32).transpose(0, 1) for g in student.obs_groups}
            dones = batch["dones"].to(device).transpose(0, 1)
            teacher = batch["teacher_actions"].to(device, torch.float32).transpose(0, 1)
            if update_normalizer:
                student.update_normalization({g: v.reshape(-1, v.shape[-1]) for g, v in obs.items()})
            r = student.unroll(obs, dones)
            loss = dagger_loss(r.actions, teacher, r.mu, r.std, r.z_prev, lambda_kl, rho)
            opt.zero_grad(set_to_none=True)
            loss.total.backward()
            if max_grad_norm is not None:
                torch.nn.utils.clip_grad_norm_(student.parameters(), max_grad_norm)
            opt.step()
            n = teacher.shape[1]
            values = {key: float(value.detach()) for key, value in zip(sums, loss, strict=True)}
            check_finite(where, f"epoch {epoch}, batch {batches}", **{f"loss {k}": v for k, v in values.items()})
            for key, value in values.items():
                sums[key] += value * n
            batches, sequences, action_dims = batches + 1, sequences + n, teacher.shape[-1]
        if sequences == 0:
            raise ValueError(f"aggregate set {aggregate.directory} yielded no batches")
        metrics = {"epoch": epoch, **{k: v / sequences for k, v in sums.items()}}
        metrics["action_mse"] = metrics["action_sq_error"] / action_dims
        metrics.update(
            batches=batches,
            sequences=sequences,
            pairs=sequences * aggregate.sequence_length,
            seconds=time.perf_counter() - start,
        )
        check_finite(where, f"epoch {epoch}", student=student.parameters())
        history.append(metrics)
        if on_epoch is not None:
            on_epoch(metrics)
    return history
