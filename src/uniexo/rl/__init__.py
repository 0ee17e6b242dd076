"""The rsl_rl adapter (as mjlab's `rl/`): PPO configuration from params, the training loop with
checkpoints and resume, env-state snapshots, distributed set-up. Knows no task: the env comes in
as an rsl_rl `VecEnv` whose observations are named groups."""
