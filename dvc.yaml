# The uniexo pipeline, one stage per paper step (docs/architecture.md). Every stage logs one MLflow run; metrics
# also go to reports/.
# Paths are the ones src/uniexo/artifacts.py names; each stage's deps cover the import closure of its
# entry point (tests/pipeline/test_dvc_yaml.py checks both); params list only the keys a stage reads.
# `sh stages/python.sh` runs the checkout's .venv python, so `dvc repro` needs no activated venv.
stages:
  data:
    cmd: sh stages/python.sh stages/data.py
    deps:
      - ${data.source}  # the clip folder (hashed: new or relabelled clips re-run the stage); synthetic/ for the embedded set
      - stages/data.py
      - src/uniexo/__init__.py
      - src/uniexo/artifacts.py
      - src/uniexo/config.py
      - src/uniexo/pipeline/plan.py
      - src/uniexo/sections/__init__.py
      - src/uniexo/sections/data.py
      - src/uniexo/typed_config.py
      - src/uniexo/errors.py
      - src/uniexo/io.py
      - src/uniexo/pipeline/__init__.py
      - src/uniexo/pipeline/common.py
      - src/uniexo/pipeline/context.py
      - src/uniexo/pipeline/data.py
      - src/uniexo/model/__init__.py
      - src/uniexo/model/myoleg.py
      - src/uniexo/motion
    params:
      - profile
      - seed
      - data.source
      - data.manifest
      - data.on_bad_clip
      - data.test_fraction
      - data.validation_fraction
      - data.synthetic
    outs:
      - artifacts/data
    metrics:
      - reports/data.json:
          cache: false

  retarget:
    cmd: sh stages/python.sh stages/retarget.py
    deps:
      - stages/retarget.py
      - src/uniexo/__init__.py
      - src/uniexo/artifacts.py
      - src/uniexo/config.py
      - src/uniexo/pipeline/plan.py
      - src/uniexo/sections/__init__.py
      - src/uniexo/sections/retarget.py
      - src/uniexo/typed_config.py
      - src/uniexo/errors.py
      - src/uniexo/io.py
      - src/uniexo/pipeline/__init__.py
      - src/uniexo/pipeline/common.py
      - src/uniexo/pipeline/context.py
      - src/uniexo/pipeline/retarget.py
      - src/uniexo/model/__init__.py
      - src/uniexo/model/myoleg.py
      - src/uniexo/motion
      - src/uniexo/eval/__init__.py
      - src/uniexo/eval/motion_report.py
      - src/uniexo/eval/figures.py
      - artifacts/data
    params:
      - profile
      - retarget.on_bad_clip
      - retarget.ik
    outs:
      - artifacts/retarget
    metrics:
      - reports/retarget.json:
          cache: false
    plots:
      - reports/figures/reference_gait_cycle.png:
          cache: false

  stitch:
    cmd: sh stages/python.sh stages/stitch.py
    deps:
      - stages/stitch.py
      - src/uniexo/__init__.py
      - src/uniexo/artifacts.py
      - src/uniexo/config.py
      - src/uniexo/pipeline/plan.py
      - src/uniexo/sections/__init__.py
      - src/uniexo/sections/stitch.py
      - src/uniexo/typed_config.py
      - src/uniexo/errors.py
      - src/uniexo/io.py
      - src/uniexo/pipeline/__init__.py
      - src/uniexo/pipeline/common.py
      - src/uniexo/pipeline/context.py
      - src/uniexo/pipeline/stitch.py
      - src/uniexo/model/__init__.py
      - src/uniexo/model/myoleg.py
      - src/uniexo/motion
      - artifacts/retarget/train.parquet
    params:
      - profile
      - seed
      - stitch.num_sequences
      - stitch.clips_min
      - stitch.clips_max
      - stitch.stand_seconds
      - stitch.blend_seconds
      - stitch.max_junction_jump_m
    outs:
      - artifacts/stitch
    metrics:
      - reports/stitch.json:
          cache: false

  train_expert:
    foreach: [walk, turn, backward, run]
    do:
      cmd: sh stages/python.sh stages/train_expert.py ${item}
      deps:
        - stages/train_expert.py
        - src/uniexo/__init__.py
        - src/uniexo/artifacts.py
        - src/uniexo/config.py
        - src/uniexo/coadapt/__init__.py
        - src/uniexo/coadapt/actor.py
        - src/uniexo/policies/exo_controller.py
        - src/uniexo/policies/unified.py
        - src/uniexo/console.py
        - src/uniexo/pipeline/plan.py
        - src/uniexo/training/__init__.py
        - src/uniexo/training/clips.py
        - src/uniexo/training/metrics.py
        - src/uniexo/training/resume.py
        - src/uniexo/training/task.py
        - src/uniexo/sections/__init__.py
        - src/uniexo/sections/env.py
        - src/uniexo/sections/train_expert.py
        - src/uniexo/typed_config.py
        - src/uniexo/errors.py
        - src/uniexo/io.py
        - src/uniexo/pipeline/__init__.py
        - src/uniexo/pipeline/common.py
        - src/uniexo/pipeline/context.py
        - src/uniexo/pipeline/train_expert.py
        - src/uniexo/rl
        - src/uniexo/policies/__init__.py
        - src/uniexo/policies/expert.py
        - src/uniexo/envs
        - src/uniexo/model
        - src/uniexo/motion
        - src/uniexo/eval/__init__.py
        - src/uniexo/eval/rollout.py
        - src/uniexo/eval/metrics.py
        - artifacts/retarget/train.parquet
        - artifacts/retarget/validation.parquet
      params:
        - profile
        - seed
        - env
        - train_expert
      outs:
        - artifacts/experts/${item}
      metrics:
        - reports/experts/${item}.json:
            cache: false

  dagger:
    foreach:  # each round reads the set and student of the round before (round 0: the experts only)
      - {round: 0, previous: artifacts/experts/walk}
      - {round: 1, previous: artifacts/dagger/round_0}
      - {round: 2, previous: artifacts/dagger/round_1}
      - {round: 3, previous: artifacts/dagger/round_2}
    do:
      cmd: sh stages/python.sh stages/dagger.py ${item.round}
      deps:
        - stages/dagger.py
        - src/uniexo/__init__.py
        - src/uniexo/artifacts.py
        - src/uniexo/config.py
        - src/uniexo/coadapt/__init__.py
        - src/uniexo/coadapt/actor.py
        - src/uniexo/policies/exo_controller.py
        - src/uniexo/console.py
        - src/uniexo/pipeline/plan.py
        - src/uniexo/training/__init__.py
        - src/uniexo/training/clips.py
        - src/uniexo/training/dagger.py
        - src/uniexo/training/student.py
        - src/uniexo/training/task.py
        - src/uniexo/sections/__init__.py
        - src/uniexo/sections/dagger.py
        - src/uniexo/sections/env.py
        - src/uniexo/typed_config.py
        - src/uniexo/errors.py
        - src/uniexo/io.py
        - src/uniexo/pipeline/__init__.py
        - src/uniexo/pipeline/common.py
        - src/uniexo/pipeline/context.py
        - src/uniexo/pipeline/dagger.py
        - src/uniexo/learning
        - src/uniexo/rl
        - src/uniexo/policies/__init__.py
        - src/uniexo/policies/expert.py
        - src/uniexo/policies/unified.py
        - src/uniexo/envs
        - src/uniexo/model
        - src/uniexo/motion
        - artifacts/retarget/train.parquet
        - artifacts/experts/walk
        - artifacts/experts/turn
        - artifacts/experts/backward
        - artifacts/experts/run
        - ${item.previous}
      params:
        - profile
        - seed
        - env
        - dagger
      outs:
        - artifacts/dagger/round_${item.round}
      metrics:
        - reports/dagger/round_${item.round}.json:
            cache: false

  finetune:
    cmd: sh stages/python.sh stages/finetune.py
    deps:
      - stages/finetune.py
      - src/uniexo/__init__.py
      - src/uniexo/artifacts.py
      - src/uniexo/config.py
      - src/uniexo/coadapt/__init__.py
      - src/uniexo/coadapt/actor.py
      - src/uniexo/policies/exo_controller.py
      - src/uniexo/console.py
      - src/uniexo/pipeline/plan.py
      - src/uniexo/training/__init__.py
      - src/uniexo/training/clips.py
      - src/uniexo/training/metrics.py
      - src/uniexo/training/resume.py
      - src/uniexo/training/task.py
      - src/uniexo/sections/__init__.py
      - src/uniexo/sections/dagger.py
      - src/uniexo/sections/env.py
      - src/uniexo/sections/finetune.py
      - src/uniexo/typed_config.py
      - src/uniexo/errors.py
      - src/uniexo/io.py
      - src/uniexo/pipeline/__init__.py
      - src/uniexo/pipeline/common.py
      - src/uniexo/pipeline/context.py
      - src/uniexo/pipeline/finetune.py
      - src/uniexo/learning/__init__.py
      - src/uniexo/learning/config.py
      - src/uniexo/rl
      - src/uniexo/policies/__init__.py
      - src/uniexo/policies/expert.py
      - src/uniexo/policies/unified.py
      - src/uniexo/envs
      - src/uniexo/model
      - src/uniexo/motion
      - src/uniexo/eval/__init__.py
      - src/uniexo/eval/rollout.py
      - src/uniexo/eval/metrics.py
      - artifacts/retarget/train.parquet
      - artifacts/retarget/validation.parquet
      - artifacts/stitch/sequences.parquet
      - artifacts/dagger/round_0
      - artifacts/dagger/round_1
      - artifacts/dagger/round_2
      - artifacts/dagger/round_3
    params:
      - profile
      - seed
      - env
      - finetune
      - dagger.rounds
      - dagger.selection_action_noise
    outs:
      - artifacts/finetune
    metrics:
      - reports/finetune.json:
          cache: false

  record_rollouts:  # the fine-tuned unified policy on every clip and sequence, exo off: hip kinematics and moments
    cmd: sh stages/python.sh stages/record_rollouts.py
    deps:
      - stages/record_rollouts.py
      - src/uniexo/__init__.py
      - src/uniexo/artifacts.py
      - src/uniexo/config.py
      - src/uniexo/coadapt/__init__.py
      - src/uniexo/coadapt/actor.py
      - src/uniexo/policies/exo_controller.py
      - src/uniexo/console.py
      - src/uniexo/pipeline/plan.py
      - src/uniexo/training/__init__.py
      - src/uniexo/training/task.py
      - src/uniexo/sections/__init__.py
      - src/uniexo/sections/env.py
      - src/uniexo/sections/record_rollouts.py
      - src/uniexo/typed_config.py
      - src/uniexo/errors.py
      - src/uniexo/io.py
      - src/uniexo/pipeline/__init__.py
      - src/uniexo/pipeline/common.py
      - src/uniexo/pipeline/context.py
      - src/uniexo/pipeline/record_rollouts.py
      - src/uniexo/predictor/__init__.py
      - src/uniexo/predictor/rollouts.py
      - src/uniexo/predictor/targets.py
      - src/uniexo/rl
      - src/uniexo/policies/__init__.py
      - src/uniexo/policies/expert.py
      - src/uniexo/policies/unified.py
      - src/uniexo/envs
      - src/uniexo/model
      - src/uniexo/motion
      - src/uniexo/eval/__init__.py
      - src/uniexo/eval/rollout.py
      - src/uniexo/eval/metrics.py
      - artifacts/retarget/train.parquet
      - artifacts/retarget/validation.parquet
      - artifacts/stitch/sequences.parquet
      - artifacts/finetune
    params:
      - profile
      - seed
      - env
      - record_rollouts
    outs:
      - artifacts/rollouts
    metrics:
      - reports/record_rollouts.json:
          cache: false

  train_predictor:  # Stage 1 of the exo controller: hip moment from hip kinematics, with input randomization
    cmd: sh stages/python.sh stages/train_predictor.py
    deps:
      - stages/train_predictor.py
      - src/uniexo/__init__.py
      - src/uniexo/artifacts.py
      - src/uniexo/config.py
      - src/uniexo/pipeline/plan.py
      - src/uniexo/sections/__init__.py
      - src/uniexo/typed_config.py
      - src/uniexo/errors.py
      - src/uniexo/io.py
      - src/uniexo/pipeline/__init__.py
      - src/uniexo/pipeline/common.py
      - src/uniexo/pipeline/context.py
      - src/uniexo/pipeline/train_predictor.py
      - src/uniexo/eval/__init__.py
      - src/uniexo/eval/figures.py
      - src/uniexo/predictor
      - src/uniexo/policies/__init__.py
      - src/uniexo/policies/exo_controller.py
      - artifacts/rollouts
    params:
      - profile
      - seed
      - predictor
    outs:
      - artifacts/predictor
    metrics:
      - reports/predictor.json:
          cache: false
    plots:
      - reports/figures/predictor_moments.png:
          cache: false

  coadapt:  # Stage 2: the fine-tuned human policy and the Stage-1 predictor co-adapted, exo on (multi-agent PPO)
    cmd: sh stages/python.sh stages/coadapt.py
    deps:
      - stages/coadapt.py
      - src/uniexo/__init__.py
      - src/uniexo/artifacts.py
      - src/uniexo/config.py
      - src/uniexo/console.py
      - src/uniexo/pipeline/plan.py
      - src/uniexo/training/__init__.py
      - src/uniexo/training/clips.py
      - src/uniexo/training/metrics.py
      - src/uniexo/training/resume.py
      - src/uniexo/training/task.py
      - src/uniexo/sections/__init__.py
      - src/uniexo/sections/env.py
      - src/uniexo/typed_config.py
      - src/uniexo/errors.py
      - src/uniexo/io.py
      - src/uniexo/pipeline/__init__.py
      - src/uniexo/pipeline/common.py
      - src/uniexo/pipeline/context.py
      - src/uniexo/pipeline/coadapt.py
      - src/uniexo/coadapt
      - src/uniexo/rl
      - src/uniexo/policies/__init__.py
      - src/uniexo/policies/expert.py
      - src/uniexo/policies/unified.py
      - src/uniexo/policies/exo_controller.py
      - src/uniexo/envs
      - src/uniexo/model
      - src/uniexo/motion
      - artifacts/retarget/train.parquet
      - artifacts/stitch/sequences.parquet
      - artifacts/finetune
      - artifacts/predictor
    params:
      - profile
      - seed
      - env
      - coadapt
    outs:
      - artifacts/coadapt
    metrics:
      - reports/coadapt.json:
          cache: false

  evaluate:  # Tables II-III and the figures of the paper's Results; reports/index.html
    cmd: sh stages/python.sh stages/evaluate.py
    deps:
      - stages/evaluate.py
      - src/uniexo/__init__.py
      - src/uniexo/artifacts.py
      - src/uniexo/config.py
      - src/uniexo/coadapt/__init__.py
      - src/uniexo/coadapt/actor.py
      - src/uniexo/console.py
      - src/uniexo/pipeline/plan.py
      - src/uniexo/training/__init__.py
      - src/uniexo/training/task.py
      - src/uniexo/sections/__init__.py
      - src/uniexo/sections/env.py
      - src/uniexo/sections/evaluate.py
      - src/uniexo/sections/stitch.py
      - src/uniexo/typed_config.py
      - src/uniexo/errors.py
      - src/uniexo/io.py
      - src/uniexo/provenance.py
      - src/uniexo/pipeline/__init__.py
      - src/uniexo/pipeline/common.py
      - src/uniexo/pipeline/context.py
      - src/uniexo/pipeline/evaluate.py
      - src/uniexo/rl
      - src/uniexo/policies/__init__.py
      - src/uniexo/policies/expert.py
      - src/uniexo/policies/unified.py
      - src/uniexo/policies/exo_controller.py
      - src/uniexo/envs
      - src/uniexo/model
      - src/uniexo/motion
      - src/uniexo/eval
      - artifacts/retarget/test.parquet
      - artifacts/experts/walk
      - artifacts/experts/turn
      - artifacts/experts/backward
      - artifacts/experts/run
      - artifacts/dagger/round_0
      - artifacts/dagger/round_1
      - artifacts/dagger/round_2
      - artifacts/dagger/round_3
      - artifacts/finetune
      - artifacts/predictor
      - artifacts/coadapt
    params:
      - profile
      - seed
      - env
      - evaluate
      - stitch.clips_min
      - stitch.clips_max
      - stitch.stand_seconds
      - stitch.blend_seconds
    outs:
      - reports/plots:
          cache: false
      - reports/index.html:
          cache: false
    metrics:
      - reports/metrics/human.json:
          cache: false
      - reports/metrics/robustness.json:
          cache: false
      - reports/metrics/gait.json:
          cache: false
      - reports/metrics/latent.json:
          cache: false
      - reports/metrics/exo.json:
          cache: false
    plots:
      - reports/figures/evaluate:
          cache: false

  export:  # the exoskeleton controller (co-adapted; export.controller: predictor for Stage 1) as the device bundle
    cmd: sh stages/python.sh stages/export.py
    deps:
      - stages/export.py
      - src/uniexo/__init__.py
      - src/uniexo/artifacts.py
      - src/uniexo/config.py
      - src/uniexo/pipeline/plan.py
      - src/uniexo/sections/__init__.py
      - src/uniexo/sections/export.py
      - src/uniexo/typed_config.py
      - src/uniexo/errors.py
      - src/uniexo/io.py
      - src/uniexo/provenance.py
      - src/uniexo/pipeline/__init__.py
      - src/uniexo/pipeline/common.py
      - src/uniexo/pipeline/context.py
      - src/uniexo/pipeline/export.py
      - src/uniexo/export
      - src/uniexo/policies/__init__.py
      - src/uniexo/policies/exo_controller.py
      - src/uniexo/model/__init__.py
      - src/uniexo/model/myoleg.py
      - src/uniexo/motion
      - deploy/src/uniexo_pi  # the bundle format and hashes belong to the Pi runtime
      - artifacts/retarget/validation.parquet
      - artifacts/predictor
      - artifacts/coadapt
    params:
      - profile
      - seed
      - export
    outs:
      - artifacts/export/bundle
    metrics:
      - reports/export.json:
          cache: false

  deploy:  # the last stage: pre-flash checks and the flash plan (deploy.host empty: no network), or the flash
    cmd: sh stages/python.sh stages/deploy.py
    deps:
      - stages/deploy.py
      - src/uniexo/__init__.py
      - src/uniexo/artifacts.py
      - src/uniexo/config.py
      - src/uniexo/pipeline/plan.py
      - src/uniexo/sections/__init__.py
      - src/uniexo/sections/deploy.py
      - src/uniexo/sections/export.py
      - src/uniexo/typed_config.py
      - src/uniexo/errors.py
      - src/uniexo/io.py
      - src/uniexo/provenance.py
      - src/uniexo/pipeline/__init__.py
      - src/uniexo/pipeline/common.py
      - src/uniexo/pipeline/context.py
      - src/uniexo/pipeline/deploy.py
      - src/uniexo/pipeline/export.py
      - src/uniexo/export
      - src/uniexo/policies/__init__.py
      - src/uniexo/policies/exo_controller.py
      - src/uniexo/model/__init__.py
      - src/uniexo/model/myoleg.py
      - src/uniexo/motion
      - deploy/src/uniexo_pi  # the runtime that verifies, self-tests and replays the bundle, and that is flashed
      - deploy/pyproject.toml
      - deploy/systemd
      - artifacts/export/bundle
      - artifacts/retarget/validation.parquet
      - artifacts/predictor
      - artifacts/coadapt
    params:
      - profile
      - export.controller
      - deploy
    outs:
      - reports/deploy.json:
          cache: false

