"""Evaluation of the human policies of the three training stages in one batched rollout (paper "Results").

Every episode of the evaluation is a `Job`: a policy stage (experts, distilled, unified), a clip of
the env's motion library, a push impulse and an episode number. All jobs share one env: each env
row acts with its job's policy (`RoutedPolicy`: every policy runs on every row, so a recurrent
policy keeps its per-env latent, and each row takes its own policy's action) and is pushed with its
job's impulse (`set_push_impulses`), so the experts, the distilled and the unified policy, every
push level and the stitched sequences run side by side instead of one after another.

The push is the env's `PelvisPush` event (a 0.25 s horizontal push at 0.90 m on the pelvis in every 2 s
of an episode, the first 2 s included, at a phase and direction drawn per env at its reset, paper
"Robustness to perturbation"), built at the largest impulse; its force is set per env before each batch
(impulse 0: no push).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from uniexo.envs.state import TrackingState
from uniexo.eval.metrics import UPRIGHT_PELVIS_HEIGHT_M, rate
from uniexo.eval.rollout import EpisodeResult, evaluate_policy

STAGES = ("experts", "distilled", "unified")  # Table II's column groups, in its order
STAGE_LABELS = {"experts": "Single-skill experts", "distilled": "Distilled (DAgger)", "unified": "Unified"}


@dataclass(frozen=True)
class Job:
    stage: str  # experts | distilled | unified
    policy: str  # the RoutedPolicy key: "experts/walk", "distilled", "unified"
    clip: int  # index in the env's motion library
    skill: str  # the clip's skill (a stitched sequence: "sequence")
    impulse: float  # N s; 0 = no push
    episode: int
    traced: bool = False  # keep its per-frame signals (figures, latent, key frames)


class RoutedPolicy:
    """Row i of the action is `policies[route[i]](obs)[i]`; `reset()` resets every recurrent policy."""

    def __init__(self, policies: Mapping[str, Callable]):
        self.names = list(policies)
        self.policies = dict(policies)
        self.route: torch.Tensor | None = None
        self.active: list[str] = []

    def set_route(self, names: Sequence[str], device) -> None:
        unknown = sorted(set(names) - set(self.names))
        if unknown:
            raise KeyError(f"no policy {unknown}; have {self.names}")
        self.route = torch.tensor([self.names.index(k) for k in names], dtype=torch.long, device=device)
        self.active = [k for k in self.names if k in set(names)]

    def reset(self) -> None:
        for p in self.policies.values():
            if callable(getattr(p, "reset", None)):
                p.reset()

    def __call__(self, obs) -> torch.Tensor:
        if self.route is None:  # no route set: every row follows the first policy
            return self.policies[self.names[0]](obs)
        # only the policies some row follows in this batch run; torch.where keeps the device free of syncs
        out = None
        for k in self.active:
            action = self.policies[k](obs)
            out = action if out is None else torch.where((self.route == self.names.index(k))[:, None], action, out)
        return out

    def latent(self, name: str, n: int, device) -> torch.Tensor:
        """The latent z_t policy `name` acted on last (zeros before its first step or for a feed-forward policy)."""
        get = getattr(self.policies[name], "get_hidden_state", None)
        z = get() if callable(get) else None
        if z is None:
            dim = getattr(self.policies[name], "latent_dim", 1)
            return torch.zeros(n, dim, device=device)
        return z[0]


def set_push_impulses(env, impulses: torch.Tensor) -> None:
    """Per-env push impulse (N s) of the env's push event (built with `push_impulse_ns` > 0)."""
    push = env.event_manager.get_term_cfg("push").func
    push.force = (impulses.to(env.device, torch.float32) / (push.duration * env.step_dt))[:, None]


def recorders(env, policy: RoutedPolicy, latent_of: str = "unified") -> dict[str, Callable]:
    """Per-frame signals the figures read: joint angles/velocities (28), tracked-body positions (7, 3) and the
    robot's qpos (root + 28 joints, for rendering) without the env origin, activations (80), the latent."""
    cmd = env.command_manager.get_term("motion")
    root = torch.arange(cmd.root_qadr, cmd.root_qadr + 7, device=env.device)
    qpos_idx = torch.cat([root, cmd.qpos_adr])

    def qpos(e):
        q = e.sim.data.qpos[:, qpos_idx].clone()
        q[:, 0:3] -= cmd.env_origins
        return q

    return {
        "q": lambda e: e.sim.data.qpos[:, cmd.qpos_adr],
        "qd": lambda e: e.sim.data.qvel[:, cmd.qvel_adr],
        "body_pos": lambda e: TrackingState.of(e).kinematics().pos[:, :7] - cmd.env_origins[:, None, :],
        "qpos": qpos,
        "act": lambda e: TrackingState.of(e).activations(),
        "latent": lambda e: policy.latent(latent_of, e.num_envs, e.device),
    }


