# uniexo pipeline parameters: one section per DVC stage.
# A value written {smoke: A, fast: F, paper: B} takes the active profile's value (a value without `fast` takes the
# paper's: it does not change learning speed); switch every stage with
#   dvc exp run -S profile=paper
# Paper values cite the paper (../shared/paper) where they come from it.
# Profiles: smoke = CPU, 2 cores, minutes (CI); paper = the paper's sizes (one GPU, ~150 GPU-hours);
# fast = one GPU and ~2 hours for the chain. The fast values are PROVISIONAL: they are the candidate
# `mlp512_s24_e5` of benchmarks/fast_profile_search.py (512-256-128 MLPs, 24 steps per env, 5 epochs, 8192 envs)
# with iteration counts estimated for ~15 GPU-minutes an expert; that search has not run on a GPU (no device
# machine could be started in the sessions of 2026-12-14 to 2026-12-18), so no value here is measured. On the CPU,
# four CPU-sized candidates did not learn in 9 minutes each (benchmarks/results/fast_profile_search_cpu.json),
# which says nothing of these GPU sizes.
profile: smoke
seed: 0

data:
  source: synthetic          # or a folder of real clips (BVH / SMPL .npz / MyoSkeleton .npz) with a MANIFEST.tsv
  manifest: MANIFEST.tsv
  on_bad_clip: error         # error | skip (skipped clips are listed in artifacts/data/skipped.csv)
  test_fraction: 0.0909      # 1/11, so train:validation:test = 9:1:1 per skill: Table I's ~9:1 train:test (827:93) holds with the validation split on top
  validation_fraction: 0.1   # open: carved from each skill's training clips (a skill of one training clip has none); the stages' checks and the fine-tuning round selection use it, the test clips only `evaluate`
  synthetic:                 # uniexo.motion.synthetic.SyntheticConfig; paper lengths follow Table I's minutes per skill
    # Paper counts: sized so the split leaves Table I's training clips (428/144/108/147 = 827) after the test and
    # validation splits are taken, with 48/16/12/16 = 92 test clips (Table I: 48/19/10/16 = 93; one global test
    # fraction cannot hit every skill) and 48/16/12/16 validation clips on top (tests/pipeline/test_splits.py).
    # Smoke and fast counts stay small (CPU minutes / GPU hours), not Table I's.
    clips_per_skill:
      walk: {smoke: 6, fast: 60, paper: 524}
      turn: {smoke: 4, fast: 20, paper: 176}
      backward: {smoke: 3, fast: 15, paper: 132}
      run: {smoke: 3, fast: 20, paper: 179}
      stand: {smoke: 2, fast: 4, paper: 20}   # not a Table I skill (no expert trains on it), so not sized to it
    clip_seconds: [4.0, 6.0]
    turn_clip_seconds: [5.5, 8.0]
    clip_seconds_by_skill:     # per-skill lengths matching Table I's minutes per skill
      walk: [3.9, 6.3]
      backward: [4.1, 6.5]
      run: [3.4, 5.4]
      turn: [5.5, 8.0]
      stand: [4.0, 6.0]
    walk_speed: [0.8, 1.8]
    backward_speed: [0.5, 1.0]
    run_speed: [2.2, 3.5]      # normative running (Cavanagh & Kram 1989; Novacheck 1998), not tuned to the paper's results
    turn_angle_deg: [45.0, 180.0]
    turn_radius: [0.8, 3.0]
    stand_clip_seconds: [3.0, 5.0]   # used only for a skill clip_seconds_by_skill leaves out
    fps: 100.0                 # the generator's frame rate (the retarget stage resamples to the policy's 100 Hz)
    turn_speed: [0.7, 1.4]     # open: walking pace slowed for the turn
    turn_left_fraction: 0.5    # open: left and right turns equally often
    duty_factor: {walk: 0.60, turn: 0.60, backward: 0.63, run: 0.40}   # stance fraction: Perry & Burnfield 2010, Winter 1989, Novacheck 1998
    duty_jitter: 0.01          # +- uniform per clip
    cadence_jitter: 0.04       # +- relative, per clip, about the speed law
    height: [1.55, 1.90]       # m, adult range
    leg_scale: [0.96, 1.04]    # leg length relative to height-proportional
    step_width: [0.09, 0.15]   # m between ankle joints, walking (running uses 0.6x)
    stance_width: [0.16, 0.26] # m between ankle joints, standing
    toe_out_deg: [3.0, 10.0]
    path_drift_deg_per_m: 1.0  # max |curvature| of the "straight" clips
    start_radius: 3.0          # m: start positions uniform in a disc
    stand_sway: 0.006          # m rms antero-posterior pelvis sway while standing

