"""Stage `train_expert@<skill>`: one imitation expert trained from scratch with PPO (paper Sec. III-A).

The env tracks only this skill's training clips (Table I); at the end the expert is evaluated
deterministically on the skill's held-out clips from frame 0 (`uniexo.eval.rollout`). Outputs:
the policy checkpoint and a JSON of its training and held-out metrics. The resumable training
state lives outside the DVC output (DVC empties outputs before a stage runs), so an interrupted
run can continue with `train_expert.resume: true`.
"""

from __future__ import annotations

from pathlib import Path

from uniexo import artifacts
from uniexo.errors import InputError
from uniexo.pipeline.context import StageContext

TIMING_KEYS = ("steps_per_s", "rollout_s", "update_s")  # per-iteration wall-clock metrics of the trainer


def resume_or_start(ctx: StageContext, trainer, inputs: "list[Path]") -> Path:
    """The stage's training-state folder, after resuming from its last checkpoint when `resume` asks for it and the
    state is this run's (same params section, env, seed, `inputs` and training code: `rl.resume`); a fresh run
    deletes an old state, so that a later `resume: true` cannot pick it up."""
    from uniexo.rl.resume import resume_or_start as resume_run
    from uniexo.rl.resume import run_identity

    config = {"stage": ctx.stage, "section": ctx.section, "env": ctx.cfg.env, "seed": ctx.cfg.seed}
    identity = run_identity(config, inputs)
    return resume_run(trainer, artifacts.training_state_dir(ctx.stage), ctx.section.resume, identity, ctx.log)


def skill_clips(path, skill: str, where: str, required: bool = True):
    """The clips of `path` whose every frame carries `skill` (an expert sees its own skill only); none is an error
    unless not `required`."""
    from uniexo.motion.schema import read_motion

    clips = [c for c in read_motion(path) if set(c.skill.tolist()) == {skill}]
    if not clips and required:
        raise InputError(path, f"no {skill} clips to train on ({where})", field="skill")
    return clips


def build_env(ctx: StageContext, clips, num_envs: int | None = None):
    """The imitation task of Sec. II-C on `clips`, sized and placed by the shared `env` params."""
    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, make_imitation_env

    env_cfg = ctx.cfg.env
    longest = max(c.num_frames for c in clips) / 100.0
    task = ImitationTaskConfig(
        num_envs=num_envs or env_cfg.num_envs,
        device=env_cfg.device,
        episode_length_s=env_cfg.episode_length(longest),
        seed=ctx.cfg.seed,
    )
    return make_imitation_env(task, clips)


def run_train_expert(ctx: StageContext) -> None:
    from uniexo.envs.metrics import tracking_metrics
    from uniexo.eval.rollout import evaluate_policy, summarize
    from uniexo.io import write_json
    from uniexo.rl.checkpoint import load_actor, save_policy
    from uniexo.rl.trainer import PpoTrainer
    from uniexo.rl.vecenv import TrainingVecEnv

    skill = ctx.item
    if skill not in artifacts.SKILLS:
        raise InputError(
            "dvc.yaml", f"train_expert item must be one of {artifacts.SKILLS}, got {skill!r}", field="foreach"
        )
    sec = ctx.section
    train = skill_clips(artifacts.retarget_train(), skill, "training split")
    ctx.log(
        f"{len(train)} {skill} training clips, {sum(c.num_frames for c in train) / 6000:.2f} min; "
        f"{ctx.cfg.env.num_envs} envs on {ctx.cfg.env.device}"
    )
    venv = TrainingVecEnv(build_env(ctx, train), metrics_fn=tracking_metrics)
    trainer = PpoTrainer(
        venv,
        sec,
        ctx.cfg.env.device,
        seed=ctx.cfg.seed,
        name=ctx.stage,
        log_metrics=lambda m, it: ctx.run.log_metrics(m, step=it),
        echo=lambda line: print(line, flush=True),
    )
    history = trainer.learn(checkpoint_dir=resume_or_start(ctx, trainer, [artifacts.retarget_train()]))
    checkpoint = save_policy(trainer, artifacts.expert_checkpoint(skill), skill=skill, profile=ctx.cfg.profile)
    venv.close()

    # held out: the validation clips (the test clips are Table II's, read by `evaluate` alone)
    held = skill_clips(artifacts.retarget_validation(), skill, "validation split", required=False)
    results = []
    if held:
        actor, _ = load_actor(checkpoint, ctx.cfg.env.device)
        episodes = len(held) * sec.eval_episodes_per_clip
        eval_env = build_env(ctx, held, num_envs=min(ctx.cfg.env.num_envs, episodes))
        results = evaluate_policy(eval_env, actor, episodes_per_clip=sec.eval_episodes_per_clip)
        eval_env.close()
    else:
        ctx.log(f"no {skill} validation clip (a skill of one training clip keeps it): no held-out check")
    heldout = summarize(results)
    final = history[-1]
    metrics = {
        "iterations": trainer.iteration,
        "total_steps": trainer.total_steps,
        **{f"train/{k}": v for k, v in final.items() if k not in ("iteration", "total_steps")},
        **{f"heldout/{k}": v for k, v in heldout.items()},
    }
    # Wall-clock numbers go to MLflow only: the DVC metrics file must be the same on a re-run (same seed).
    reproducible = {k: v for k, v in metrics.items() if k.removeprefix("train/") not in TIMING_KEYS}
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
