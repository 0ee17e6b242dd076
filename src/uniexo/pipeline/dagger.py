"""Stage `dagger@<r>`: one DAgger round of the unified policy's distillation (paper Sec. III-B, Eq. 7).

Round 0 rolls out the frozen experts (beta = 1), rounds 1-3 the previous round's student (beta = 0).
Each skill's training clips get their own env; every visited state is labelled by the expert of
that env's own skill (`learning.dagger.route_teacher_actions`, by the motion command's skill id).
The round's labelled 30-step sequences are appended to the aggregate set of the round before
(out of core, `learning.aggregate`; each round's output is self-contained for DVC) and the student
is retrained on the whole set (`learning.distill.train_student`).

Measured per round, before retraining: the mean squared difference between the acting policy's
excitations and the experts' labels on the states the round visited (for rounds >= 1 that is the
student's on-policy action error, which DAgger is meant to drive down); after retraining: the loss
terms per epoch (MLflow curves) and the student's action error on the round's data.
"""

from __future__ import annotations

from uniexo import artifacts
from uniexo.errors import InputError
from uniexo.pipeline.context import StageContext

STUDENT = "student.pt"
CLASS = "uniexo.policies.unified:UnifiedModel"


def student_kwargs(sec, init_std: float) -> dict:
    gaussian = {"class_name": "GaussianDistribution", "init_std": init_std, "std_type": "scalar"}
    return {"latent_dim": sec.latent_dim, "encoder_hidden_dims": tuple(sec.encoder_hidden_dims),
            "hidden_dims": tuple(sec.decoder_hidden_dims), "sample_latent": sec.sample_latent,
            "distribution_cfg": gaussian}  # fmt: skip


def experts_std(experts: dict):
    """Per action, the mean over the experts of their learned action std (rsl_rl's scalar Gaussian `std_param`,
    clamped as it acts): the exploration noise the skills were trained to, where the student would keep the experts'
    *initial* std (nothing in Eq. 7 trains it) into PPO fine-tuning."""
    import torch

    stds = [e.distribution.std_param.detach().clamp(*e.distribution.std_range) for e in experts.values()]
    return torch.stack(stds).mean(0)


def collect(env, experts: dict, student, p_expert: float, steps: int):
    """Roll `steps` policy steps from a reset; returns the sequences dict of `learning.aggregate` and the
    mean squared action difference of the acting policy to the labels."""
    import torch
    from tensordict import TensorDict

    from uniexo.learning.dagger import expert_acts, route_teacher_actions

    cmd = env.command_manager.get_term("motion")
    n = env.num_envs
    obs = TensorDict(env.reset()[0], batch_size=[n])
    acts_expert = expert_acts(p_expert, n, device=env.device)
    if student is not None:
        student.reset()
    rec: dict[str, list] = {"obs": [], "teacher_actions": [], "skill_id": [], "dones": []}
    sq = torch.zeros((), device=env.device)
    with torch.inference_mode():
        for _ in range(steps):
            skill = cmd.skill_id.clone()
            labels = route_teacher_actions(skill, obs, experts)
            if student is not None:
                own = student(obs)
                actions = torch.where(acts_expert[:, None], labels, own)
            else:
                actions = labels
            sq += ((actions - labels) ** 2).sum(-1).mean()
            rec["obs"].append({k: v.clone() for k, v in obs.items()})
            rec["teacher_actions"].append(labels)
            rec["skill_id"].append(skill)
            obs_dict, _, term, trunc, _ = env.step(actions)
            done = term | trunc
            rec["dones"].append(done.clone())
            if student is not None:
                student.reset(done)
            obs = TensorDict(obs_dict, batch_size=[n])
    seqs = {"obs": {g: torch.stack([o[g] for o in rec["obs"]], 1).cpu() for g in rec["obs"][0]},
            **{k: torch.stack(rec[k], 1).cpu() for k in ("teacher_actions", "skill_id", "dones")}}  # fmt: skip
    return seqs, float(sq) / steps / labels.shape[-1]