retarget:
  workers: 2
  on_bad_clip: error
  ik:                        # uniexo.motion.retarget.RetargetConfig (same at both scales)
    solver: daqp
    iterations: 3            # QP iterations per frame (warm-started from the previous frame)
    first_frame_iterations: 40
    damping: 1.0e-4
    pelvis_position_cost: 1.0
    pelvis_orientation_cost: 1.0
    foot_cost: 1.0
    knee_cost: 0.05          # weak knee-position task: resolves hip rotation without hurting the feet
    posture_cost: 1.0e-3
    sole_cost: 0.1           # keeps each sole level side to side
    coupled_limit_margin: 0.1
    joint_limit_margin: 0.0
    per_segment_scaling: true   # scale source segments to MyoLeg's lengths (9-22x lower foot residuals than uniform)
    toe_calibration: true       # CMU feet point toe-down: calibrate for a flat stance foot
    foot_heading_sigma_s: 0.05
    floor_constraint: true      # feet kept above z = 0 inside the IK
    floor_margin: 0.0005
    floor_tolerance: 0.001
    floor_extra_iterations: 6
    flat_foot_band: 0.01
    ground_percentile: 5.0
    stance_height: 0.01
    lock_planted_toes: true
    lock_talus_share: 0.5
    lowpass_hz: 8.0             # source joints low-passed (marker jitter)
    level_ground: true          # fit and remove a tilted mocap floor
    max_ground_tilt_deg: 5.0
    fps: 100.0

stitch:
  num_sequences: {smoke: 3, fast: 75, paper: 600}   # paper Table I: 600 transition sequences
  clips_min: 2
  clips_max: 4
  stand_seconds: 1.5                       # paper Sec. III-D
  blend_seconds: 0.5
  max_junction_jump_m: 0.01                # paper: pelvis continuous to within 1 cm

env:                                       # the simulation every training stage shares
  num_envs: {smoke: 2, paper: 8192}        # paper: 8192 parallel environments on one GPU
  device: {smoke: cpu, paper: "cuda:0"}    # smoke runs on Warp's CPU device
  episode_length_s: null                   # null: the longest clip or stitched sequence (~36 s; a fixed 20 s cut them)
  termination_threshold_m: 0.3             # paper: an episode ends when the mean body position error exceeds 0.3 m (training; evaluation runs its own)
  cpu_engine: mujoco                       # open: on the CPU device the substeps run in C MuJoCo, threaded (benchmarks/results/env_throughput_cpu_engines.json); warp: Warp's serial CPU kernels
  cpu_threads: null                        # open: the C engine's threads; null: the machine's cores
  rewards:                                 # paper Eq. 1-5: [weight w, alpha] of r = w exp(-alpha err^2) per term, summed (Eq. 5)
    body_position: [0.5, 200.0]            # paper Eq. 1
    body_velocity: [0.05, 5.0]             # paper Eq. 1
    joint_angle: [0.4, 20.0]               # paper Eq. 2
    joint_velocity: [0.05, 1.0]            # paper Eq. 2
    upright: [0.1, 3.0]                    # paper Eq. 3
    muscle_energy: [0.05, 0.05]            # paper Eq. 3 (activation energy)
    root_velocity: [0.2, 5.0]              # paper Eq. 4, fine-tuning and co-adaptation only

