"""The exoskeleton's action term: M̂ per hip -> tau_exo -> causal 6 Hz low-pass -> the two hip motors (Eq. 8).

    tau_exo = tau_max * clip(M̂, -1, 1)   --(Butterworth low-pass, causal, per env)-->   tau_cmd

The filter runs once per policy step (100 Hz, the controller's rate) in transposed direct form II,
section by section, exactly as `scipy.signal.sosfilt` (`sos_step`; tested against it), on the
second-order sections of `policies.exo_controller.butter_lowpass_sos`, the same coefficients the
export writes for the device. Its state is per env and leg and is zeroed at episode start, so an
episode starts from a motor at rest, as `commanded_torque` assumes. tau_cmd is held over the
physics substeps of the step (written to `ctrl` once); the motor's ctrlrange clamps it to
±tau_max, so the torque the joint receives (`delivered`) is clamp(tau_cmd, -tau_max, tau_max).

The term also owns the rest of the exo's per-env state, so one reset clears it and an env snapshot
(`envs.snapshot`, which walks the action terms) carries it: the previous step's torques (the
smoothness term of Eq. 9) and a ring of the last `window_samples` hip samples (angle, velocity per
leg) from which `windows()` builds the predictor's 300 ms window per leg.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from mjlab.managers.action_manager import ActionTerm, ActionTermCfg

from uniexo.envs.buffers import fill_rows
from uniexo.envs.exo.signals import HipKinematics
from uniexo.model.exoskeleton import EXO_ACTUATORS

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv

ACTION_NAME = "exo"
NUM_LEGS = 2  # ("l", "r"), as everywhere for the exo


def clip_torque(moment: torch.Tensor, tau_max: float) -> torch.Tensor:
    """tau_exo = tau_max * clip(M̂, -1, 1) (the first half of Eq. 8)."""
    return tau_max * moment.clamp(-1.0, 1.0)


def sos_step(sos: torch.Tensor, x: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """One sample through second-order sections `sos` (S, 6) as scipy's sosfilt: x (...), state z (..., S, 2).

    Returns (y, new state). Per section (a0 = 1): y = b0 x + z0; z0' = b1 x - a1 y + z1; z1' = b2 x - a2 y.
    """
    y = x
    states = []
    for s in range(sos.shape[0]):
        b0, b1, b2, _, a1, a2 = sos[s].unbind()
        z0, z1 = z[..., s, 0], z[..., s, 1]
        out = b0 * y + z0
        states.append(torch.stack([b1 * y - a1 * out + z1, b2 * y - a2 * out], dim=-1))
        y = out
    return y, torch.stack(states, dim=-2)


def hip_windows(angle: torch.Tensor, vel: torch.Tensor) -> torch.Tensor:
    """Hip angle and velocity histories (..., W, 2), oldest first, legs (l, r) -> windows (..., 2, 4 W + 2).

    Row j is leg j's window, `policies.exo_controller`'s layout (`build_windows` in torch):
    [angle_this, vel_this, angle_other, vel_other, mean|vel_this|, mean|vel_other|].
    """
    a, v = angle.transpose(-1, -2), vel.transpose(-1, -2)  # (..., 2, W)
    mav = v.abs().mean(-1, keepdim=True)  # (..., 2, 1)
    # the other leg by flipping the leg axis (an index list would be a host-to-device copy every step)
    return torch.cat([a, v, a.flip(-2), v.flip(-2), mav, mav.flip(-2)], dim=-1)


@dataclass(kw_only=True)
class ExoTorqueActionCfg(ActionTermCfg):
    entity_name: str = "robot"
    tau_max: float = 15.0  # N m
    sos: tuple[tuple[float, ...], ...] = ()  # the command filter's second-order sections (butter_lowpass_sos)
    window_samples: int = 30  # 300 ms at 100 Hz

    def build(self, env: "ManagerBasedRlEnv") -> "ExoTorqueAction":
        return ExoTorqueAction(self, env)


class ExoTorqueAction(ActionTerm):
    cfg: ExoTorqueActionCfg

    def __init__(self, cfg: ExoTorqueActionCfg, env: "ManagerBasedRlEnv"):
        super().__init__(cfg, env)
        if not cfg.sos or any(len(row) != 6 for row in cfg.sos):
            raise ValueError(f"ExoTorqueActionCfg.sos must be second-order sections (S, 6), got {cfg.sos!r}")
        if cfg.window_samples < 2:
            raise ValueError(f"window_samples must be >= 2, got {cfg.window_samples}")
        mj = env.sim.mj_model
        prefix = f"{cfg.entity_name}/"
        self._ctrl_cols = torch.tensor([mj.actuator(prefix + a).id for a in EXO_ACTUATORS], device=self.device)
        self.hip = HipKinematics(env, cfg.entity_name)
        n, dev = self.num_envs, self.device
        self.sos = torch.tensor(cfg.sos, dtype=torch.float32, device=dev)
        z = lambda *shape: torch.zeros(n, *shape, device=dev)  # noqa: E731
        self._raw = z(NUM_LEGS)  # M̂ as the policy sent it
        self.command = z(NUM_LEGS)  # tau_exo (N m), before the filter
        self.filtered = z(NUM_LEGS)  # tau_cmd (N m), the filter's output written to ctrl
        self.delivered = z(NUM_LEGS)  # clamp(tau_cmd, +-tau_max): what the motor puts on the joint
        self.prev_command = z(NUM_LEGS)  # the previous step's tau_exo / delivered torque (0 at episode start)
        self.prev_delivered = z(NUM_LEGS)
        self.filter_state = z(NUM_LEGS, self.sos.shape[0], 2)
        # what the reward terms saw this step (before the step's resets), for the training metrics; never reset
        self.step_work = z()
        self.step_omega, self.step_torque, self.step_tau_muscle = z(NUM_LEGS), z(NUM_LEGS), z(NUM_LEGS)
        self.history = z(cfg.window_samples, 2 * NUM_LEGS)  # ring of (angle l, angle r, vel l, vel r)
        w = cfg.window_samples
        self._lags = torch.arange(w - 1, -1, -1, device=dev)  # oldest ... newest

    @property
    def action_dim(self) -> int:
        return NUM_LEGS

    @property
    def raw_action(self) -> torch.Tensor:
        return self._raw

    @property
    def processed_action(self) -> torch.Tensor:
        return self.filtered

    def process_actions(self, actions: torch.Tensor) -> None:
        tau_max = self.cfg.tau_max
        self.prev_command.copy_(self.command)
        self.prev_delivered.copy_(self.delivered)
        self._raw.copy_(actions)
        self.command.copy_(clip_torque(actions, tau_max))
        y, z = sos_step(self.sos, self.command, self.filter_state)
        self.filtered.copy_(y)
        self.filter_state.copy_(z)
        torch.clamp(y, -tau_max, tau_max, out=self.delivered)
        self._env.sim.data.ctrl[:, self._ctrl_cols] = self.filtered

    def apply_actions(self) -> None:
        pass  # ctrl was written in process_actions; the torque holds over the substeps

    def reset(self, env_ids: torch.Tensor | slice | None = None) -> None:
        for buf in (
            self._raw,
            self.command,
            self.filtered,
            self.delivered,
            self.prev_command,
            self.prev_delivered,
            self.filter_state,
        ):
            fill_rows(buf, env_ids, 0.0)
        # the history needs no reset: `windows` never reads samples older than the episode

    # -- the exo's sensing: the hip-kinematics window -------------------------------------------------------

    def windows(self) -> torch.Tensor:
        """(N, 2 * (4 W + 2)): each leg's window ending at the current sample, this leg first.

        Writes the current hip sample into ring slot `common_step_counter % W`, so calling it again
        within a step changes nothing. Samples from before the episode start are replaced by the
        episode's first sample (edge padding): at a reset the window is W copies of the reset pose.
        """
        w = self.cfg.window_samples
        slot = self._env.common_step_counter % w
        angle, vel = self.hip.angle_velocity()
        self.history[:, slot] = torch.cat([angle, vel], dim=-1)
        age = self._env.episode_length_buf.clamp(max=w - 1)
        idx = (slot - torch.minimum(self._lags[None, :], age[:, None])) % w  # (N, W)
        h = self.history.gather(1, idx[..., None].expand(-1, -1, 2 * NUM_LEGS))
        return hip_windows(h[..., :NUM_LEGS], h[..., NUM_LEGS:]).flatten(1)

    def state(self) -> torch.Tensor:
        """The privileged exo state, scaled by tau_max: delivered torque (2), filter state (2 x S x 2), the previous
        step's delivered torque (2). With it the shared critic sees what the filter will add next step."""
        s = 1.0 / self.cfg.tau_max
        return torch.cat([self.delivered * s, self.filter_state.flatten(1) * s, self.prev_delivered * s], dim=-1)


def exo_action(env: "ManagerBasedRlEnv") -> ExoTorqueAction:
    return env.action_manager.get_term(ACTION_NAME)