def run_dagger(ctx: StageContext) -> None:
    import torch

    from uniexo.io import atomic_path, write_json
    from uniexo.learning.aggregate import AggregateSet, append_round
    from uniexo.learning.dagger import beta
    from uniexo.learning.distill import make_optimizer, train_student
    from uniexo.motion.skills import SKILL_ID
    from uniexo.pipeline.train_expert import build_env, skill_clips
    from uniexo.rl.checkpoint import build_actor, load_actor, read_policy, save_actor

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
        kwargs = student_kwargs(sec, expert_state["model_kwargs"]["distribution_cfg"]["init_std"])
        prev_state = {"model_class": CLASS, "model_kwargs": kwargs, "obs_dims": expert_state["obs_dims"],
                      "obs_groups": {"actor": ["reference", "proprio", "scan"]},
                      "num_actions": expert_state["num_actions"]}  # fmt: skip
        student = build_actor(prev_state, device)
        if sec.student_std == "experts":
            std = experts_std(experts)
            with torch.no_grad():
                student.distribution.std_param.copy_(std)
            ctx.log(f"student action std: the experts' learned std, mean {float(std.mean()):.3f} per action "
                    f"(distillation does not train it; fine-tuning's PPO starts from it)")  # fmt: skip
    acting = None if beta(r) == 1.0 else student.eval()
    p_expert = beta(r)
    round_seqs, acting_mse = [], {}
    for skill in artifacts.SKILLS:
        env = build_env(ctx, skill_clips(artifacts.retarget_train(), skill, "training split"), sec.envs_per_skill)
        seqs, acting_mse[skill] = collect(env, experts, acting, p_expert, sec.sequence_length)
        env.close()
        round_seqs.append(seqs)
        who = "experts" if acting is None else "student"
        ctx.log(f"round {r} ({who} acting): {skill} {sec.envs_per_skill} x {sec.sequence_length} pairs, "
                f"action MSE to the labels {acting_mse[skill]:.4f}")  # fmt: skip
    labels = ("teacher_actions", "skill_id", "dones")
    merged = {"obs": {g: torch.cat([s["obs"][g] for s in round_seqs]) for g in round_seqs[0]["obs"]},
              **{k: torch.cat([s[k] for s in round_seqs]) for k in labels}}  # fmt: skip
    with atomic_path(out) as tmp:
        manifest = append_round(
            tmp / "aggregate", r, merged, previous=previous / "aggregate" if previous else None,
            shard_sequences=sec.shard_sequences, obs_dtype=sec.obs_dtype, seed=ctx.cfg.seed + r,
        )  # fmt: skip
        aggregate = AggregateSet(tmp / "aggregate")
        optimizer = make_optimizer(sec.optimizer, student.parameters(), sec.learning_rate)
        if previous is not None and sec.keep_optimizer and "optimizer_state_dict" in prev_state:
            optimizer.load_state_dict(prev_state["optimizer_state_dict"])
        history = train_student(
            student, aggregate, sec.epochs_per_round, sec.batch_size, sec.learning_rate, optimizer,
            lambda_kl=sec.lambda_kl, rho=sec.latent_rho, max_grad_norm=sec.max_grad_norm, seed=ctx.cfg.seed + r,
            device=device, where=ctx.stage, on_epoch=lambda m: ctx.run.log_metrics(
                {f"distill/{k}": v for k, v in m.items() if k != "epoch"}, step=m["epoch"] + 1),
        )  # fmt: skip
        student.eval()
        with torch.inference_mode():  # the retrained student on this round's states, from zeros per sequence
            obs = {g: v.float().to(device).transpose(0, 1) for g, v in merged["obs"].items()}
            roll = student.unroll(obs, merged["dones"].to(device).T, sample=False)
            after = float(((roll.actions - merged["teacher_actions"].to(device).transpose(0, 1)) ** 2).mean())
        save_actor(tmp / STUDENT, student, model_class=CLASS, model_kwargs=prev_state["model_kwargs"],
                   obs_groups=prev_state["obs_groups"], obs_dims=prev_state["obs_dims"],
                   num_actions=prev_state["num_actions"], round=r, optimizer_state_dict=optimizer.state_dict(),
                   pairs=manifest["total_sequences"] * sec.sequence_length)  # fmt: skip
    pairs_round = int(merged["teacher_actions"].shape[0]) * sec.sequence_length
    metrics = {"round": r, "beta": p_expert, "pairs_this_round": pairs_round,
               "pairs_total": int(manifest["total_sequences"]) * sec.sequence_length,
               "acting_action_mse": sum(acting_mse.values()) / len(acting_mse),
               **{f"acting_action_mse/{s}": v for s, v in acting_mse.items()},
               "student_action_mse_after": after, "final_loss": history[-1]["loss"],
               "final_kl": history[-1]["kl"]}  # fmt: skip
    write_json(artifacts.dagger_metrics(r), metrics)
    ctx.run.log_metrics(metrics)
    ctx.run.set_tags({"round": str(r)})
    ctx.log(f"round {r}: {metrics['pairs_total']} pairs in the set; student action MSE {after:.4f} after retraining")
