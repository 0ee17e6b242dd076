"""The imitation task as an mjlab `ManagerBasedRlEnvCfg` (paper Sec. II-A and II-C).

`ImitationTaskConfig` holds every number the task takes (paper values as defaults);
`make_imitation_env_cfg` composes the mjlab config from the terms in this package and
`make_imitation_env` builds the environment. Observation sizes are fixed by `layout.py`.

Physics 300 Hz, policy 100 Hz (decimation 3). The observations are three mjlab groups, one per
layout group: `proprio` (471), `reference` (886) and `scan` (117). Policies pick theirs through
rsl_rl's `obs_groups` (`rsl_rl_obs_groups`): an expert's actor and critic read all three, the
unified policy's encoder `reference` and its decoder `proprio` + `scan`, so no policy needs the
layout table. Each term is computed once per step whichever sets read it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from uniexo.envs.layout import GROUPS, LAYOUT, check_layout
from uniexo.envs.reward_terms import check_names, mjlab_terms
from uniexo.envs.rewards import TERMS, paper_weights
from uniexo.errors import InputError
from uniexo.model.assembly import ModelConfig, build_model_spec, mjlab_mujoco_kwargs, without_options
from uniexo.motion.schema import FPS

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv, ManagerBasedRlEnvCfg

    from uniexo.envs.imitation_env import ImitationEnv
    from uniexo.motion.schema import MotionClip

ROBOT = "robot"


@dataclass
class ImitationTaskConfig:
    """The fields it shares with the `env` params section (`sections.env.EnvConfig`) default to that section's
    defaults (tests/training/test_task.py), so a task built in code runs what the stages run."""

    num_envs: int = 8192
    device: str = "cuda:0"
    motion_files: tuple[str, ...] = ()
    skills: tuple[str, ...] | None = None  # keep clips whose labels are all in this set
    # (weight, alpha) of each term of `rewards.TERMS` (Eq. 1-5), by name
    rewards: dict[str, tuple[float, float]] = field(default_factory=paper_weights)
    root_velocity_reward: bool = False  # on when fine-tuning the unified policy (Sec. III-D)
    termination_threshold_m: float = 0.3
    episode_length_s: float | None = None  # None: the longest of the clips given (clip ends also time out)
    push_impulse_ns: float = 0.0  # 0 = no pushes; evaluation uses 0-60 N s
    push_period_s: float = 2.0
    push_duration_s: float = 0.25
    push_height_m: float = 0.90
    # Timestep, solver, exo. Euler, not implicitfast: MuJoCo Warp's implicitfast leaves out the muscle
    # force-velocity derivative that the C engine's includes (one 300 Hz step from the same state puts
    # the ankles 10 rad/s apart), while with Euler the two engines agree to 1e-4 (tests/envs).
    model: ModelConfig = field(default_factory=lambda: ModelConfig(exo_enabled=False, integrator="euler"))
    decimation: int = 3  # 300 Hz physics / 100 Hz policy
    njmax: int = 192  # constraint rows per world (MyoLeg needs about 128 standing)
    nconmax: int = 32  # contacts per world
    refresh: str = "kinematic"  # post-step refresh: "kinematic" (physics.py) or "full" (mjlab's forward)
    cpu_engine: str = "mujoco"  # physics substeps on the CPU device: "mujoco" (C, threaded: cpu_engine.py) or "warp"
    cpu_threads: int | None = None  # the C engine's threads (None: the machine's cores)
    defer_refresh: bool = True  # launch the refresh right before the observations (physics.py)
    sync_free_resets: bool = True  # reset bookkeeping without device syncs (imitation_env.py)
    seed: int = 0

    def check(self, where: str = "imitation task config") -> "ImitationTaskConfig":
        if self.num_envs < 1:
            raise InputError(where, f"num_envs must be >= 1, got {self.num_envs}", field="num_envs")
        if self.decimation < 1:
            raise InputError(where, f"decimation must be >= 1, got {self.decimation}", field="decimation")
        if abs(policy_dt(self) * FPS - 1.0) > 1e-6:
            raise InputError(
                where,
                f"policy step {policy_dt(self):.5f} s (timestep x decimation) must equal the "
                f"reference frame period 1/{FPS:g} s: the motion command advances one frame per step",
                field="decimation",
            )
        if self.cpu_engine not in ("mujoco", "warp"):
            raise InputError(where, f"expected 'mujoco' or 'warp', got {self.cpu_engine!r}", field="cpu_engine")
        if self.cpu_threads is not None and self.cpu_threads < 1:
            raise InputError(where, f"cpu_threads must be >= 1, got {self.cpu_threads}", field="cpu_threads")
        if self.refresh not in ("kinematic", "full"):
            raise InputError(where, f"refresh must be 'kinematic' or 'full', got {self.refresh!r}", field="refresh")
        if self.termination_threshold_m <= 0:
            raise InputError(where, "termination_threshold_m must be > 0", field="termination_threshold_m")
        if self.push_impulse_ns < 0:
            raise InputError(where, "push_impulse_ns must be >= 0", field="push_impulse_ns")
        if self.episode_length_s is not None and not self.episode_length_s > 0:
            raise InputError(
                where, "episode_length_s must be > 0 (or None: the longest clip)", field="episode_length_s"
            )
        check_names(TERMS, self.rewards, where)
        return self


def episode_length(task: ImitationTaskConfig, clips: "Sequence[MotionClip] | None") -> float:
    """The episode time limit: the task's, or (None) the longest of `clips`, as the `env` params' null."""
    if task.episode_length_s is not None:
        return task.episode_length_s
    if not clips:
        raise InputError(
            "imitation task config",
            "None takes the longest clip: pass the clips or set a length",
            field="episode_length_s",
        )
    return max(c.num_frames for c in clips) / FPS


def policy_dt(task: ImitationTaskConfig) -> float:
    return task.model.timestep * task.decimation


def make_imitation_env_cfg(
    task: ImitationTaskConfig, clips: "Sequence[MotionClip] | None" = None
) -> "ManagerBasedRlEnvCfg":
    """The mjlab config of the imitation task; `clips` (already loaded) overrides `motion_files`."""
    from mjlab.entity import EntityCfg  # lazy: mjlab is slow; stages import this config
    from mjlab.envs import ManagerBasedRlEnvCfg  # lazy: mjlab is slow; stages import this config
    from mjlab.managers.event_manager import EventTermCfg  # lazy: mjlab is slow; stages import this config
    from mjlab.managers.observation_manager import ObservationGroupCfg, ObservationTermCfg  # lazy: as above
    from mjlab.managers.termination_manager import TerminationTermCfg  # lazy: as above
    from mjlab.scene import SceneCfg  # lazy: mjlab is slow; stages import this config
    from mjlab.sim import MujocoCfg, SimulationCfg  # lazy: mjlab is slow; stages import this config

    from uniexo.envs import events  # lazy: loads torch/mjlab
    from uniexo.envs import observations as obs  # lazy: loads torch/mjlab
    from uniexo.envs import terminations as term  # lazy: loads torch/mjlab
    from uniexo.envs.actions import MuscleExcitationActionCfg  # lazy: loads torch/mjlab
    from uniexo.envs.motion_command import MotionCommandCfg  # lazy: loads torch/mjlab

    task.check()
    check_layout()
    if clips is None and not task.motion_files:
        raise InputError("imitation task config", "no motion files given", field="motion_files")
    spec = without_options(build_model_spec(task.model))  # the options travel in MujocoCfg below

    funcs = {
        "foot_contacts": obs.foot_contacts,
        "root_height_tilt": obs.root_height_tilt,
        "body_state": obs.body_state,
        "tendon_state": obs.tendon_state,
        "actuator_forces": obs.actuator_forces,
        "tracking_error": obs.tracking_error,
        "reference_pose": obs.reference_pose,
        "future_frames": obs.future_frames,
        "phase": obs.phase,
        "previous_action": obs.previous_action,
        "height_scan": obs.height_scan_flat,
    }
    groups = {
        group: ObservationGroupCfg(
            terms={t.name: ObservationTermCfg(func=funcs[t.name]) for t in LAYOUT if t.group == group},
            concatenate_terms=True,
            enable_corruption=False,
        )
        for group in GROUPS
    }

    rewards = mjlab_terms(
        TERMS,
        {name: (w, {"alpha": a}) for name, (w, a) in task.rewards.items()},
        flags=vars(task),  # a term's `switch` names a field of the task
    )

    terminations = {
        "tracking_failure": TerminationTermCfg(
            func=term.tracking_failure, params={"threshold": task.termination_threshold_m}
        ),
        "time_out": TerminationTermCfg(func=term.time_out, time_out=True),
    }
    event_terms: dict = {}
    if task.push_impulse_ns > 0:
        event_terms["push"] = EventTermCfg(
            func=events.PelvisPush,
            mode="step",
            params={
                "impulse": task.push_impulse_ns,
                "period_s": task.push_period_s,
                "duration_s": task.push_duration_s,
                "height_m": task.push_height_m,
                "entity_name": ROBOT,
            },
        )

    return ManagerBasedRlEnvCfg(
        decimation=task.decimation,
        scene=SceneCfg(num_envs=task.num_envs, terrain=None, entities={ROBOT: EntityCfg(spec_fn=lambda: spec)}),
        observations=groups,
        actions={"muscles": MuscleExcitationActionCfg(entity_name=ROBOT)},
        commands={
            "motion": MotionCommandCfg(
                motion_files=tuple(task.motion_files),
                skills=task.skills,
                clips=list(clips) if clips is not None else None,
                entity_name=ROBOT,
            )
        },
        events=event_terms,
        rewards=rewards,
        terminations=terminations,
        seed=task.seed,
        sim=SimulationCfg(
            njmax=task.njmax,
            nconmax=task.nconmax,
            mujoco=MujocoCfg(**mjlab_mujoco_kwargs(task.model)),
        ),
        episode_length_s=episode_length(task, clips),
        scale_rewards_by_dt=False,
    )


def make_imitation_env(task: ImitationTaskConfig, clips: "Sequence[MotionClip] | None" = None) -> "ImitationEnv":
    """Build the environment (first build on a fresh GPU machine compiles kernels for minutes)."""
    from uniexo.envs.imitation_env import ImitationEnv  # lazy: loads torch/mjlab

    env = ImitationEnv(make_imitation_env_cfg(task, clips), device=task.device, sync_free_resets=task.sync_free_resets)
    install_physics(env.sim, task)
    return env


def install_physics(sim, task: ImitationTaskConfig) -> None:
    """The task's engine behind mjlab's `Simulation`: C MuJoCo substeps on the CPU (`cpu_engine.py`, unless
    `cpu_engine` is "warp"), then the post-step refresh (`physics.py`), which wraps the engine's step."""
    from uniexo.envs.cpu_engine import install_cpu_engine  # lazy: loads warp and mujoco
    from uniexo.envs.physics import install_refresh  # lazy: loads warp and mujoco_warp

    install_cpu_engine(sim, task.cpu_engine, task.cpu_threads)
    install_refresh(sim, task.refresh, defer=task.defer_refresh)


def rsl_rl_obs_groups(actor: tuple[str, ...] = GROUPS, critic: tuple[str, ...] = GROUPS) -> dict[str, tuple[str, ...]]:
    """`obs_groups` for rsl_rl: which env groups each model reads, concatenated in this order.

    The default (all three, in layout order) gives the 1474-value proprio | reference | scan vector
    whose slices `layout.term_slices` names.
    """
    unknown = sorted((set(actor) | set(critic)) - set(GROUPS))
    if unknown:
        raise InputError("obs_groups", f"unknown observation groups {unknown}; the env has {list(GROUPS)}")
    return {"actor": tuple(actor), "critic": tuple(critic)}


def motion_command(env: "ManagerBasedRlEnv"):
    """The env's `MotionCommand` (skill_id, clip, frame, phase of every env)."""
    return env.command_manager.get_term("motion")
