"""The co-adaptation task: the imitation task of Eq. 4 with the hip exoskeleton on (paper Sec. "Stage 2").

`make_exo_env_cfg` takes the human-only mjlab config (`make_imitation_env_cfg`, on the model with the
exo compiled in) and adds the exo's action term, its two observation groups and the four reward
terms of Eq. 9; `make_exo_env` builds `ExoImitationEnv`, which solves the exo's passive joints after
every reset (`pose.ExoPoseSolver`). The action vector is the human's 80 excitations followed by the
exo's 2 normalised moments M̂ (l, r): mjlab concatenates action terms in this order.

Observation groups added to proprio / reference / scan:
- "exo" (2 x 122): each leg's 300 ms window of hip angle and velocity, the Stage-1 predictor's input
  (`policies.exo_controller` layout), what the exo actor reads;
- "exo_state" (2 + 4 S + 2, S filter sections): delivered torque, filter state and the previous
  step's delivered torque over tau_max; privileged, for the shared critic only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import torch
from mjlab.managers.observation_manager import ObservationGroupCfg, ObservationTermCfg

from uniexo.envs.exo import observations as obs
from uniexo.envs.exo import rewards as rw
from uniexo.envs.exo.actions import ACTION_NAME, ExoTorqueActionCfg
from uniexo.envs.exo.config import ExoTaskConfig
from uniexo.envs.exo.pose import ExoPoseSolver
from uniexo.envs.imitation_env import ImitationEnv
from uniexo.envs.imitation_env_cfg import ROBOT, ImitationTaskConfig, install_physics, make_imitation_env_cfg, policy_dt
from uniexo.envs.reward_terms import mjlab_terms
from uniexo.errors import InputError
from uniexo.model.assembly import build_model
from uniexo.model.myoleg import muscle_names
from uniexo.policies.exo_controller import butter_lowpass_sos

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnvCfg

    from uniexo.motion.schema import MotionClip
    from uniexo.policies.exo_controller import ExoControllerConfig

EXO_GROUP = "exo"
EXO_STATE_GROUP = "exo_state"


def exo_task(task: ImitationTaskConfig, tau_max: float) -> ImitationTaskConfig:
    """The imitation task on the model with the exo compiled in, its motors limited to the controller's tau_max."""
    return replace(task, model=replace(task.model, exo_enabled=True, tau_max=tau_max))


def hip_muscle_columns(model, muscles: Sequence[str]) -> tuple[int, ...]:
    """Places of `muscles` among the model's muscle actuators (actuator order, as the activations)."""
    names = muscle_names(model)
    return tuple(names.index(m) for m in muscles)


def make_exo_env_cfg(
    task: ImitationTaskConfig,
    exo: ExoTaskConfig,
    controller: "ExoControllerConfig",
    clips: "Sequence[MotionClip] | None" = None,
) -> "ManagerBasedRlEnvCfg":
    """The mjlab config of the exo-on task. `controller` (the predictor's config) fixes the window and the filter."""
    task = exo_task(task, controller.tau_max)
    if abs(controller.rate_hz * policy_dt(task) - 1.0) > 1e-6:
        raise InputError(
            "exo controller config",
            f"rate {controller.rate_hz} Hz; the policy acts at {1 / policy_dt(task):g} Hz",
            field="rate_hz",
        )
    model = build_model(task.model)
    exo.check_muscles(muscle_names(model))
    cfg = make_imitation_env_cfg(task, clips)
    sos = tuple(tuple(float(v) for v in row) for row in butter_lowpass_sos(controller))
    cfg.actions[ACTION_NAME] = ExoTorqueActionCfg(
        entity_name=ROBOT, tau_max=controller.tau_max, sos=sos, window_samples=controller.window_samples
    )

    def group(terms):
        return ObservationGroupCfg(
            terms={k: ObservationTermCfg(func=f) for k, f in terms.items()},
            concatenate_terms=True,
            enable_corruption=False,
        )

    cfg.observations[EXO_GROUP] = group({"hip_windows": obs.hip_windows_obs})
    cfg.observations[EXO_STATE_GROUP] = group({"exo_state": obs.exo_state_obs})
    values = {name: (v["weight"], {k: x for k, x in v.items() if k != "weight"}) for name, v in exo.rewards.items()}
    context = {
        "omega_scale": exo.omega_scale,
        "hip_columns": hip_muscle_columns(model, exo.hip_muscles),
        "smoothness_torque": exo.smoothness_torque,
    }
    cfg.rewards.update(mjlab_terms(rw.TERMS, values, context))
    assert tuple(k for k in cfg.rewards if k.startswith("exo_")) == tuple(rw.TERMS)
    return cfg


class ExoImitationEnv(ImitationEnv):
    """`ImitationEnv` that puts the exo's passive joints on the human pose after every reset."""

    def __init__(self, cfg: "ManagerBasedRlEnvCfg", device: str, model, sync_free_resets: bool = True, **kwargs):
        """`model`: the compiled exo model (no entity prefix) the pose solver takes its constants from."""
        super().__init__(cfg, device, sync_free_resets=sync_free_resets, **kwargs)

        self.exo_pose = ExoPoseSolver(model, self.sim.mj_model, f"{ROBOT}/", self.device)

    def _reset_idx(self, env_ids: torch.Tensor | None = None) -> None:
        super()._reset_idx(env_ids)  # ... the motion command writes the reference pose last
        ids = torch.arange(self.num_envs, device=self.device) if env_ids is None else env_ids
        self.exo_pose.apply(self.sim.data, ids)


def make_exo_env(
    task: ImitationTaskConfig,
    exo: ExoTaskConfig,
    controller: "ExoControllerConfig",
    clips: "Sequence[MotionClip] | None" = None,
) -> ExoImitationEnv:
    """Build the exo-on env (the first build on a fresh GPU machine compiles kernels for minutes)."""
    full = exo_task(task, controller.tau_max)
    env = ExoImitationEnv(
        make_exo_env_cfg(task, exo, controller, clips),
        device=task.device,
        model=build_model(full.model),
        sync_free_resets=task.sync_free_resets,
    )
    install_physics(env.sim, task)
    return env
