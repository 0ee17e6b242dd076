"""The push perturbation used in evaluation (off by default).

Every `period_s` of each episode, a horizontal push of `duration_s` starts at a random offset in
the period (so at a random gait phase) in a random horizontal direction. Its force is
impulse / duration, applied at `height_m` above the floor on the pelvis line (as an `xfrc_applied`
force at the pelvis com plus the moment of the offset). A "step"-mode term: it runs once per policy
step, and the force holds over that step's physics substeps.

Timing. mjlab runs step events after a step's physics and after `episode_length_buf += 1`, so the
force written at episode step k acts on the episode's step k (0-based: the physics of the k-th
policy step after the reset). The first period's offset and direction are drawn at the reset, for the
envs being reset (the event never sees k = 0: the first call after a reset has k = 1), later ones
when k reaches a multiple of the period. Offsets are 1 .. period - duration steps, so every push of a
period lies inside it and none falls on a period's first step: step 0 of an episode would need its
force written at the reset, before the reset state's kinematics and the evaluation's per-env impulse
(`eval.human.set_push_impulses`) exist. The reset also clears the pelvis force, so a push written on
the terminal step of the previous episode does not leak into the new one.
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
        if self.duration >= self.period:
            raise ValueError(f"push duration {self.duration} steps must be shorter than its period {self.period} steps")
        self.force = float(p["impulse"]) / (self.duration * dt)
        self.height = float(p.get("height_m", 0.90))
        mj = env.sim.mj_model
        self.body = int(mj.body(f"{p.get('entity_name', 'robot')}/{p.get('body', 'pelvis')}").id)
        n = env.num_envs
        self.start = torch.ones(n, dtype=torch.long, device=env.device)
        self.direction = torch.zeros(n, 3, device=env.device)
        self._draw(torch.ones(n, dtype=torch.bool, device=env.device))

    def _draw(self, new: torch.Tensor) -> None:
        """A fresh offset (1 .. period - duration steps) and direction for the envs where `new` (N,) holds."""
        n = new.shape[0]
        dev = new.device
        start = 1 + (torch.rand(n, device=dev) * (self.period - self.duration)).long()
        angle = torch.rand(n, device=dev) * (2 * math.pi)
        direction = torch.stack([torch.cos(angle), torch.sin(angle), torch.zeros_like(angle)], dim=-1)
        self.start = torch.where(new, start, self.start)
        self.direction = torch.where(new[:, None], direction, self.direction)

    def reset(self, env_ids: torch.Tensor | slice | None = None) -> None:
        """The first period of the envs' new episodes: draw its push, clear any force left on the pelvis."""
        mask = torch.zeros(self.env.num_envs, dtype=torch.bool, device=self.env.device)
        mask[slice(None) if env_ids is None else env_ids] = True
        self._draw(mask)
        d = self.env.sim.data
        d.xfrc_applied[:, self.body] = torch.where(mask[:, None], 0.0, d.xfrc_applied[:, self.body])

    def __call__(self, env: "ManagerBasedRlEnv", env_ids, **_params) -> None:
        k = env.episode_length_buf % self.period  # the step the force written now acts on (see the module doc)
        self._draw(k == 0)
        active = (k >= self.start) & (k < self.start + self.duration)
        d = env.sim.data
        pelvis = d.xpos[:, self.body]
        point = torch.cat([pelvis[:, 0:2], torch.full_like(pelvis[:, 0:1], self.height)], dim=-1)
        wrench = push_wrench(self.direction, self.force, point, d.xipos[:, self.body])
        d.xfrc_applied[:, self.body] = wrench * active[:, None].to(wrench.dtype)