train_expert:                # uniexo.sections.train_expert.TrainExpertConfig; paper Sec. III-A (PPO from scratch, one skill's clips)
  num_steps_per_env: {smoke: 8, fast: 24, paper: 50}        # paper: 8192 envs x 50 steps per iteration
  iterations: {smoke: 3, fast: 700, paper: 10000}           # paper: 2.9-4.9e9 env steps per expert = 7k-12k iterations
  save_interval: {smoke: 2, fast: 25, paper: 100}          # checkpoint (atomic) every N iterations and at the end
  resume: false                                  # true: continue an interrupted run from its last checkpoint
  max_minutes: null                              # wall-clock budget: at it the state is saved and the stage stops (exit 3, no outputs); resume: true goes on
  init_std: 0.3                                  # open: excitations live in [0, 1]; std 1 would saturate the clamp
  precision: {smoke: fp32, paper: tf32}          # TF32 matmuls: bf16 autocast lowered the smoke curve in 3 of 3 seeds (benchmarks/results/precision_curves.json)
  fused_optimizer: {smoke: false, paper: true}   # torch's fused Adam (CUDA only)
  compile: false   # open: torch.compile of the layer stacks; off until a GPU run shows it pays back (benchmarks/train_throughput.py ours+compile)
  eval_episodes_per_clip: 1                      # deterministic policy from frame 0: one episode per held-out clip
  eval_every: null                               # open: held-out check every N iterations too (a learning curve of the coverage); null: at the end only
  train_on: null                                 # open: the clip label trained on; null: the expert's own skill (the CPU ladder's stand rung sets stand)
  actor:
    hidden_dims: {smoke: [64, 64], fast: [512, 256, 128], paper: [2048, 1536, 1024, 1024, 512, 512]}   # paper (KINESIS sizes)
    activation: silu                             # paper
    layer_norm: true                             # paper
    obs_normalization: true                      # open: empirical normalisation, saved in the checkpoint
    obs_groups: [proprio, reference, scan]       # open: experts read the (flat-ground) scan like the decoder will
  critic:
    hidden_dims: {smoke: [64, 64], fast: [512, 256, 128], paper: [2048, 1536, 1024, 1024, 512, 512]}   # paper: identical actor-critic
    activation: silu
    layer_norm: true
    obs_normalization: true
    obs_groups: [proprio, reference, scan]       # open: no privileged state; the actor's inputs determine the state
  ppo:
    num_learning_epochs: {smoke: 2, fast: 5, paper: 10}   # paper
    num_mini_batches: {smoke: 2, paper: 4}       # paper
    learning_rate: {smoke: 5.0e-4, fast: 5.0e-4, paper: 5.0e-5}   # paper: 5e-5 adapted to the target KL; smoke/fast: a fixed 5e-4 (docs/learning.md)
    schedule: {smoke: fixed, fast: fixed, paper: adaptive}         # paper; off the paper profile the adaptive rate sat at rsl_rl's 1e-5 floor (KL 0.021-0.028 per update there, 64-64 nets, CPU ladder)
    desired_kl: 0.01                             # paper
    gamma: 0.99                                  # paper
    lam: 0.95                                    # paper
    clip_param: 0.2                              # paper
    entropy_coef: 0.0                            # paper
    value_loss_coef: 1.0                         # open: rsl_rl's default
    max_grad_norm: 1.0                           # open: rsl_rl's default
    use_clipped_value_loss: true                 # open: rsl_rl's default
    normalize_advantage_per_mini_batch: false    # open: rsl_rl's default (whole-batch normalisation)

dagger:                      # uniexo.sections.dagger.DaggerStageConfig; paper Sec. III-B, Eq. 7 (stages dagger@0..3)
  rounds: 4                                      # paper: rounds 0-3
  beta: [1.0, 0.0, 0.0, 0.0]                     # paper: P(the expert acts) per round: round 0 the experts (no student yet), then the student
  sequence_length: {smoke: 10, paper: 30}        # paper: 30-step sequences, one per env and round
  envs_per_skill: {smoke: 2, fast: 4096, paper: 8192}        # paper: 4 skills x 8192 envs x 30 steps = 983,040 pairs per round
  lambda_kl: 0.001                               # paper Eq. 7
  latent_rho: 0.95                               # paper Eq. 7 prior N(0.95 z_{t-1}, (1 - 0.95^2) I)
  latent_dim: 32                                 # paper
  encoder_hidden_dims: {smoke: [32], fast: [512, 256], paper: [1024, 512]}                        # paper
  decoder_hidden_dims: {smoke: [64, 64], fast: [512, 256, 128], paper: [2048, 1536, 1024, 1024, 512, 512]}   # paper: the expert's sizes
  optimizer: adam                                # open: the usual choice for cloning large MLPs
  learning_rate: 1.0e-4                          # open: 2x the experts' PPO rate; a supervised fit
  epochs_per_round: {smoke: 2, paper: 5}         # open: a few passes; later rounds see more data
  batch_size: {smoke: 4, paper: 256}             # open: sequences per update (7,680 pairs at paper sizes)
  max_grad_norm: 1.0                             # open: rsl_rl's PPO default
  sample_latent: true                            # open: reparameterised z in training, the mean when acting
  keep_optimizer: true                           # open: Adam's moments carry over from round to round
  obs_dtype: float16                             # open: halves the set; observations are O(1) values
  shard_sequences: {smoke: 4, paper: 1024}       # sequences per shard file (~90 MB at paper sizes)
  selection_action_noise: 0.1                    # open: excitation noise std used to pick the fine-tuning round
  student_std: experts                           # open: the student's action std = the experts' learned std (mean per action), not their initial 0.3: Eq. 7 never trains it and PPO fine-tuning starts from it

