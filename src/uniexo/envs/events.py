"""The push perturbation used in evaluation (off by default).

Every `period_s` of each episode, a horizontal push of `duration_s` starts at a random offset in
the period (so at a random gait phase) in a random horizontal direction. Its force is
impulse / duration, applied at `height_m` above the floor on the pelvis line (as an `xfrc_applied`
force at the pelvis com plus the moment of the offset). A "step"-mode term: it runs once per policy
step, and the force holds over that step's physics substeps.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv
    from mjlab.managers.event_manager import EventTermCfg


def push_wrench(direction: torch.Tensor, magnitude: float, point: torch.Tensor, com: torch.Tensor) -> torch.Tensor:
    """(N, 6) [force, torque at com] of a force `magnitude * direction` applied at `point`."""
    force = direction * magnitude
    return torch.cat([force, torch.cross(point - com, force, dim=-1)], dim=-1)


class PelvisPush:
    """Class-based mjlab event term; params: impulse (N s), period_s, duration_s, height_m, body."""

    def __init__(self, cfg: "EventTermCfg", env: "ManagerBasedRlEnv"):
        p = cfg.params
        self.env = env
        dt = env.step_dt
        self.period = max(1, round(p.get("period_s", 2.0) / dt))
        self.duration = max(1, round(p.get("duration_s", 0.25) / dt))
        if self.duration > self.period:
            raise ValueError(f"push duration {self.duration} steps exceeds its period {self.period} steps")
        self.force = float(p["impulse"]) / (self.duration * dt)
        self.height = float(p.get("height_m", 0.90))
        mj = env.sim.mj_model
        self.body = int(mj.body(f"{p.get('entity_name', 'robot')}/{p.get('body', 'pelvis')}").id)
        n = env.num_envs
        self.start = torch.zeros(n, dtype=torch.long, device=env.device)
        self.direction = torch.zeros(n, 3, device=env.device)

    def reset(self, env_ids: torch.Tensor | slice | None = None) -> None:
        pass  # the period restarts with the episode (episode_length_buf), which resamples below

    def __call__(self, env: "ManagerBasedRlEnv", env_ids, **_params) -> None:
        k = env.episode_length_buf % self.period
        new = k == 0
        n = env.num_envs
        start = (torch.rand(n, device=env.device) * (self.period - self.duration + 1)).long()
        angle = torch.rand(n, device=env.device) * (2 * math.pi)
        direction = torch.stack([torch.cos(angle), torch.sin(angle), torch.zeros_like(angle)], dim=-1)
        self.start = torch.where(new, start, self.start)
        self.direction = torch.where(new[:, None], direction, self.direction)
        active = (k >= self.start) & (k < self.start + self.duration)
        d = env.sim.data
        pelvis = d.xpos[:, self.body]
        point = torch.cat([pelvis[:, 0:2], torch.full_like(pelvis[:, 0:1], self.height)], dim=-1)
        wrench = push_wrench(self.direction, self.force, point, d.xipos[:, self.body])
        d.xfrc_applied[:, self.body] = wrench * active[:, None].to(wrench.dtype)
