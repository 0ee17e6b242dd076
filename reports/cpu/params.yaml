profile: smoke
seed: 0
data:
  source: synthetic
  manifest: MANIFEST.tsv
  on_bad_clip: error
  test_fraction: 0.1
  synthetic:
    clips_per_skill:
      walk:
        smoke: 6
        paper: 476
      turn:
        smoke: 4
        paper: 163
      backward:
        smoke: 3
        paper: 118
      run:
        smoke: 3
        paper: 163
      stand:
        smoke: 2
        paper: 20
    clip_seconds:
    - 4.0
    - 6.0
    turn_clip_seconds:
    - 5.5
    - 8.0
    clip_seconds_by_skill:
      walk:
      - 3.9
      - 6.3
      backward:
      - 4.1
      - 6.5
      run:
      - 3.4
      - 5.4
      turn:
      - 5.5
      - 8.0
      stand:
      - 4.0
      - 6.0
    walk_speed:
    - 0.8
    - 1.8
    backward_speed:
    - 0.5
    - 1.0
    run_speed:
    - 2.2
    - 3.5
    turn_angle_deg:
    - 45.0
    - 180.0
    turn_radius:
    - 0.8
    - 3.0
retarget:
  workers: 2
  on_bad_clip: error
  ik:
    solver: daqp
    iterations: 3
    first_frame_iterations: 40
    damping: 0.0001
    pelvis_position_cost: 1.0
    pelvis_orientation_cost: 1.0
    foot_cost: 1.0
    knee_cost: 0.05
    posture_cost: 0.001
    sole_cost: 0.1
    coupled_limit_margin: 0.1
    joint_limit_margin: 0.0
    per_segment_scaling: true
    toe_calibration: true
    foot_heading_sigma_s: 0.05
    floor_constraint: true
    floor_margin: 0.0005
    floor_tolerance: 0.001
    floor_extra_iterations: 6
    flat_foot_band: 0.01
    ground_percentile: 5.0
    stance_height: 0.01
    lock_planted_toes: true
    lock_talus_share: 0.5
    lowpass_hz: 8.0
    level_ground: true
    max_ground_tilt_deg: 5.0
    fps: 100.0
stitch:
  num_sequences:
    smoke: 3
    paper: 600
  clips_min: 2
  clips_max: 4
  stand_seconds: 1.5
  blend_seconds: 0.5
  max_junction_jump_m: 0.01
env:
  num_envs:
    smoke: 2
    paper: 8192
  device:
    smoke: cpu
    paper: cuda:0
  episode_length_s: null
train_expert:
  num_steps_per_env:
    smoke: 8
    paper: 50
  iterations:
    smoke: 3
    paper: 10000
  save_interval:
    smoke: 2
    paper: 100
  resume: false
  init_std: 0.3
  precision:
    smoke: fp32
    paper: tf32
  fused_optimizer:
    smoke: false
    paper: true
  eval_episodes_per_clip: 1
  actor:
    hidden_dims:
      smoke:
      - 64
      - 64
      paper:
      - 2048
      - 1536
      - 1024
      - 1024
      - 512
      - 512
    activation: silu
    layer_norm: true
    obs_normalization: true
    obs_groups:
    - proprio
    - reference
    - scan
  critic:
    hidden_dims:
      smoke:
      - 64
      - 64
      paper:
      - 2048
      - 1536
      - 1024
      - 1024
      - 512
      - 512
    activation: silu
    layer_norm: true
    obs_normalization: true
    obs_groups:
    - proprio
    - reference
    - scan
  ppo:
    num_learning_epochs:
      smoke: 2
      paper: 10
    num_mini_batches:
      smoke: 2
      paper: 4
    learning_rate: 5.0e-05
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
dagger:
  rounds: 4
  sequence_length:
    smoke: 10
    paper: 30
  envs_per_skill:
    smoke: 2
    paper: 8192
  lambda_kl: 0.001
  latent_rho: 0.95
  latent_dim: 32
  encoder_hidden_dims:
    smoke:
    - 32
    paper:
    - 1024
    - 512
  decoder_hidden_dims:
    smoke:
    - 64
    - 64
    paper:
    - 2048
    - 1536
    - 1024
    - 1024
    - 512
    - 512
  optimizer: adam
  learning_rate: 0.0001
  epochs_per_round:
    smoke: 2
    paper: 5
  batch_size:
    smoke: 4
    paper: 256
  max_grad_norm: 1.0
  sample_latent: true
  keep_optimizer: true
  obs_dtype: float16
  shard_sequences:
    smoke: 4
    paper: 1024
  selection_action_noise: 0.1
