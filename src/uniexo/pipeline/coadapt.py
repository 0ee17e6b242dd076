"""Stage `coadapt`: human-exoskeleton co-adaptation, multi-agent PPO with a shared critic (paper Sec. "Stage 2").

1. The two actors: the fine-tuned unified policy (`finetune`) and the Stage-1 predictor (`train_predictor`),
   joined as one rsl_rl actor (`coadapt.actor`); a fresh shared critic over both actors' observations
   and the privileged exo state, warmed up with both actors frozen for `critic_warmup_iterations`.
2. The task: the imitation task on the unified set (the four skills' training clips and the transition
   sequences, as in fine-tuning) with the exoskeleton on (`envs.exo`): `num_envs` envs (paper 2048),
   reward = the human reward (Eq. 4, r_root on or off by `root_velocity_reward`) + the exo reward (Eq. 9).
3. PPO with the experts' hyper-parameters through `rl.trainer.PpoTrainer`: checkpoints, resume, progress
   and MLflow as in the other training stages; per iteration it also logs the exo's positive-work fraction
   eta+ (Eq. 10, on the training rollouts), the exo and human rewards and each Eq. 9 term.

Outputs (`artifacts.coadapt_dir()`, all or nothing): `human.pt` (a policy checkpoint, as `finetune`'s),
`exo.pt` (the exo actor's mean as an exo-controller checkpoint, what `export` bundles), `critic.pt`.
"""

from __future__ import annotations

import math

from uniexo import artifacts
from uniexo.errors import InputError
from uniexo.io import write_json
from uniexo.pipeline.context import StageContext
from uniexo.pipeline.dvcfile import code_fingerprint
from uniexo.training.clips import unified_set
from uniexo.training.metrics import final_train_metrics
from uniexo.training.resume import resume_or_start
from uniexo.training.task import build_task

EXO_PREFIX = "reward/exo_"


def iteration_summary(m: dict[str, float]) -> dict[str, float]:
    """eta+ and the exo / human shares of the per-step reward of one iteration's metrics (`PpoTrainer.history`)."""
    from uniexo.envs.exo.rewards import positive_work_fraction  # slow import (mjlab, torch)

    rewards = {k: v for k, v in m.items() if k.startswith("reward/")}
    return {
        "eta_plus": positive_work_fraction(m.get("exo/positive_work_j", 0.0), m.get("exo/absolute_work_j", 0.0)),
        "mean_exo_reward": sum(v for k, v in rewards.items() if k.startswith(EXO_PREFIX)),
        "mean_human_reward": sum(v for k, v in rewards.items() if not k.startswith(EXO_PREFIX)),
    }


def build_coadapt(
    sec,
    env_cfg,
    seed: int,
    human: dict,
    predictor,
    motions,
    *,
    name: str = "coadapt",
    log_metrics=None,
    echo=print,
):
    """The exo-on task on `motions` and the multi-agent PPO trainer of `coadapt` params `sec`:
    (TrainingVecEnv, PpoTrainer). `human`: the fine-tuned policy checkpoint; `predictor`: the
    Stage-1 `policies.exo_controller.Checkpoint`; `log_metrics(m, it)` gets each iteration's metrics together with
    `iteration_summary` and the exo's exploration std."""
    from uniexo.coadapt.actor import joint_start  # slow import (rsl_rl, torch)
    from uniexo.envs.exo.env_cfg import make_exo_env  # slow import (mjlab, torch)
    from uniexo.envs.exo.rewards import exo_metrics  # slow import (mjlab, torch)
    from uniexo.envs.metrics import tracking_metrics  # slow import (mjlab, torch)
    from uniexo.rl.trainer import PpoTrainer  # slow import (rsl_rl, torch)
    from uniexo.rl.vecenv import TrainingVecEnv  # slow import (mjlab, torch)

    # the coadapt params size the task (paper: 2048 envs), not the env params' num_envs
    task = build_task(env_cfg, motions, seed, num_envs=sec.num_envs, root_velocity_reward=sec.root_velocity_reward)
    omega_scale = sec.exo.omega_scale

    def metrics(env) -> dict:
        return {**tracking_metrics(env), **exo_metrics(env, omega_scale)}

    venv = TrainingVecEnv(make_exo_env(task, sec.exo, predictor.config, motions), metrics_fn=metrics)
    trainer = None

    def log(m: dict, it: int) -> None:
        if log_metrics is not None:
            log_metrics({**m, **iteration_summary(m), "exo_action_std": trainer.alg.actor.exo_std}, it)

    trainer = PpoTrainer(
        venv,
        sec,
        env_cfg.device,
        seed=seed,
        name=name,
        actor=joint_start(human, predictor.model, sec.exo_init_std),
        critic_warmup_iterations=sec.critic_warmup_iterations,
        log_metrics=log,
        echo=echo,
    )
    return venv, trainer


