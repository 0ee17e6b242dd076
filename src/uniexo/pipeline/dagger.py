"""Stage `dagger@<r>`: one DAgger round of the unified policy's distillation (paper Sec. III-B, Eq. 7).

Round 0 rolls out the frozen experts (beta = 1), rounds 1-3 the previous round's student (beta = 0; `dagger.beta`),
on each skill's training clips in an env of its own, every state labelled by its skill's expert
(`training.dagger`). The round's labelled 30-step sequences are appended to the aggregate set of the
round before (out of core, `learning.aggregate`; each round's output is self-contained for DVC) and
the student is retrained on the whole set (`learning.distill.train_student`).

Measured per round, before retraining: the mean squared difference between the acting policy's
excitations and the experts' labels on the states the round visited (for rounds >= 1 that is the
student's on-policy action error, which DAgger is meant to drive down); after retraining: the loss
terms per epoch (MLflow curves) and the student's action error on the round's data.
"""

from __future__ import annotations

from uniexo import artifacts
from uniexo.errors import InputError
from uniexo.io import atomic_path, write_json
from uniexo.motion.skills import SKILL_ID
from uniexo.pipeline.context import StageContext
from uniexo.training.clips import skill_clips

STUDENT = "student.pt"


def run_dagger(ctx: StageContext) -> None:
    import torch  # slow import

    from uniexo.learning.aggregate import AggregateSet, append_round  # slow import (torch)
    from uniexo.learning.dagger import beta  # slow import (torch)
    from uniexo.learning.distill import make_optimizer, train_student  # slow import (torch)
    from uniexo.rl.checkpoint import build_actor, load_actor, read_policy, save_actor  # slow import (torch)
    from uniexo.training.dagger import action_error, collect_round  # slow import (torch)
    from uniexo.training.student import STUDENT_CLASS, experts_std, fresh_student  # slow import (torch)

    sec = ctx.section
    try:
        r = int(ctx.item)
    except (TypeError, ValueError):
        raise InputError("dvc.yaml", f"dagger item must be a round number, got {ctx.item!r}", field="foreach") from None
    if not 0 <= r < sec.rounds:
        raise InputError("params.yaml", f"round {r} outside 0..{sec.rounds - 1}", field="dagger.rounds")
    device = ctx.cfg.env.device
    experts, expert_state = {}, None
    for skill in artifacts.SKILLS:
        actor, expert_state = load_actor(artifacts.expert_checkpoint(skill), device)
        experts[SKILL_ID[skill]] = actor
    torch.manual_seed(ctx.cfg.seed + r)
    out = artifacts.dagger_round_dir(r)
    previous = artifacts.dagger_round_dir(r - 1) if r > 0 else None
    if previous is not None:
        prev_state = read_policy(previous / STUDENT, device)
        student = build_actor(prev_state, device)
        student.load_state_dict(prev_state["actor_state_dict"])
    else:
        prev_state = fresh_student(sec, expert_state)
        student = build_actor(prev_state, device)
        if sec.student_std == "experts":
            std = experts_std(experts)
            with torch.no_grad():
                student.distribution.std_param.copy_(std)
            ctx.log(
                f"student action std: the experts' learned std, mean {float(std.mean()):.3f} per action "
                f"(distillation does not train it; fine-tuning's PPO starts from it)"
            )
    p_expert = beta(sec.beta, r)
    acting = None if p_expert == 1.0 else student.eval()
    who = "experts" if acting is None else "student"
    clips = {s: skill_clips(artifacts.retarget_train(), s, "training split") for s in artifacts.SKILLS}
    merged, acting_mse = collect_round(
        ctx.cfg.env,
        clips,
        ctx.cfg.seed,
        experts,
        acting,
        p_expert,
        sec.envs_per_skill,
        sec.sequence_length,
        log=lambda line: ctx.log(f"round {r} ({who} acting): {line}"),
    )
    with atomic_path(out) as tmp:
        manifest = append_round(
            tmp / "aggregate",
            r,
            merged,
            previous=previous / "aggregate" if previous else None,
            shard_sequences=sec.shard_sequences,
            obs_dtype=sec.obs_dtype,
            seed=ctx.cfg.seed + r,
        )
        aggregate = AggregateSet(tmp / "aggregate")
        optimizer = make_optimizer(sec.optimizer, student.parameters(), sec.learning_rate)
        if previous is not None and sec.keep_optimizer and "optimizer_state_dict" in prev_state:
            optimizer.load_state_dict(prev_state["optimizer_state_dict"])
        history = train_student(
            student,
            aggregate,
            sec.epochs_per_round,
            sec.batch_size,
            sec.learning_rate,
            optimizer,
            lambda_kl=sec.lambda_kl,
            rho=sec.latent_rho,
            max_grad_norm=sec.max_grad_norm,
            seed=ctx.cfg.seed + r,
            device=device,
            where=ctx.stage,
            on_epoch=lambda m: ctx.run.log_metrics(
                {f"distill/{k}": v for k, v in m.items() if k != "epoch"}, step=m["epoch"] + 1
            ),
        )
        student.eval()
        after = action_error(student, merged, device)  # the retrained student on this round's states
        save_actor(
            tmp / STUDENT,
            student,
            model_class=STUDENT_CLASS,
            model_kwargs=prev_state["model_kwargs"],
            obs_groups=prev_state["obs_groups"],
            obs_dims=prev_state["obs_dims"],
            num_actions=prev_state["num_actions"],
            round=r,
            optimizer_state_dict=optimizer.state_dict(),
            pairs=manifest["total_sequences"] * sec.sequence_length,
        )
    pairs_round = int(merged["teacher_actions"].shape[0]) * sec.sequence_length
    metrics = {
        "round": r,
        "beta": p_expert,
        "pairs_this_round": pairs_round,
        "pairs_total": int(manifest["total_sequences"]) * sec.sequence_length,
        "acting_action_mse": sum(acting_mse.values()) / len(acting_mse),
        **{f"acting_action_mse/{s}": v for s, v in acting_mse.items()},
        "student_action_mse_after": after,
        "final_loss": history[-1]["loss"],
        "final_kl": history[-1]["kl"],
    }
    write_json(artifacts.dagger_metrics(r), metrics)
    ctx.run.log_metrics(metrics)
    ctx.run.set_tags({"round": str(r)})
    ctx.log(f"round {r}: {metrics['pairs_total']} pairs in the set; student action MSE {after:.4f} after retraining")