finetune:                    # uniexo.sections.finetune.FinetuneConfig; paper Sec. III-C: PPO with the expert hyper-parameters
  num_steps_per_env: {smoke: 8, fast: 24, paper: 50}        # paper: the experts' 8192 x 50
  iterations: {smoke: 2, fast: 900, paper: 8000}            # paper: 8000 iterations (26.7 h)
  save_interval: {smoke: 1, fast: 25, paper: 100}
  resume: false
  max_minutes: null                              # wall-clock budget: at it the state is saved and the stage stops (exit 3, no outputs); resume: true goes on
  critic_warmup_iterations: {smoke: 1, fast: 20, paper: 50}  # open: a fresh critic first learns the student's values, actor frozen
  init_std: 0.3                                  # unused: the action std comes with the student
  precision: {smoke: fp32, paper: tf32}
  fused_optimizer: {smoke: false, paper: true}
  compile: false   # open: as train_expert
  critic:                                        # open: a fresh critic of the experts' size, same inputs
    hidden_dims: {smoke: [64, 64], fast: [512, 256, 128], paper: [2048, 1536, 1024, 1024, 512, 512]}
    activation: silu
    layer_norm: true
    obs_normalization: true
    obs_groups: [proprio, reference, scan]
  ppo:
    num_learning_epochs: {smoke: 2, fast: 5, paper: 10}   # paper: the experts' PPO
    num_mini_batches: {smoke: 1, paper: 4}   # paper: as the experts; open (smoke): a recurrent mini-batch needs >= 2 of the 2 envs
    learning_rate: 5.0e-5
    schedule: adaptive
    desired_kl: 0.01
    gamma: 0.99
    lam: 0.95
    clip_param: 0.2
    entropy_coef: 0.0
    value_loss_coef: 1.0
    max_grad_norm: 1.0
    use_clipped_value_loss: true
    normalize_advantage_per_mini_batch: false

record_rollouts:             # uniexo.sections.record_rollouts.RecordRolloutsConfig; paper Sec. II-E: the unified policy on the four skills
  num_envs: {smoke: 24, paper: 1024}             # open: envs per batch (smoke: every item at once; CPU cost is per step)
  max_seconds: {smoke: 1.5, paper: null}         # open: null rolls every clip and sequence to its end; smoke caps it
  min_swing_s: 0.1                               # open: a touchdown follows >= 100 ms off the ground (chatter is shorter)
  inverse_dynamics_rollouts: {smoke: 4, paper: 64}   # open: rollouts checked against mj_inverse (CPU, ~0.1 ms a frame)

