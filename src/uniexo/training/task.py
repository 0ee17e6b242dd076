"""The imitation task (paper Sec. II-C) as every training and evaluation stage builds it.

One builder turns the shared `env` params and a stage's clips into an `ImitationTaskConfig`, so the stages
differ only in the knobs they name (root-velocity reward, termination, pushes, a cap on the episode).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, make_imitation_env
from uniexo.motion.schema import FPS, MotionClip
from uniexo.sections.env import EnvConfig

if TYPE_CHECKING:
    from uniexo.envs.imitation_env import ImitationEnv


def build_task(
    env: EnvConfig,
    clips: Sequence[MotionClip],
    seed: int,
    *,
    num_envs: int | None = None,
    max_episode_s: float | None = None,
    **knobs: Any,
) -> ImitationTaskConfig:
    """The task whose episodes fit `clips`: as long as the longest of them (or `env.episode_length_s`), at most
    `max_episode_s`; `num_envs` envs (None: the `env` params') on the `env` device. `knobs` are the stage's own
    `ImitationTaskConfig` fields (they win over the `env` params': evaluation runs its own termination); every
    other field keeps the code's value."""
    length = env.episode_length(max(c.num_frames for c in clips) / FPS)
    if max_episode_s is not None:
        length = min(length, max_episode_s)
    count = env.num_envs if num_envs is None else num_envs
    from_params = {
        "rewards": env.rewards,
        "termination_threshold_m": env.termination_threshold_m,
        "cpu_engine": env.cpu_engine,
        "cpu_threads": env.cpu_threads,
    }
    return ImitationTaskConfig(
        num_envs=count, device=env.device, seed=seed, episode_length_s=length, **{**from_params, **knobs}
    )


def build_env(env: EnvConfig, clips: Sequence[MotionClip], seed: int, **options: Any) -> ImitationEnv:
    """The imitation env tracking `clips`, on `build_task(env, clips, seed, **options)`."""
    return make_imitation_env(build_task(env, clips, seed, **options), clips)