def load_actors(human_path, predictor_path):
    """The fine-tuned policy checkpoint (a dict) and the Stage-1 predictor checkpoint, or a clear InputError."""
    from uniexo.policies.exo_controller import load_checkpoint  # slow import (torch)
    from uniexo.rl.checkpoint import read_policy  # slow import (torch)

    for path, stage in ((human_path, "finetune"), (predictor_path, "train_predictor")):
        if not path.exists():
            raise InputError(path, f"missing: run `dvc repro {stage}` first")
    return read_policy(human_path), load_checkpoint(predictor_path)


def run_coadapt(ctx: StageContext) -> None:
    from uniexo.coadapt.export import save_outputs  # slow import (torch)

    sec, env_cfg = ctx.section, ctx.cfg.env
    human, predictor = load_actors(artifacts.finetune_checkpoint(), artifacts.predictor_checkpoint())
    ctx.log(
        f"actors: the unified policy ({artifacts.finetune_checkpoint()}) and the Stage-1 predictor "
        f"({artifacts.predictor_checkpoint()}, a {predictor.config.window_samples}-sample window per leg)"
    )
    motions, summary = unified_set(artifacts.retarget_train(), artifacts.stitch_sequences(), artifacts.SKILLS)
    ctx.log(
        f"unified set: {summary['set/clips/items']} clips + {summary['set/sequences/items']} sequences; "
        f"{sec.num_envs} envs on {env_cfg.device}, exo on (tau_max {predictor.config.tau_max:g} N m, Stage 1's)"
    )
    venv, trainer = build_coadapt(
        sec,
        env_cfg,
        ctx.cfg.seed,
        human,
        predictor,
        motions,
        name=ctx.stage,
        log_metrics=lambda m, it: ctx.run.log_metrics(m, step=it),
        echo=lambda line: print(line, flush=True),
    )
    inputs = [
        artifacts.finetune_checkpoint(),
        artifacts.predictor_checkpoint(),
        artifacts.retarget_train(),
        artifacts.stitch_sequences(),
    ]
    state_dir = artifacts.training_state_dir(ctx.stage)
    history = trainer.learn(
        checkpoint_dir=resume_or_start(
            trainer, state_dir, ctx.stage, sec, env_cfg, ctx.cfg.seed, inputs, ctx.log, code_fingerprint(ctx.stage)
        )
    )
    venv.close()
    save_outputs(artifacts.coadapt_dir(), trainer, human, predictor, tau_max=predictor.config.tau_max)

    per_iteration = [{"iteration": int(m["iteration"]), **iteration_summary(m)} for m in history]
    final = final_train_metrics(history)
    metrics = {
        "iterations": trainer.iteration,
        "total_steps": trainer.total_steps,
        **{k: v for k, v in per_iteration[-1].items() if k != "iteration"},
        "eta_plus_initial": per_iteration[0]["eta_plus"],  # the first iteration: the Stage-1 controller acting
        "exo_action_std": trainer.alg.actor.exo_std,
        **summary,
        **final,
    }
    write_json(artifacts.stage_metrics("coadapt"), {**metrics, "history": per_iteration})
    ctx.run.log_metrics({k: v for k, v in metrics.items() if isinstance(v, (int, float)) and not math.isnan(v)})
    for path in (artifacts.coadapt_human_checkpoint(), artifacts.coadapt_exo_checkpoint()):
        ctx.run.log_artifact(path, "checkpoint")
    ctx.log(
        f"{trainer.iteration} iterations, {trainer.total_steps} steps; eta+ {metrics['eta_plus_initial']:.3f} -> "
        f"{metrics['eta_plus']:.3f}, exo reward {metrics['mean_exo_reward']:.3f}, "
        f"human reward {metrics['mean_human_reward']:.3f} per step"
    )
