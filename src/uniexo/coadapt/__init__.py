"""Stage 2: human-exoskeleton co-adaptation as multi-agent PPO with a shared critic (paper Sec. "Stage 2").

"Both policies are actors that share one critic and one PPO update." The design, on rsl_rl's parts:

- Two actors. The human pi_h is the fine-tuned unified policy (`policies.unified.UnifiedModel`, its
  latent carried per env) over proprio / reference / scan -> 80 excitations. The exoskeleton pi_e is the
  Stage-1 predictor network (`policies.exo_controller.ExoController`, one MLP run once per leg with
  shared weights) over the "exo" group (each leg's 300 ms hip window) -> M̂ (l, r), with a Gaussian head
  whose one std is shared by both legs (so the policy stays symmetric). pi_e starts as the predictor
  exactly: same weights, same fixed input normalisation (the device carries those constants), mean = M̂.
- One joint policy. Given the state the two act independently, pi(a | s) = pi_h(a_h | o_h) pi_e(a_e | o_e),
  so the joint log-probability is the sum of the two actors' (and so are the entropy and the KL).
  `actor.CoadaptActor` packs both behind the one rsl_rl model interface PPO calls (sampling, replay with
  masks and the human's saved latent, log-probabilities, distribution parameters, KL, normaliser update
  (none: both actors keep their pre-trained input statistics, so the update replays the rollout exactly), hidden
  state). With it rsl_rl's `PPO` runs unchanged: its `RolloutStorage` holds the 82-value joint
  action and replays the human's trajectories from their saved latents, its clipped surrogate acts on the
  joint ratio pi/pi_old = (pi_h/pi_h,old)(pi_e/pi_e,old), its adaptive learning rate follows the joint KL,
  and one optimiser steps both actors and the critic. No fork of PPO; the loop, checkpoints, resume,
  progress lines and MLflow metrics are `rl.trainer.PpoTrainer`'s, as for the other training stages.
- One shared critic: rsl_rl's `MLPModel` (the expert's LayerNorm-SiLU stack, `policies.expert.ExpertModel`)
  with rsl_rl's empirical observation normaliser, over the union of the actors' observations plus the
  privileged "exo_state" (filter state and delivered torque, which decide the next torque), fresh, warmed
  up with both actors frozen for `critic_warmup_iterations`.
- One reward: the env's sum of the human reward (Eq. 4) and the exo reward (Eq. 9), so both actors
  share one advantage (a cooperative team reward).
"""
