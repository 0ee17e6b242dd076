"""Stage `finetune`: the unified policy fine-tuned with PPO on single-skill clips and transitions (Sec. III-C).

1. Round selection: every DAgger round's student is rolled out on the validation clips of the four skills
   from frame 0 with Gaussian noise of std `dagger.selection_action_noise` on its excitations; the
   round with the highest tracking success (Track., `eval.rollout`) starts the fine-tuning (the
   paper picks round 3 this way). The table is a metric and an MLflow artifact.
2. The unified training set: every training clip of the four skills plus the stitched transition
   sequences (paper: 827 + 600 = 1427 items, 202.6 min), reported per source.
3. PPO with the expert hyper-parameters, the root-velocity reward (Eq. 4) switched on and the 0.3 m
   termination, from the selected student (its encoder, latent and decoder as rsl_rl's actor, acting
   on the latent's mean, its normaliser frozen: `ppo_start`) with a fresh critic; the first
   `critic_warmup_iterations` update the critic only. Checkpoints, resume, progress and MLflow as in `train_expert`.
"""

from __future__ import annotations

from uniexo import artifacts
from uniexo.errors import InputError
from uniexo.io import atomic_path, write_json
from uniexo.motion.schema import read_motion
from uniexo.pipeline.context import StageContext
from uniexo.pipeline.dvcfile import code_fingerprint
from uniexo.training.clips import unified_set
from uniexo.training.metrics import final_train_metrics
from uniexo.training.resume import resume_or_start
from uniexo.training.task import build_env


def noisy(policy, std: float):
    """The policy with Gaussian excitation noise (a seeded torch generator is the caller's business)."""
    import torch  # slow import

    return lambda obs: (a := policy(obs)) + std * torch.randn_like(a)


def select_round(ctx: StageContext, device: str) -> tuple[int, list[dict]]:
    """Score every round's student under action noise on the validation clips (the test clips are Table II's, read by
    `evaluate` alone); the best round and the table."""
    import torch  # slow import

    from uniexo.eval.rollout import evaluate_policy, summarize  # slow import (torch)
    from uniexo.rl.checkpoint import load_actor  # slow import (torch)

    held = [c for c in read_motion(artifacts.retarget_validation()) if set(c.skill.tolist()) <= set(artifacts.SKILLS)]
    if not held:
        raise InputError(
            artifacts.retarget_validation(),
            "no validation clip of the four skills to select a round on (raise data.validation_fraction or add clips)",
            field="skill",
        )
    table = []
    for r in range(ctx.cfg.dagger.rounds):
        student, _ = load_actor(artifacts.dagger_round_dir(r) / "student.pt", device)
        env = build_env(ctx.cfg.env, held, ctx.cfg.seed, num_envs=len(held))
        torch.manual_seed(ctx.cfg.seed)
        student.reset()
        res = evaluate_policy(env, noisy(student, ctx.cfg.dagger.selection_action_noise))
        env.close()
        table.append({"round": r, **summarize(res)})
        ctx.log(
            f"round {r} student under noise {ctx.cfg.dagger.selection_action_noise}: track "
            f"{table[-1]['track_rate']:.3f}, coverage {table[-1]['coverage']:.3f}"
        )
    best = max(table, key=lambda row: (row["track_rate"], row["coverage"], row["round"]))["round"]
    return best, table


def ppo_start(student: dict) -> dict:
    """The student's policy checkpoint set up for an exact PPO replay (the first mini-batch's ratio is 1;
    `rl.trainer.ReplayMeter` logs it). PPO recomputes the rollout's log-probabilities from the stored observations:
    - the mean latent (`sample_latent=False`): a sampled one is re-drawn at every replay, the ratios turn to noise;
      exploration comes from the action distribution, as for the experts;
    - the student's normaliser frozen (`freeze_obs_normalization`): rsl_rl's would learn during every rollout,
      so the update would replay under other input statistics than the actions were drawn with."""
    kwargs = {**student["model_kwargs"], "sample_latent": False, "freeze_obs_normalization": True}
    return {**student, "model_kwargs": kwargs}


