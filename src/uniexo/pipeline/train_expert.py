"""Stage `train_expert@<skill>`: one imitation expert trained from scratch with PPO (paper Sec. III-A).

The env tracks only this skill's training clips (Table I); at the end the expert is evaluated
deterministically on the skill's held-out clips from frame 0 (`uniexo.eval.rollout`). Outputs:
the policy checkpoint and a JSON of its training and held-out metrics. The resumable training
state lives outside the DVC output (DVC empties outputs before a stage runs), so an interrupted
run can continue with `train_expert.resume: true`.
"""

from __future__ import annotations

from uniexo import artifacts
from uniexo.errors import InputError
from uniexo.io import write_json
from uniexo.motion.skills import ALL_LABELS
from uniexo.pipeline.context import StageContext
from uniexo.pipeline.dvcfile import code_fingerprint
from uniexo.training.clips import skill_clips
from uniexo.training.metrics import final_train_metrics
from uniexo.training.resume import resume_or_start
from uniexo.training.task import build_env


def run_train_expert(ctx: StageContext) -> None:
    from uniexo.envs.metrics import tracking_metrics  # slow import (mjlab, torch)
    from uniexo.eval.rollout import evaluate_policy, summarize  # slow import (torch)
    from uniexo.rl.checkpoint import load_actor, save_policy  # slow import (torch)
    from uniexo.rl.trainer import PpoTrainer  # slow import (rsl_rl, torch)
    from uniexo.rl.vecenv import TrainingVecEnv  # slow import (mjlab, torch)

    skill = ctx.item
    if skill not in artifacts.SKILLS:
        raise InputError(
            "dvc.yaml", f"train_expert item must be one of {artifacts.SKILLS}, got {skill!r}", field="foreach"
        )
    sec = ctx.section
    label = sec.train_on or skill
    if label not in ALL_LABELS:
        raise InputError(
            "params.yaml", f"train_on must be one of {ALL_LABELS} or null, got {label!r}", field="train_expert.train_on"
        )
    train = skill_clips(artifacts.retarget_train(), label, "training split")
    held = skill_clips(artifacts.retarget_validation(), label, "validation split", required=False)
    ctx.log(
        f"{len(train)} {label} training clips, {sum(c.num_frames for c in train) / 6000:.2f} min; "
        f"{ctx.cfg.env.num_envs} envs on {ctx.cfg.env.device}"
    )
    venv = TrainingVecEnv(build_env(ctx.cfg.env, train, ctx.cfg.seed), metrics_fn=tracking_metrics)
    check = periodic_heldout_check(ctx, held, sec) if sec.eval_every and held else None
    trainer = PpoTrainer(
        venv,
        sec,
        ctx.cfg.env.device,
        seed=ctx.cfg.seed,
        name=ctx.stage,
        log_metrics=lambda m, it: ctx.run.log_metrics(m, step=it),
        echo=lambda line: print(line, flush=True),
        on_iteration=check,
    )
    state_dir = artifacts.training_state_dir(ctx.stage)
    inputs = [artifacts.retarget_train()]
    history = trainer.learn(
        checkpoint_dir=resume_or_start(
            trainer, state_dir, ctx.stage, sec, ctx.cfg.env, ctx.cfg.seed, inputs, ctx.log, code_fingerprint(ctx.stage)
        )
    )
    checkpoint = save_policy(trainer, artifacts.expert_checkpoint(skill), skill=skill, profile=ctx.cfg.profile)
    venv.close()

    # held out: the validation clips (the test clips are Table II's, read by `evaluate` alone)
    results = []
    if held:
        actor, _ = load_actor(checkpoint, ctx.cfg.env.device)
        episodes = len(held) * sec.eval_episodes_per_clip
        eval_env = build_env(ctx.cfg.env, held, ctx.cfg.seed, num_envs=min(ctx.cfg.env.num_envs, episodes))
        results = evaluate_policy(eval_env, actor, episodes_per_clip=sec.eval_episodes_per_clip)
        eval_env.close()
    else:
        ctx.log(f"no {label} validation clip (a skill of one training clip keeps it): no held-out check")
    heldout = summarize(results)
    counters = {"iterations": trainer.iteration, "total_steps": trainer.total_steps}
    heldout_metrics = {f"heldout/{k}": v for k, v in heldout.items()}
    # Wall-clock numbers go to MLflow only: the DVC metrics file must be the same on a re-run (same seed).
    metrics = {**counters, **final_train_metrics(history, timing=True), **heldout_metrics}
    reproducible = {**counters, **final_train_metrics(history), **heldout_metrics}
    write_json(
        artifacts.expert_metrics(skill),
        {
            "skill": skill,
            "profile": ctx.cfg.profile,
            **reproducible,
            "heldout_episodes": [r.as_dict() for r in results],
        },
    )
    ctx.run.log_metrics({k: v for k, v in metrics.items() if isinstance(v, (int, float))})
    ctx.run.set_tags({"skill": skill})
    ctx.run.log_artifact(checkpoint, "checkpoint")
    ctx.log(
        f"{trainer.iteration} iterations, {trainer.total_steps} steps; held-out coverage "
        f"{heldout.get('coverage', float('nan')):.3f}, "
        f"termination rate {heldout.get('termination_rate', float('nan')):.2f}"
    )


def periodic_heldout_check(ctx: StageContext, held, sec):
    """`on_iteration` for the trainer: every `sec.eval_every` iterations, the deterministic policy from frame 0 on
    the validation clips (the end-of-stage check's protocol), as `heldout/...` metrics; nothing in between."""
    from uniexo.eval.rollout import evaluate_policy, summarize  # slow import (torch)

    env = build_env(ctx.cfg.env, held, ctx.cfg.seed, num_envs=len(held) * sec.eval_episodes_per_clip)

    def check(trainer) -> dict[str, float]:
        if trainer.iteration % sec.eval_every:
            return {}
        policy = trainer.alg.get_policy()
        policy.eval()
        summary = summarize(evaluate_policy(env, policy, episodes_per_clip=sec.eval_episodes_per_clip))
        policy.train()
        ctx.log(f"iteration {trainer.iteration}: held-out coverage {summary.get('coverage', float('nan')):.3f}")
        return {f"heldout/{k}": v for k, v in summary.items() if isinstance(v, (int, float))}

    return check
