"""The imitation task with the hip exoskeleton switched on (paper Sec. "Stage 2: human-exoskeleton co-adaptation").

The human-only task (`envs.imitation_env_cfg`) is untouched; `env_cfg.make_exo_env_cfg` adds to it:

- `actions.ExoTorqueAction` ("exo"): the exo policy's M̂ per hip -> tau_exo = tau_max clip(M̂, -1, 1)
  -> a causal 6 Hz Butterworth (per-env filter state, zero at episode start) -> tau_cmd on the two
  hip motors; it also keeps the hip-kinematics history the window observation reads;
- observation groups "exo" (per leg, the predictor's 300 ms window: 2 x 122) and "exo_state"
  (the filter's state and the delivered torque; privileged, for the shared critic);
- the four terms of Eq. 9 (`rewards`), summed with the human reward of Eq. 4;
- `pose.ExoPoseSolver`: on every reset, the exo's passive joints are solved (batched, closed form)
  from the reference pose just written, positions and velocities, so the cuffs start unstrained.

Import submodules directly (as for `uniexo.envs`).
"""
