"""Deterministic policy evaluation on a split's clips, each episode started at the clip's frame 0.

Used by every training stage (experts now; distilled and unified policies later). Each env is put
on one (clip, episode) pair at frame 0 by reference state initialisation, the policy acts without
noise, and the env is followed until its first done: a tracking-failure termination (the 0.3 m
pelvis-referenced deviation of Sec. II-C) or the clip's end. Per episode it returns the
pelvis-referenced and world-frame tracked-body errors, whether it terminated, and the coverage:
the fraction of the clip completed before the world-frame error first exceeds `coverage_threshold_m`
(the paper's Cov., 0.3 m) or the episode terminated. The full metric set of Tables II-III
(`uniexo.eval.metrics`) comes with the evaluation stage; these records carry what it needs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import torch

COVERAGE_THRESHOLD_M = 0.3  # paper, Table II note (Cov.)
TRACK_THRESHOLD_M = 0.5  # paper, Table II note (Track.)


@dataclass
class EpisodeResult:
    clip: str
    skill: str
    episode: int
    frames: int  # frames of the clip
    steps: int  # policy steps survived
    terminated: bool
    coverage: float
    mean_tracking_error_m: float  # pelvis-referenced, mean over the 7 tracked bodies and the steps
    mean_world_error_m: float
    max_world_error_m: float
    track: bool  # world error stayed below TRACK_THRESHOLD_M throughout, and no termination

    def as_dict(self) -> dict:
        return asdict(self)


def start_on_clips(env, clips: torch.Tensor) -> None:
    """Put env i on clip `clips[i]` at frame 0 (after a reset: counters are zero)."""
    cmd = env.command_manager.get_term("motion")
    ids = torch.arange(env.num_envs, device=env.device)
    lib = cmd.library
    cmd.clip[:] = clips
    cmd.env_clip_start[:] = lib.clip_start[clips]
    cmd.env_clip_length[:] = lib.clip_length[clips]
    cmd.frame[:] = 0
    env.sim.reset(ids)
    cmd.write_reference_state(ids)
    env.episode_length_buf[:] = 0
    env.sim.forward()


@torch.inference_mode()
def evaluate_policy(
    env,
    policy: "Callable[[object], torch.Tensor]",
    episodes_per_clip: int = 1,
    coverage_threshold_m: float = COVERAGE_THRESHOLD_M,
) -> list[EpisodeResult]:
    """Roll `policy` (observation TensorDict -> actions) out on every clip of `env`'s motion library."""
    from tensordict import TensorDict

    from uniexo.envs.state import TrackingState
    from uniexo.envs.terminations import mean_body_deviation
    from uniexo.motion.skills import ALL_LABELS

    cmd = env.command_manager.get_term("motion")
    lib = cmd.library
    n = env.num_envs
    jobs = [(c, e) for c in range(lib.num_clips) for e in range(episodes_per_clip)]
    results: list[EpisodeResult] = []
    for b in range(0, len(jobs), n):
        batch = jobs[b : b + n]
        clips = torch.tensor([c for c, _ in batch] + [batch[0][0]] * (n - len(batch)), device=env.device)
        env.reset()
        start_on_clips(env, clips)
        obs = TensorDict(env.observation_manager.compute(), batch_size=[n])
        length = lib.clip_length[clips]
        alive = torch.ones(n, dtype=torch.bool, device=env.device)
        steps = torch.zeros(n, dtype=torch.long, device=env.device)
        covered = torch.zeros(n, dtype=torch.long, device=env.device)
        covering = torch.ones(n, dtype=torch.bool, device=env.device)
        terminated = torch.zeros(n, dtype=torch.bool, device=env.device)
        err_sum = torch.zeros(n, device=env.device)
        world_sum = torch.zeros(n, device=env.device)
        world_max = torch.zeros(n, device=env.device)
        for _ in range(int(length.max())):
            obs_dict, _, term, trunc, _ = env.step(policy(obs))
            obs = TensorDict(obs_dict, batch_size=[n])
            errors = TrackingState.of(env).errors()
            dev = mean_body_deviation(errors.pos)
            world = torch.linalg.vector_norm(errors.pos + errors.pelvis_pos[:, None, :], dim=-1).mean(-1)
            done = term | trunc
            live = alive & ~done  # the state read after a done belongs to the next episode
            err_sum += torch.where(live, dev, 0.0)
            world_sum += torch.where(live, world, 0.0)
            world_max = torch.where(live, torch.maximum(world_max, world), world_max)
            steps += alive.long()
            covering &= ~(term & alive) & ~(live & (world > coverage_threshold_m))
            covered += (covering & alive).long()
            terminated |= term & alive
            alive &= ~done
            if not bool(alive.any()):
                break
        rows = torch.stack(
            [steps.float(), covered.float(), terminated.float(), err_sum, world_sum, world_max, length.float()], 1
        ).tolist()
        for i, (c, e) in enumerate(batch):
            s, cov, t, es, ws, wm, frames = rows[i]
            counted = max(s - (1 if t else 0), 1)
            skill_id = int(lib.skill[lib.clip_start[c]])
            results.append(
                EpisodeResult(
                    clip=lib.clip_names[c],
                    skill=ALL_LABELS[skill_id],
                    episode=e,
                    frames=int(frames),
                    steps=int(s),
                    terminated=bool(t),
                    coverage=min(cov / max(frames - 1, 1), 1.0),
                    mean_tracking_error_m=es / counted,
                    mean_world_error_m=ws / counted,
                    max_world_error_m=wm,
                    track=(not t) and wm < TRACK_THRESHOLD_M,
                )
            )
    return results


def summarize(results: list[EpisodeResult]) -> dict[str, float]:
    """Means over episodes: coverage, track rate, termination rate, errors (m)."""
    if not results:
        return {}
    k = len(results)
    return {
        "episodes": k,
        "coverage": sum(r.coverage for r in results) / k,
        "track_rate": sum(r.track for r in results) / k,
        "termination_rate": sum(r.terminated for r in results) / k,
        "tracking_error_m": sum(r.mean_tracking_error_m for r in results) / k,
        "world_error_m": sum(r.mean_world_error_m for r in results) / k,
    }
