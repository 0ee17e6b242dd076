"""DVC stage `finetune` (see dvc.yaml)."""

from uniexo.pipeline.common import stage_main
from uniexo.pipeline.finetune import run_finetune

if __name__ == "__main__":
    stage_main("finetune", run_finetune)