predictor:                   # uniexo.predictor.config.PredictorConfig; paper Sec. "Stage 1" (stage train_predictor)
  domain_randomization: true                     # paper: with DR; false is the paper's "without DR" predictor (ablation)
  target_lowpass_hz: 6.0                         # paper: 6 Hz Butterworth
  target_filter_order: 2                         # open: run forwards and backwards: the usual zero-lag 4th order
  stand_normaliser: walk                         # open: standing takes walking's peak, not its own near-zero one. Stand frames (the sequences' 1.5 s standing poses) stay in the rollouts: the paper adds |omega| to tell standing apart, and the device meets standing at every transition
  randomization:             # uniexo.predictor.config.RandomizationConfig: input kinematics only, target unchanged
    time_warp: 0.3                               # paper: "about 30 %", read as the local time rate moving within +-30 % (uniform amplitude per rollout)
    time_warp_hz: [1.0, 2.0]                     # open: rate oscillation; the input stays within 95 ms of the target time
    angle_scale: 0.1                             # open: +-10 % range of motion (users, cuff placement)
    angle_offset_std: 0.035                      # open: 2 deg, IMU mounting / calibration offset
    other_leg_shift_std_s: 0.015                 # paper: 15 ms
    bump_std: 0.35                               # paper: 0.35 rad/s
    bump_width: 0.5                              # open: Hann pulse over the middle half of each stance phase
    bump_stance_s: [0.15, 1.5]                   # open: stance phases this long get a bump (quiet standing does not)
    angle_noise_std: 0.01                        # open: 0.6 deg, fused-orientation jitter of a thigh/pelvis IMU pair
    velocity_noise_std: 0.05                     # open: gyro noise left after the One Euro filter
  epochs: {smoke: 4, paper: 60}                  # open: every epoch draws fresh randomized variants
  batch_size: {smoke: 256, paper: 1024}          # open: windows per step, both legs mixed
  learning_rate: 1.0e-3                          # open: Adam's usual rate for a small MLP
  weight_decay: 0.0                              # open: the randomization is the regulariser
  eval_seed_offset: 1000                         # open: the held-out randomized inputs are drawn from seed + this
  device: {smoke: cpu, paper: "cuda:0"}          # where the MLP trains
  figure_seconds: 3.0                            # open: a few gait cycles per skill in the figure
  controller:                # uniexo.policies.exo_controller.ExoControllerConfig: pi_e, which Stage 1 builds and its checkpoint carries on
    window_s: 0.3                                # paper: 300 ms of hip kinematics
    rate_hz: 100.0                               # paper: 100 Hz control and logging
    hidden_dims: [256, 128]                      # paper: 256-128 MLP
    activation: silu                             # paper: SiLU
    tau_max: 15.0                                # paper: 15 N m in training and on the device; the one torque limit (co-adaptation's exo task, the export and the Pi take it from the Stage-1 checkpoint)
    lowpass_hz: 6.0                              # paper: 6 Hz command low-pass
    lowpass_order: 2                             # open: second-order Butterworth, causal

evaluate:                    # uniexo.sections.evaluate.EvaluateConfig; paper "Results", Tables II-III (stage evaluate)
  num_envs: {smoke: 32, fast: 4096, paper: 8192}             # open: every stage, push level and clip side by side (CPU cost is per env-step)
  episodes_per_clip: 1                           # open: deterministic policy from frame 0, so repeats are identical
  push_episodes_per_clip: {smoke: 1, fast: 2, paper: 5}   # open: pushes come at random phases and directions, so repeats differ
  push_impulses_ns: {smoke: [0.0, 60.0], paper: [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0]}   # paper: 0-60 N s in 10 N s steps
  keyframes_per_clip: 4                          # open: rendered poses of one clip per skill
  render_size: {smoke: 160, paper: 320}          # open: pixels per view (offscreen, CPU OSMesa or GPU EGL)
  animation_seconds: {smoke: 0.5, paper: 4.0}    # open: the walk clip as GIF (and MP4 where ffmpeg exists)
  lda_directions: 3                              # paper: the three LDA directions that best separate the four skills
  heldout_sequences: {smoke: 2, fast: 20, paper: 60}       # open: transition sequences stitched from the test clips for the no-fall rate (the paper's count is not given)

export:                      # uniexo.sections.export.ExportConfig; the controller as the device bundle (stage export)
  controller: coadapt                            # paper: the co-adapted (Stage 2) controller; predictor: the Stage-1 one
  parity_windows: 2000                           # open: test-clip windows onnxruntime must reproduce (max abs error 1e-5)
  register: true                                 # open: each export is a version of uniexo-exo-controller in MLflow

