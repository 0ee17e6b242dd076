"""DVC stage `evaluate` (see dvc.yaml)."""

from uniexo.pipeline.common import stage_main
from uniexo.pipeline.evaluate import run_evaluate

if __name__ == "__main__":
    stage_main("evaluate", run_evaluate)
