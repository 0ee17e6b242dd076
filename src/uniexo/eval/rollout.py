"""Deterministic policy evaluation on a split's clips, each episode started at the clip's frame 0.

Used by every training stage and by `evaluate`. Each env is put on one (clip, episode) pair at frame 0
by reference state initialisation, the policy acts without noise (a recurrent policy's state reset at
the start), and the env is followed until its first done: a tracking-failure termination (the 0.3 m
pelvis-referenced deviation of Sec. II-C) or the clip's end. The tracked-body errors and the pelvis
height are read at frame 0 and after every step the episode survives; their episode metrics (Track.,
Upright, Cov., MPJPE, ...) are `uniexo.eval.metrics`'s, the one definition of Tables II-III.

The state of the step that ends an episode is never read: mjlab resets a done env inside that step.
The clip's end is detected one step after its last frame is reached, so an episode that runs a clip of
F frames to its end is observed on all F (tests/eval). `record` reads extra per-frame signals (joint
angles, activations, a policy's latent) at the same frames, returned per episode in
`EpisodeResult.traces`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from uniexo.eval.metrics import episode_metrics_from_errors, frame_errors
from uniexo.motion.skills import ALL_LABELS

PROGRESS_STEPS = 500  # a progress line this often inside a batch (a paper-size clip is ~3600 steps)


@dataclass
class EpisodeResult:
    clip: str
    skill: str
    episode: int
    frames: int  # frames of the clip
    steps: int  # policy steps taken (the one that ended the episode included)
    terminated: bool
    coverage: float
    mean_tracking_error_m: float  # pelvis-aligned, mean over the 6 non-pelvis bodies and the observed frames
    mean_world_error_m: float
    max_world_error_m: float
    track: bool  # world error below 0.5 m on every frame run (Table II's Track.; a termination does not enter)
    upright: bool = False  # no termination and the pelvis above 0.80 m throughout
    mpjpe_mm: float = float("nan")  # 1000 x mean_tracking_error_m
    min_pelvis_height_m: float = float("nan")
    track_full: bool = False  # track, and the episode ran to the clip's end (no deviation termination)
    clip_index: int = -1  # the clip's index in the env's motion library
    traces: dict[str, np.ndarray] = field(default_factory=dict, repr=False)  # `record` signals, (observed, ...)

    def as_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if k != "traces"}


def start_on_clips(env, clips: torch.Tensor) -> dict:
    """Start env i on clip `clips[i]` at frame 0 through the env's own reset (`MotionCommand.place`): the same
    path a training episode starts on, so the first observation shows what training shows after a reset at
    that frame (the reference one frame ahead of the body: the frame the next step is rewarded against).
    Returns the observation groups."""
    cmd = env.command_manager.get_term("motion")
    cmd.place(clips)
    try:
        obs, _ = env.reset(env_ids=torch.arange(env.num_envs, device=env.device))
    finally:
        cmd.place(None)
    return obs


def _frame_signals(env) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(world error, pelvis-aligned error, pelvis height) of every env's body against the reference frame it is
    at: the frame before the command's (reset and every step advance the reference past the body, see
    `start_on_clips`), i.e. the frame training's reward and termination compared it with."""
    from uniexo.envs.state import (  # lazy: envs.state loads warp and mjlab (~5 s); the metrics helpers here must not
        TrackingState,
        reference_errors,
    )

    state = TrackingState.of(env)
    cmd = state.command
    kin = state.kinematics()
    data = env.sim.data
    row = cmd.library.table[torch.clamp(cmd.flat_frame - 1, min=cmd.env_clip_start)]
    errors = reference_errors(kin, row, cmd.env_origins, data.qpos[:, cmd.qpos_adr], data.qvel[:, cmd.qvel_adr])
    world, aligned = frame_errors(errors.pos + errors.pelvis_pos[:, None, :])  # offsets p_ref - p
    height = kin.pos[:, 0, 2] - cmd.env_origins[:, 2]
    return world, aligned, height


