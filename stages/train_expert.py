"""DVC stage `train_expert@<skill>` (see dvc.yaml): `python stages/train_expert.py walk`."""

from uniexo.pipeline.common import stage_main
from uniexo.pipeline.train_expert import run_train_expert

if __name__ == "__main__":
    stage_main("train_expert", run_train_expert)
