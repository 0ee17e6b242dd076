# The uniexo pipeline (GUIDE.md). Every stage logs one MLflow run; metrics also go to reports/.
stages:
  data:
    cmd: python stages/data.py
    deps:
      - stages/data.py
      - src/uniexo/runners/data.py
      - src/uniexo/motion
    params:
      - profile
      - seed
      - data
    outs:
      - artifacts/data
    metrics:
      - reports/data.json:
          cache: false

  retarget:
    cmd: python stages/retarget.py
    deps:
      - stages/retarget.py
      - src/uniexo/runners/retarget.py
      - src/uniexo/motion
      - src/uniexo/eval/motion_report.py
      - src/uniexo/model/myoleg.py
      - artifacts/data
    params:
      - profile
      - retarget
    outs:
      - artifacts/retarget
    metrics:
      - reports/retarget.json:
          cache: false
    plots:
      - reports/figures/reference_gait_cycle.png:
          cache: false

  stitch:
    cmd: python stages/stitch.py
    deps:
      - stages/stitch.py
      - src/uniexo/runners/stitch.py
      - src/uniexo/motion/stitch.py
      - src/uniexo/motion/schema.py
      - src/uniexo/motion/kinematics.py
      - artifacts/retarget/train.parquet
    params:
      - profile
      - seed
      - stitch
    outs:
      - artifacts/stitch
    metrics:
      - reports/stitch.json:
          cache: false
