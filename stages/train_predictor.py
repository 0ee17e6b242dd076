"""DVC stage `train_predictor` (see dvc.yaml)."""

from uniexo.pipeline.common import stage_main
from uniexo.pipeline.train_predictor import run_train_predictor

if __name__ == "__main__":
    stage_main("train_predictor", run_train_predictor)
