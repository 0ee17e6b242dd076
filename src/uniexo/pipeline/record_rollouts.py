"""Stage `record_rollouts`: the frozen unified policy rolled out for the Stage-1 predictor (paper Sec. II-E).

The fine-tuned policy (`artifacts.finetune_checkpoint()`, acting on its mean latent, no noise) tracks
every training clip of the four skills, every stitched transition sequence and every validation clip, each
from frame 0 until its end, a tracking failure or `max_seconds` (`eval.rollout.evaluate_policy`), with
the exoskeleton off. At every 100 Hz frame it records both legs' hip flexion angle and velocity, the
sagittal hip net moment and foot contact (`envs.hip_signals`), the frame's skill label and, after the
rollout, the gait phase from the contacts. Output: the Parquet set of `predictor.rollouts` (partitioned
by skill), validation clips marked `split: validation` (the predictor's held-out rollouts; the test clips
are `evaluate`'s alone).

The net moment is compared with inverse dynamics on recorded states: for `inverse_dynamics_rollouts`
rollouts, mj_inverse on (qpos, qvel, central-difference qacc) of every frame, raw and both low-passed at
6 Hz (the predictor's target filter); the metrics name the differences (see `envs.hip_signals`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from uniexo import artifacts
from uniexo.envs.imitation_env_cfg import make_imitation_env
from uniexo.errors import InputError
from uniexo.io import atomic_path, write_json
from uniexo.motion.schema import read_motion
from uniexo.motion.skills import ALL_LABELS
from uniexo.pipeline.context import StageContext
from uniexo.predictor.rollouts import Rollout, write_rollouts
from uniexo.predictor.targets import lowpass_sos, lowpass_zero_phase
from uniexo.training.task import build_task


def rollout_items():
    """(clip, source, split) of everything the policy is rolled out on, in a fixed order."""

    def four_skills(path):
        return [c for c in read_motion(path) if set(c.skill.tolist()) <= set(artifacts.SKILLS)]

    items = [(c, "clip", "train") for c in four_skills(artifacts.retarget_train())]
    items += [(c, "sequence", "train") for c in read_motion(artifacts.stitch_sequences())]
    items += [(c, "clip", "validation") for c in four_skills(artifacts.retarget_validation())]
    if not items:
        raise InputError(artifacts.retarget_train(), "no clips of the four skills to roll out", field="skill")
    return items


def items_line(items, episodes_per_clip: int) -> str:
    """What the log says is rolled out: the items, how many are held out (the validation clips; the test clips are
    never rolled out here) and the episodes of each."""
    held = sum(split == "validation" for _, _, split in items)
    return f"{len(items)} items ({held} held out: validation clips) x {episodes_per_clip} episodes"


def hip_record(env):
    """The per-frame recorder for `evaluate_policy`: the hip signals as one (N, 8) tensor, columns angle (l, r),
    velocity (l, r), moment (l, r), contact (l, r) as 0/1."""
    import torch  # slow import

    from uniexo.envs.hip_signals import read_hip_signals  # slow import (torch)

    s = read_hip_signals(env)
    return torch.cat([s.angle, s.velocity, s.moment, s.contact.to(s.angle.dtype)], dim=1)


def state_record(env):
    """(N, nq + nv) simulation state, for the inverse-dynamics comparison."""
    import torch  # slow import

    d = env.sim.data
    return torch.cat([d.qpos[:], d.qvel[:]], dim=1)  # [:] unwraps mjlab's TorchArray


def to_rollout(k: int, result, source: str, split: str, min_swing_steps: int):
    import torch  # slow import

    from uniexo.envs.hip_signals import gait_phase  # slow import (torch)

    hip = np.asarray(result.traces["hip"], dtype=np.float64)
    contact = hip[:, 6:8] > 0.5
    phase = gait_phase(torch.from_numpy(contact), min_swing_steps).numpy()
    return Rollout(
        rollout=k,
        item=result.clip,
        source=source,
        split=split,
        terminated=result.terminated,
        skill=np.array([ALL_LABELS[int(s)] for s in result.traces["skill"]]),
        angle=hip[:, 0:2],
        velocity=hip[:, 2:4],
        moment=hip[:, 4:6],
        contact=contact,
        phase=phase,
    )


def inverse_dynamics_check(model, results, rollouts, count: int, prefix: str = "robot/") -> dict[str, float]:
    """Forward-simulation net moment vs mj_inverse on `count` rollouts spread over the set (interior frames)."""
    from uniexo.envs.hip_signals import HipIndex, central_difference, inverse_dynamics_hip_moment  # slow: torch

    index = HipIndex.from_model(model, prefix=prefix)
    usable = [k for k, r in enumerate(rollouts) if r.steps >= 5]
    if count == 0 or not usable:
        return {}
    chosen = [
        usable[i] for i in np.unique(np.linspace(0, len(usable) - 1, min(count, len(usable))).round().astype(int))
    ]
    sos = lowpass_sos(6.0, 2)
    ours, inv, ours_lp, inv_lp = [], [], [], []
    for k in chosen:
        state = np.asarray(results[k].traces["state"], dtype=np.float64)
        qpos, qvel = state[:, : model.nq], state[:, model.nq :]
        m_inv = inverse_dynamics_hip_moment(model, qpos, qvel, central_difference(qvel, 0.01), index)
        m_ours = rollouts[k].moment
        inner = slice(1, -1)  # central differences only
        ours.append(m_ours[inner])
        inv.append(m_inv[inner])
        ours_lp.append(lowpass_zero_phase(m_ours, sos)[inner])
        inv_lp.append(lowpass_zero_phase(m_inv, sos)[inner])
    a, b, a_lp, b_lp = (np.concatenate(x).ravel() for x in (ours, inv, ours_lp, inv_lp))
    rms = lambda x: float(np.sqrt(np.mean(x**2)))  # noqa: E731
    return {
        "inverse_dynamics/rollouts": len(chosen),
        "inverse_dynamics/frames": len(a) // 2,
        "inverse_dynamics/rms_moment_nm": rms(a),
        "inverse_dynamics/rms_difference_nm": rms(a - b),
        "inverse_dynamics/median_abs_difference_nm": float(np.median(np.abs(a - b))),
        "inverse_dynamics/relative_rms_difference": rms(a - b) / max(rms(a), 1e-9),
        "inverse_dynamics/correlation": float(np.corrcoef(a, b)[0, 1]) if len(a) > 2 else float("nan"),
        "inverse_dynamics/lowpass_rms_difference_nm": rms(a_lp - b_lp),
        "inverse_dynamics/lowpass_relative_rms_difference": rms(a_lp - b_lp) / max(rms(a_lp), 1e-9),
    }


def summary(rollouts) -> dict[str, float]:
    """Row counts (per skill, split, source), rollouts, strides and per-skill peak |moment| of the recorded set."""
    out: dict[str, float] = {"rollouts": len(rollouts), "rows": sum(r.steps for r in rollouts)}
    for split in ("train", "validation"):
        out[f"rows/{split}"] = sum(r.steps for r in rollouts if r.split == split)
        out[f"rollouts/{split}"] = sum(r.split == split for r in rollouts)
    for source in ("clip", "sequence"):
        out[f"rollouts/{source}"] = sum(r.source == source for r in rollouts)
    out["terminated_fraction"] = float(np.mean([r.terminated for r in rollouts]))
    skill = np.concatenate([r.skill for r in rollouts])
    moment = np.abs(np.concatenate([r.moment for r in rollouts])).max(axis=1)
    phase = np.concatenate([r.phase for r in rollouts])
    for label in sorted(set(skill.tolist())):
        sel = skill == label
        out[f"rows/skill/{label}"] = int(sel.sum())
        out[f"peak_moment_nm/{label}"] = float(moment[sel].max())
        out[f"p99_moment_nm/{label}"] = float(np.percentile(moment[sel], 99))
    out["gait_phase_labelled_fraction"] = float(np.isfinite(phase).mean())
    out["strides"] = int((phase == 0.0).sum())  # complete touchdown-to-touchdown cycles, both legs
    return out


@dataclass
class Recording:
    """What `record` rolled out: the stage's rollouts, the episode results behind them and the run's facts."""

    rollouts: list  # predictor.rollouts.Rollout, one per episode
    results: list  # eval.rollout.EpisodeResult, one per episode
    mj_model: object  # the env's MuJoCo model (the inverse-dynamics check)
    policy_state: dict  # the policy checkpoint's counters (start_round, ...)
    num_envs: int
    limit_s: float
    build_s: float
    rollout_s: float


def record(
    items, sec, env_cfg, seed: int, checkpoint, log, episodes_per_clip: int = 1, with_state: bool = False
) -> Recording:
    """Roll the policy at `checkpoint` out deterministically from frame 0 on `items` ((clip, kind, split) as
    `rollout_items` gives them), `episodes_per_clip` each, recording the hip signals (and the full state with
    `with_state`): the stage's rollouts."""
    from uniexo.eval.rollout import evaluate_policy  # slow import (torch)
    from uniexo.rl.checkpoint import load_actor  # slow import (torch)

    clips = [c for c, _, _ in items]
    jobs = len(items) * episodes_per_clip
    num_envs = min(sec.num_envs, jobs)
    task = build_task(env_cfg, clips, seed, num_envs=num_envs, max_episode_s=sec.max_seconds)  # 0.3 m termination
    limit = task.episode_length_s
    log(f"{items_line(items, episodes_per_clip)}, {num_envs} envs on {env_cfg.device}, up to {limit:.1f} s each")
    t0 = time.perf_counter()
    env = make_imitation_env(task, clips)
    policy, state = load_actor(checkpoint, env_cfg.device)
    cmd = env.command_manager.get_term("motion")
    signals = {"hip": hip_record, "skill": lambda e: cmd.skill_id}
    if with_state:
        signals["state"] = state_record
    batches = -(-jobs // num_envs)
    build_s = time.perf_counter() - t0
    log(f"env built in {build_s:.1f} s")
    t1 = time.perf_counter()

    def progress(batch: range) -> None:
        done = batch.start // num_envs
        eta = f", ETA {(time.perf_counter() - t1) / done * (batches - done):.0f} s" if done else ""
        log(f"batch {done + 1}/{batches}: episodes {batch.start}-{batch.stop - 1}{eta}")

    # evaluate_policy copies each batch's results to the host, so the device's work is done when it returns
    results = evaluate_policy(env, policy, episodes_per_clip=episodes_per_clip, record=signals, on_batch=progress)
    rollout_s = time.perf_counter() - t1
    log(f"rolled out in {rollout_s:.1f} s")
    model = env.sim.mj_model
    env.close()
    min_swing = max(1, int(round(sec.min_swing_s * 100)))
    rollouts = [to_rollout(k, res, *items[res.clip_index][1:], min_swing) for k, res in enumerate(results)]
    return Recording(rollouts, results, model, state, num_envs, limit, build_s, rollout_s)


def run_record_rollouts(ctx: StageContext) -> None:
    from uniexo.eval.rollout import summarize  # slow import (torch)

    sec = ctx.section
    rec = record(
        rollout_items(),
        sec,
        ctx.cfg.env,
        ctx.cfg.seed,
        artifacts.finetune_checkpoint(),
        ctx.log,
        with_state=sec.inverse_dynamics_rollouts > 0,
    )
    rollouts, results, model, state = rec.rollouts, rec.results, rec.mj_model, rec.policy_state
    ctx.log(f"recorded {sum(r.steps for r in rollouts)} frames from {len(rollouts)} rollouts")
    with atomic_path(artifacts.rollouts()) as tmp:
        write_rollouts(tmp, rollouts)
    metrics = summary(rollouts)
    metrics.update({f"tracking/{k}": v for k, v in summarize(results).items()})
    metrics.update(inverse_dynamics_check(model, results, rollouts, sec.inverse_dynamics_rollouts))
    metrics["policy_start_round"] = int(state.get("start_round", -1))
    write_json(artifacts.rollout_metrics(), metrics)
    ctx.run.log_metrics(metrics)
    ctx.log(
        f"{metrics['rows']} rows; peak |moment| "
        + ", ".join(f"{k.split('/')[-1]} {v:.1f}" for k, v in metrics.items() if k.startswith("peak_moment_nm/"))
        + " N*m"
        + (
            f"; vs mj_inverse: rms difference {metrics['inverse_dynamics/rms_difference_nm']:.2f} N*m "
            f"({100 * metrics['inverse_dynamics/relative_rms_difference']:.0f} %)"
            if "inverse_dynamics/rms_difference_nm" in metrics
            else ""
        )
    )
