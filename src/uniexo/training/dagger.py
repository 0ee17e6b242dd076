"""A DAgger round's data (paper Sec. III-B, Eq. 7): rollouts of the acting policy, labelled by the experts.

Each skill's clips get an env of their own; every visited state is labelled by the expert of that env's skill
(`learning.dagger.route_teacher_actions`, by the motion command's skill id). The round's 30-step sequences are
what `learning.aggregate.append_round` adds to the aggregate set.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import torch
from tensordict import TensorDict

from uniexo.learning.dagger import expert_acts, route_teacher_actions
from uniexo.motion.schema import MotionClip
from uniexo.sections.env import EnvConfig
from uniexo.training.task import build_env

LABELS = ("teacher_actions", "skill_id", "dones")  # per step, beside the observations


def collect(env, experts: dict, student, p_expert: float, steps: int) -> tuple[dict, float]:
    """Roll `steps` policy steps from a reset, each env acted on by its expert with probability `p_expert` and by
    `student` otherwise (None: the experts alone); the sequences dict of `learning.aggregate` and the mean squared
    difference of the acting policy's actions to the labels."""
    cmd = env.command_manager.get_term("motion")
    n = env.num_envs
    obs = TensorDict(env.reset()[0], batch_size=[n])
    acts_expert = expert_acts(p_expert, n, device=env.device)
    if student is not None:
        student.reset()
    rec: dict[str, list] = {"obs": [], **{k: [] for k in LABELS}}
    sq = torch.zeros((), device=env.device)
    with torch.inference_mode():
        for _ in range(steps):
            skill = cmd.skill_id.clone()
            labels = route_teacher_actions(skill, obs, experts)
            actions = labels if student is None else torch.where(acts_expert[:, None], labels, student(obs))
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
    seqs = {
        "obs": {g: torch.stack([o[g] for o in rec["obs"]], 1).cpu() for g in rec["obs"][0]},
        **{k: torch.stack(rec[k], 1).cpu() for k in LABELS},
    }
    return seqs, float(sq) / steps / labels.shape[-1]


def merge(parts: Sequence[dict]) -> dict:
    """Sequences dicts concatenated along the sequence axis, in order."""
    return {
        "obs": {g: torch.cat([s["obs"][g] for s in parts]) for g in parts[0]["obs"]},
        **{k: torch.cat([s[k] for s in parts]) for k in LABELS},
    }


def collect_round(
    env: EnvConfig,
    clips: Mapping[str, Sequence[MotionClip]],
    seed: int,
    experts: dict,
    student,
    p_expert: float,
    num_envs: int,
    steps: int,
    log: Callable[[str], None] = print,
) -> tuple[dict, dict[str, float]]:
    """One round's labelled sequences: `collect` on each skill's `clips` in an env of its own (`num_envs` envs),
    merged in `clips`' order; and the acting policy's action MSE to the labels per skill."""
    parts, mse = [], {}
    for skill, own in clips.items():
        sim = build_env(env, own, seed, num_envs=num_envs)
        seqs, mse[skill] = collect(sim, experts, student, p_expert, steps)
        sim.close()
        parts.append(seqs)
        log(f"{skill} {num_envs} x {steps} pairs, action MSE to the labels {mse[skill]:.4f}")
    return merge(parts), mse


def action_error(student, seqs: dict, device: str) -> float:
    """The student's mean squared action difference to the labels of `seqs`, unrolled from zeros per sequence on
    the mean latent (after retraining: how well it learned the round's states)."""
    with torch.inference_mode():
        obs = {g: v.float().to(device).transpose(0, 1) for g, v in seqs["obs"].items()}
        roll = student.unroll(obs, seqs["dones"].to(device).T, sample=False)
        return float(((roll.actions - seqs["teacher_actions"].to(device).transpose(0, 1)) ** 2).mean())