plots:  # the evaluation's curves for `dvc plots show` / `dvc plots diff` (data: reports/plots, stage evaluate)
  - push robustness (upright %):
      template: linear
      x: impulse_ns
      y:
        reports/plots/push_robustness.csv: [experts, distilled, unified]
  - walk gait cycle (deg):
      x: phase_pct
      y:
        reports/plots/gait_cycle_walk.csv: [hip_flexion_r_policy_deg, hip_flexion_r_reference_deg, knee_angle_r_policy_deg, knee_angle_r_reference_deg, ankle_angle_r_policy_deg, ankle_angle_r_reference_deg]
  - run gait cycle (deg):
      x: phase_pct
      y:
        reports/plots/gait_cycle_run.csv: [hip_flexion_r_policy_deg, hip_flexion_r_reference_deg, knee_angle_r_policy_deg, knee_angle_r_reference_deg, ankle_angle_r_policy_deg, ankle_angle_r_reference_deg]
  - backward gait cycle (deg):
      x: phase_pct
      y:
        reports/plots/gait_cycle_backward.csv: [hip_flexion_r_policy_deg, hip_flexion_r_reference_deg, knee_angle_r_policy_deg, knee_angle_r_reference_deg, ankle_angle_r_policy_deg, ankle_angle_r_reference_deg]
  - muscle activation over the walking cycle (normalised):
      x: phase_pct
      y:
        reports/plots/muscle_activation_walk.csv: [GMax, Ilio, RF, VL, BFlh, MGas, Sol, TA]
  - exoskeleton torque over the walking cycle, right leg (N m):
      x: phase_pct
      y:
        reports/plots/exo_cycle_walk.csv: [torque_stage1, torque_stage2]
  - exoskeleton power over the walking cycle, right leg (W):
      x: phase_pct
      y:
        reports/plots/exo_cycle_walk.csv: [power_stage1, power_stage2]