deploy:                      # uniexo.sections.deploy.DeployConfig; flashing the Pi (stage deploy, as `make deploy`)
  host: ""                                       # open: empty plans only (CI, no network); a host flashes it
  port: 22
  device_config: ""                              # open: a device.yaml to validate and install; empty: the Pi's own
  hil_seconds: {smoke: 4.0, paper: 60.0}         # open: walk + run kinematics through the runtime loop before flashing

coadapt:                     # uniexo.coadapt.config.CoadaptConfig; paper Sec. "Stage 2": two actors, one critic, one PPO update
  num_envs: {smoke: 2, paper: 2048}              # paper: 2048 envs for co-adaptation
  num_steps_per_env: {smoke: 8, fast: 24, paper: 50}       # open: the experts' 50 steps per iteration
  iterations: {smoke: 2, fast: 600, paper: 2000}            # open: the paper gives none; 2000 x 2048 x 50 = 2.0e8 steps
  save_interval: {smoke: 1, fast: 25, paper: 100}
  resume: false
  max_minutes: null                              # wall-clock budget: at it the state is saved and the stage stops (exit 3, no outputs); resume: true goes on
  critic_warmup_iterations: {smoke: 1, fast: 20, paper: 50}  # open: the fresh shared critic learns first, both actors frozen
  exo_init_std: 0.2                              # open: exploration std of M; the 6 Hz filter passes ~1/3 of it (~1 N m delivered)
  root_velocity_reward: true                     # open: r_root stays on; the human keeps the reward it was fine-tuned with
  init_std: 0.3                                  # unused: the human's action std comes with the fine-tuned policy
  precision: {smoke: fp32, paper: tf32}
  fused_optimizer: {smoke: false, paper: true}
  compile: false   # open: as train_expert
  exo:                       # uniexo.envs.exo.config.ExoTaskConfig
    omega_scale: 8.0                             # open: rad/s, omega_bar = clip(omega / 8, -1, 1); ~ the running hip peak
    smoothness_torque: command                   # Eq. 9: tau_bar = tau_exo / tau_max, the command before the 6 Hz filter (the filter would hide a jittery command)
    hip_muscles: [iliacus_l, psoas_l, recfem_l, sart_l, tfl_l, glmax1_l, glmax2_l, glmax3_l, bflh_l, semimem_l, semiten_l,
                  iliacus_r, psoas_r, recfem_r, sart_r, tfl_r, glmax1_r, glmax2_r, glmax3_r, bflh_r, semimem_r, semiten_r]  # paper: the 22 sagittal hip muscles (5 flexors + 6 extensors per side), checked against the model
    rewards:                 # paper Eq. 9: each term's weight and parameters (uniexo.envs.exo.rewards.TERMS)
      exo_power: {weight: 1.0, gain: 0.3, regularizer: 0.15}   # paper: 1.0 sum_j (0.3 tau_j omega_j - 0.15 tau_j^2)
      exo_offload: {weight: 3.0, alpha: 0.025}                 # paper: 3.0 exp(-0.025 |tau_muscle|), alpha in 1 / (N m)
      exo_muscle_saving: {weight: 1.0, alpha: 4.0}             # paper: 1.0 exp(-4 a_hip)
      exo_smoothness: {weight: -4.0}                           # paper: -4.0 ||tau_t - tau_{t-1}||^2
  critic:                                        # open: a fresh critic of the experts' size
    hidden_dims: {smoke: [64, 64], fast: [512, 256, 128], paper: [2048, 1536, 1024, 1024, 512, 512]}
    activation: silu
    layer_norm: true
    obs_normalization: true
    obs_groups: [proprio, reference, scan, exo, exo_state]   # paper: the union of both actors' inputs (+ the privileged exo state)
  ppo:
    num_learning_epochs: {smoke: 2, fast: 5, paper: 10}   # paper: PPO as for the human policy
    num_mini_batches: {smoke: 1, paper: 4}   # paper: as the experts; open (smoke): a recurrent mini-batch needs >= 2 of the 2 envs
    learning_rate: 5.0e-5
    schedule: adaptive
    desired_kl: 0.01
    gamma: 0.99
    lam: 0.95
    clip_param: 0.2
    entropy_coef: 0.0
    value_loss_coef: 1.0
    max_grad_norm: 1.0
    use_clipped_value_loss: true
    normalize_advantage_per_mini_batch: false