def save_finetuned(path, trainer, start: dict, start_round: int, **extra) -> None:
    """The fine-tuned policy in the stage's checkpoint format (actor, its critic, the student it started from),
    so the stages after finetune, and the GPU benchmarks, read one format."""
    from uniexo.rl.checkpoint import save_actor  # slow import (torch)

    save_actor(
        path,
        trainer.alg.get_policy(),
        model_class=start["model_class"],
        model_kwargs=start["model_kwargs"],
        obs_groups=start["obs_groups"],
        obs_dims=start["obs_dims"],
        num_actions=start["num_actions"],
        start_round=start_round,
        iteration=trainer.iteration,
        total_steps=trainer.total_steps,
        critic_state_dict=trainer.alg.critic.state_dict(),
        **extra,
    )


def run_finetune(ctx: StageContext) -> None:
    from uniexo.envs.metrics import tracking_metrics  # slow import (mjlab, torch)
    from uniexo.rl.checkpoint import read_policy  # slow import (torch)
    from uniexo.rl.trainer import PpoTrainer  # slow import (rsl_rl, torch)
    from uniexo.rl.vecenv import TrainingVecEnv  # slow import (mjlab, torch)

    sec, env_cfg = ctx.section, ctx.cfg.env
    best, table = select_round(ctx, env_cfg.device)
    ctx.log(f"fine-tuning starts from the round-{best} student")
    start = ppo_start(read_policy(artifacts.dagger_round_dir(best) / "student.pt", env_cfg.device))
    motions, summary = unified_set(artifacts.retarget_train(), artifacts.stitch_sequences(), artifacts.SKILLS)
    ctx.log(
        f"unified set: {summary['set/clips/items']} clips ({summary['set/clips/minutes']:.2f} min) + "
        f"{summary['set/sequences/items']} sequences ({summary['set/sequences/minutes']:.2f} min)"
    )
    env = build_env(env_cfg, motions, ctx.cfg.seed, root_velocity_reward=True)  # Eq. 4 on, 0.3 m termination
    venv = TrainingVecEnv(env, metrics_fn=tracking_metrics)
    trainer = PpoTrainer(
        venv,
        sec,
        env_cfg.device,
        seed=ctx.cfg.seed,
        name=ctx.stage,
        actor=start,
        critic_warmup_iterations=sec.critic_warmup_iterations,
        log_metrics=lambda m, it: ctx.run.log_metrics(m, step=it),
        echo=lambda line: print(line, flush=True),
    )
    inputs = [artifacts.dagger_round_dir(best) / "student.pt", artifacts.retarget_train(), artifacts.stitch_sequences()]
    state_dir = artifacts.training_state_dir(ctx.stage)
    history = trainer.learn(
        checkpoint_dir=resume_or_start(
            trainer, state_dir, ctx.stage, sec, env_cfg, ctx.cfg.seed, inputs, ctx.log, code_fingerprint(ctx.stage)
        )
    )
    venv.close()
    with atomic_path(artifacts.finetune_dir()) as tmp:  # the policy and the selection table, or nothing
        save_finetuned(tmp / "model.pt", trainer, start, start_round=best)
        write_json(tmp / "selection.json", table)
    final = final_train_metrics(history)
    metrics = {
        "start_round": best,
        "iterations": trainer.iteration,
        "total_steps": trainer.total_steps,
        **summary,
        **final,
    }
    write_json(artifacts.stage_metrics("finetune"), {**metrics, "selection": table})
    ctx.run.log_metrics({k: v for k, v in metrics.items() if isinstance(v, (int, float))})
    ctx.run.log_metrics({f"selection/round_{row['round']}/track_rate": row["track_rate"] for row in table})
    ctx.run.log_artifact(artifacts.finetune_selection(), "selection")
    ctx.run.log_artifact(artifacts.finetune_checkpoint(), "checkpoint")
    ctx.log(f"{trainer.iteration} iterations, {trainer.total_steps} steps from the round-{best} student")
