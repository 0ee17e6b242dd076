"""Stage 1 of the exoskeleton controller: the kinematic hip-moment predictor (paper Sec. II-E).

`rollouts` (the recorded dataset's schema), `targets` (6 Hz zero-phase targets, per-skill peaks),
`augment` (the input randomizations, one function each), `dataset` (per-leg windows), `train` (the fit
and its metrics). Algorithms only: no env, no MLflow; the stages in `uniexo.pipeline` drive them.
"""
