"""Every place the project reaches into mjlab, MuJoCo Warp, Warp or rsl_rl below their public API.

They buy the env's throughput (deferred refresh, sync-free resets) and the trainer's metrics; each
is pinned to the versions below and covered by the test named beside it. After an upgrade, run
those tests first: `tests/envs/test_seams.py` fails with a pointer here when an installed version
differs from its pin.
"""

from __future__ import annotations

# The versions these seams were written and tested against (pyproject.toml pins the same).
PINS: dict[str, str] = {
    "mjlab": "1.6.0",
    "mujoco-warp": "3.11.0",
    "warp-lang": "1.19.0",
    "mujoco": "3.11.0",
    "rsl-rl-lib": "5.4.2",
}

# (what is used, where, the test that breaks if it changes)
SEAMS: tuple[tuple[str, str, str], ...] = (
    (
        "Simulation.forward / step / sense replaced (deferred post-step refresh)",
        "envs/physics.py:install_refresh",
        "tests/envs/test_imitation_env.py::test_forward_is_deferred_until_something_reads_the_state",
    ),
    (
        "mujoco_warp._src.forward._actuator_velocity / _tendon_velocity kernels",
        "envs/physics.py:_velocities",
        "tests/envs/test_physics.py::test_kinematic_refresh_matches_full_forward",
    ),
    (
        "Simulation.wp_model / wp_data handed to MuJoCo Warp kernels",
        "envs/physics.py:kinematic_refresh",
        "tests/envs/test_imitation_env.py::test_step_observations_see_the_current_state",
    ),
    (
        "RewardManager._episode_sums, _class_term_cfgs (sync-free reset)",
        "envs/imitation_env.py:SyncFreeRewardManager",
        "tests/envs/test_imitation_env.py::test_sync_free_managers_match_mjlabs",
    ),
    (
        "TerminationManager._term_dones, _class_term_cfgs",
        "envs/imitation_env.py:SyncFreeTerminationManager",
        "tests/envs/test_imitation_env.py::test_sync_free_managers_match_mjlabs",
    ),
    (
        "ActionManager._action, _prev_action, _prev_prev_action",
        "envs/imitation_env.py:SyncFreeActionManager",
        "tests/envs/test_imitation_env.py::test_sync_free_managers_match_mjlabs",
    ),
    (
        "ManagerBasedRlEnv.load_managers overridden",
        "envs/imitation_env.py:ImitationEnv",
        "tests/envs/test_imitation_env.py::test_sync_free_managers_match_mjlabs",
    ),
    (
        "ManagerBasedRlEnv._reset_idx extended (the exo pose after the motion command's reference reset)",
        "envs/exo/env_cfg.py:ExoImitationEnv",
        "tests/envs/test_exo_env.py::test_every_reset_solves_the_exo_pose",
    ),
    (
        "CommandTerm.command_counter reset without the base class",
        "envs/motion_command.py:MotionCommand.reset",
        "tests/envs/test_imitation_env.py::test_motion_command_reset_zeroes_its_counter_and_resamples",
    ),
    (
        "ManagerBasedRlEnv._sim_step_counter as a cache key",
        "envs/state.py:TrackingState._get",
        "tests/envs/test_imitation_env.py::test_step_observations_see_the_current_state",
    ),
    (
        "managers' and terms' tensor attributes walked by name",
        "envs/snapshot.py:env_tensors",
        "tests/eval/test_rollout.py::test_env_snapshot_round_trip_replays_the_same_steps",
    ),
    (
        "RewardManager._step_reward (per-term step rewards)",
        "rl/vecenv.py:TrainingVecEnv.step",
        "tests/envs/test_seams.py::test_training_vec_env_reports_every_reward_term",
    ),
    (
        "rsl_rl PPO.construct_algorithm / act / process_env_step / update driven by our loop",
        "rl/trainer.py:PpoTrainer",
        "tests/rl/test_trainer.py::test_resume_continues_bit_for_bit",
    ),
)