finetune:
  num_steps_per_env:
    smoke: 8
    paper: 50
  iterations:
    smoke: 2
    paper: 8000
  save_interval:
    smoke: 1
    paper: 100
  resume: false
  critic_warmup_iterations:
    smoke: 1
    paper: 50
  init_std: 0.3
  precision:
    smoke: fp32
    paper: tf32
  fused_optimizer:
    smoke: false
    paper: true
  critic:
    hidden_dims:
      smoke:
      - 64
      - 64
      paper:
      - 2048
      - 1536
      - 1024
      - 1024
      - 512
      - 512
    activation: silu
    layer_norm: true
    obs_normalization: true
    obs_groups:
    - proprio
    - reference
    - scan
  ppo:
    num_learning_epochs:
      smoke: 2
      paper: 10
    num_mini_batches:
      smoke: 1
      paper: 4
    learning_rate: 5.0e-05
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
record_rollouts:
  num_envs:
    smoke: 24
    paper: 1024
  max_seconds:
    smoke: 1.5
    paper: null
  min_swing_s: 0.1
  inverse_dynamics_rollouts:
    smoke: 4
    paper: 64
predictor:
  domain_randomization: true
  target_lowpass_hz: 6.0
  target_filter_order: 2
  stand_normaliser: walk
  randomization:
    time_warp: 0.3
    time_warp_hz:
    - 1.0
    - 2.0
    angle_scale: 0.1
    angle_offset_std: 0.035
    other_leg_shift_std_s: 0.015
    bump_std: 0.35
    bump_width: 0.5
    bump_stance_s:
    - 0.15
    - 1.5
    angle_noise_std: 0.01
    velocity_noise_std: 0.05
  epochs:
    smoke: 4
    paper: 60
  batch_size:
    smoke: 256
    paper: 1024
  learning_rate: 0.001
  weight_decay: 0.0
  eval_seed_offset: 1000
  device:
    smoke: cpu
    paper: cuda:0
  figure_seconds: 3.0
evaluate:
  num_envs:
    smoke: 32
    paper: 8192
  episodes_per_clip: 1
  push_episodes_per_clip:
    smoke: 1
    paper: 5
  push_impulses_ns:
    smoke:
    - 0.0
    - 60.0
    paper:
    - 0.0
    - 10.0
    - 20.0
    - 30.0
    - 40.0
    - 50.0
    - 60.0
  keyframes_per_clip: 4
  render_size:
    smoke: 160
    paper: 320
  animation_seconds:
    smoke: 0.5
    paper: 4.0
  lda_directions: 3
export:
  controller: coadapt
  parity_windows: 2000
  register: true
deploy:
  host: ''
  port: 22
  device_config: ''
  hil_seconds:
    smoke: 4.0
    paper: 60.0
coadapt:
  num_envs:
    smoke: 2
    paper: 2048
  num_steps_per_env:
    smoke: 8
    paper: 50
  iterations:
    smoke: 2
    paper: 2000
  save_interval:
    smoke: 1
    paper: 100
  resume: false
  critic_warmup_iterations:
    smoke: 1
    paper: 50
  exo_init_std: 0.2
  root_velocity_reward: true
  init_std: 0.3
  precision:
    smoke: fp32
    paper: tf32
  fused_optimizer:
    smoke: false
    paper: true
  exo:
    tau_max: 15.0
    omega_scale: 8.0
    smoothness_torque: delivered
    hip_muscles:
    - iliacus_l
    - psoas_l
    - recfem_l
    - sart_l
    - tfl_l
    - glmax1_l
    - glmax2_l
    - glmax3_l
    - bflh_l
    - semimem_l
    - semiten_l
    - iliacus_r
    - psoas_r
    - recfem_r
    - sart_r
    - tfl_r
    - glmax1_r
    - glmax2_r
    - glmax3_r
    - bflh_r
    - semimem_r
    - semiten_r
    rewards:
      power: 1.0
      power_gain: 0.3
      power_regularizer: 0.15
      offload: 3.0
      offload_alpha: 0.025
      muscle_saving: 1.0
      muscle_saving_alpha: 4.0
      smoothness: -4.0
  critic:
    hidden_dims:
      smoke:
      - 64
      - 64
      paper:
      - 2048
      - 1536
      - 1024
      - 1024
      - 512
      - 512
    activation: silu
    layer_norm: true
    obs_normalization: true
    obs_groups:
    - proprio
    - reference
    - scan
    - exo
    - exo_state
  ppo:
    num_learning_epochs:
      smoke: 2
      paper: 10
    num_mini_batches:
      smoke: 1
      paper: 4
    learning_rate: 5.0e-05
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