def run_jobs(env, policy: RoutedPolicy, jobs: Sequence[Job], log=None) -> list[EpisodeResult]:
    """Every job's episode (in job order), routed and pushed per env."""
    n = env.num_envs

    def on_batch(idx: range) -> None:
        batch = [jobs[j] for j in idx]
        pad = [batch[0]] * (n - len(batch))
        policy.set_route([j.policy for j in batch + pad], env.device)
        set_push_impulses(env, torch.tensor([j.impulse for j in batch] + [0.0] * len(pad)))

    return evaluate_policy(
        env,
        policy,
        jobs=[(j.clip, j.episode) for j in jobs],
        traced=[j.traced for j in jobs],
        record=recorders(env, policy),
        on_batch=on_batch,
        log=log,
    )


def make_jobs(
    skill_clips: Mapping[str, Sequence[int]],
    sequences: Sequence[int],
    distilled_round: int | None,
    impulses: Sequence[float],
    episodes_per_clip: int,
    push_episodes_per_clip: int,
) -> list[Job]:
    """Table II episodes (no push), push episodes at every impulse, and the unified policy on every stitched
    sequence; an episode both need is run once. A zero impulse adds no episodes: a push-free episode is
    deterministic (no action noise, frame 0), so its repeats would be copies, and the Table II episodes are the
    push curve's 0 N s point. Traced: the unified policy's first push-free episode of each clip and of the first
    sequence."""
    keys: dict[tuple, Job] = {}
    for stage in STAGES:
        if stage == "distilled" and distilled_round is None:
            continue
        for skill, clips in skill_clips.items():
            name = f"experts/{skill}" if stage == "experts" else stage
            for c in clips:
                wanted = [(0.0, e) for e in range(episodes_per_clip)]
                wanted += [(float(p), e) for p in impulses if p > 0 for e in range(push_episodes_per_clip)]
                for p, e in wanted:
                    traced = stage == "unified" and p == 0.0 and e == 0
                    keys.setdefault((stage, c, p, e), Job(stage, name, c, skill, p, e, traced))
    for i, c in enumerate(sequences):
        keys.setdefault(("unified", c, 0.0, 0), Job("unified", "unified", c, "sequence", 0.0, 0, i == 0))
    return list(keys.values())


def _row(results: list[EpisodeResult]) -> dict[str, float]:
    return {
        "track_rate": rate(r.track for r in results),
        "track_full_rate": rate(r.track_full for r in results),
        "upright_rate": rate(r.upright for r in results),
        "coverage": float(np.mean([r.coverage for r in results])) if results else float("nan"),
        "mpjpe_mm": float(np.mean([r.mpjpe_mm for r in results])) if results else float("nan"),
        "world_error_mm": float(np.mean([1000 * r.mean_world_error_m for r in results])) if results else float("nan"),
        "episodes": len(results),
    }


def stage_table(
    jobs: Sequence[Job], results: Sequence[EpisodeResult], skills: Sequence[str], episodes_per_clip: int
) -> dict[str, dict]:
    """Table II: per stage and skill the rates and errors of the push-free episodes, and the mean over skills."""
    table: dict[str, dict] = {}
    for stage in STAGES:
        rows = {}
        for skill in skills:
            picked = [
                r
                for j, r in zip(jobs, results)
                if j.stage == stage and j.skill == skill and j.impulse == 0.0 and j.episode < episodes_per_clip
            ]
            if picked:
                rows[skill] = _row(picked)
        if rows:
            keys = [k for k in next(iter(rows.values())) if k != "episodes"]
            rows["mean"] = {k: float(np.mean([rows[s][k] for s in rows])) for k in keys}
            rows["mean"]["episodes"] = sum(rows[s]["episodes"] for s in rows if s != "mean")
            table[stage] = rows
    return table


def push_curves(
    jobs: Sequence[Job], results: Sequence[EpisodeResult], impulses: Sequence[float], episodes: int
) -> dict[str, dict[str, float]]:
    """Upright rate per stage at each impulse, over the four skills' test clips (at 0 N s: the push-free episodes)."""
    out: dict[str, dict[str, float]] = {}
    for stage in STAGES:
        curve = {}
        for p in impulses:
            picked = [
                r.upright
                for j, r in zip(jobs, results)
                if j.stage == stage and j.skill != "sequence" and j.impulse == float(p) and j.episode < episodes
            ]
            if picked:
                curve[f"{float(p):g}"] = rate(picked)
        if curve:
            out[stage] = curve
    return out


def sequence_summary(jobs: Sequence[Job], results: Sequence[EpisodeResult]) -> dict[str, float]:
    """The unified policy on the held-out stitched sequences (run without the deviation termination): no-fall rate
    (the pelvis stays above the Upright height, 0.80 m, throughout: the paper's "stay on their feet", 92.0 %),
    tracking and coverage."""
    picked = [r for j, r in zip(jobs, results) if j.skill == "sequence"]
    row = _row(picked)
    row.pop("upright_rate")
    return {"no_fall_rate": rate(r.min_pelvis_height_m > UPRIGHT_PELVIS_HEIGHT_M for r in picked), **row}