@torch.inference_mode()
def evaluate_policy(
    env,
    policy: "Callable[[object], torch.Tensor]",
    episodes_per_clip: int = 1,
    clips: Sequence[int] | None = None,
    record: "dict[str, Callable[[object], torch.Tensor]] | None" = None,
    jobs: Sequence[tuple[int, int]] | None = None,
    traced: Sequence[bool] | None = None,
    on_batch: "Callable[[range], None] | None" = None,
    log: "Callable[[str], None] | None" = None,
) -> list[EpisodeResult]:
    """Roll `policy` (observation TensorDict -> actions) out on `clips` (indices into `env`'s motion
    library; default all), `episodes_per_clip` episodes each, `env.num_envs` at a time.

    `jobs` lists the (clip, episode) pairs instead; `traced[j]` says whether job j keeps the `record`
    signals (default all: at paper sizes keep few); `on_batch(range of job indices)` runs after the envs
    are placed on a batch's clips, before its first step (env i holds job range[i]: per-env pushes, routes).
    `log` gets a progress line every `PROGRESS_STEPS` steps and at the end of each batch, with an ETA.
    """

    from tensordict import TensorDict  # lazy: tensordict is slow to import, and only the batched rollout needs it

    cmd = env.command_manager.get_term("motion")
    lib = cmd.library
    n = env.num_envs
    record = record or {}
    if jobs is None:
        chosen = range(lib.num_clips) if clips is None else [int(c) for c in clips]
        jobs = [(c, e) for c in chosen for e in range(episodes_per_clip)]
    traced = [True] * len(jobs) if traced is None else list(traced)
    results: list[EpisodeResult] = []
    reset = getattr(policy, "reset", None)
    batches, t0 = math.ceil(len(jobs) / n), time.perf_counter()
    for b in range(0, len(jobs), n):
        batch = jobs[b : b + n]
        clip_ids = torch.tensor([c for c, _ in batch] + [batch[0][0]] * (n - len(batch)), device=env.device)
        keep = [i for i in range(len(batch)) if traced[b + i]]
        rows = torch.tensor(keep, dtype=torch.long, device=env.device)
        slot = {i: j for j, i in enumerate(keep)}  # env row -> its column in the traces
        obs = TensorDict(start_on_clips(env, clip_ids), batch_size=[n])
        if on_batch is not None:
            on_batch(range(b, b + len(batch)))
        if callable(reset):
            reset()
        length = lib.clip_length[clip_ids]  # frames; a complete episode observes the first length - 1 (see below)
        alive = torch.ones(n, dtype=torch.bool, device=env.device)
        observed = torch.ones(n, dtype=torch.long, device=env.device)  # frame 0
        steps = torch.zeros(n, dtype=torch.long, device=env.device)
        terminated = torch.zeros(n, dtype=torch.bool, device=env.device)
        series = [_frame_signals(env)]
        traces = {k: [fn(env)[rows]] for k, fn in record.items()} if keep else {}
        for step in range(int(length.max())):
            if log is not None and step and step % PROGRESS_STEPS == 0:
                log(f"batch {b // n + 1}/{batches}: step {step}/{int(length.max())}, {int(alive.sum())} envs running")
            obs_dict, _, term, trunc, _ = env.step(policy(obs))
            obs = TensorDict(obs_dict, batch_size=[n])
            done = term | trunc
            live = alive & ~done  # the state read after a done belongs to the next episode
            series.append(_frame_signals(env))
            for k in traces:
                traces[k].append(record[k](env)[rows])
            observed += live.long()
            steps += alive.long()
            terminated |= term & alive
            alive &= ~done
            if not bool(alive.any()):
                break
        world, aligned, height = (torch.stack(s).cpu().numpy() for s in zip(*series))  # (frames, n) each
        stacked = {k: torch.stack(v).cpu().numpy() for k, v in traces.items()}
        counts = torch.stack([observed, steps, terminated.long(), length]).cpu().tolist()
        for i, (c, e) in enumerate(batch):
            k, s, t, frames = (row[i] for row in counts)
            m = episode_metrics_from_errors(world[:k, i], aligned[:k, i], height[:k, i], bool(t), max(frames - 1, 1))
            results.append(
                EpisodeResult(
                    clip=lib.clip_names[c],
                    skill=ALL_LABELS[int(lib.skill[lib.clip_start[c]])],
                    episode=e,
                    frames=int(frames),
                    steps=int(s),
                    terminated=bool(t),
                    coverage=m["coverage"],
                    mean_tracking_error_m=m["mpjpe_mm"] / 1000.0,
                    mean_world_error_m=m["world_mpjpe_mm"] / 1000.0,
                    max_world_error_m=m["max_world_error_m"],
                    track=m["track"],
                    track_full=m["track_full"],
                    upright=m["upright"],
                    mpjpe_mm=m["mpjpe_mm"],
                    min_pelvis_height_m=m["min_pelvis_height_m"],
                    clip_index=c,
                    traces={name: v[:k, slot[i]] for name, v in stacked.items()} if i in slot else {},
                )
            )
        if log is not None:
            done, elapsed = b // n + 1, time.perf_counter() - t0
            log(
                f"batch {done}/{batches}: {len(results)}/{len(jobs)} episodes, {elapsed:.1f} s, "
                f"ETA {elapsed / done * (batches - done):.0f} s"
            )
    return results


def summarize(results: list[EpisodeResult]) -> dict[str, float]:
    """Means over episodes: coverage, track and upright rates, termination rate, errors (m) and MPJPE (mm)."""
    if not results:
        return {}
    k = len(results)
    return {
        "episodes": k,
        "coverage": sum(r.coverage for r in results) / k,
        "track_rate": sum(r.track for r in results) / k,
        "track_full_rate": sum(r.track_full for r in results) / k,
        "upright_rate": sum(r.upright for r in results) / k,
        "termination_rate": sum(r.terminated for r in results) / k,
        "tracking_error_m": sum(r.mean_tracking_error_m for r in results) / k,
        "world_error_m": sum(r.mean_world_error_m for r in results) / k,
        "mpjpe_mm": sum(r.mpjpe_mm for r in results) / k,
    }
