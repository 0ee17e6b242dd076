"""DVC stage `record_rollouts` (see dvc.yaml)."""

from uniexo.pipeline.common import stage_main
from uniexo.pipeline.record_rollouts import run_record_rollouts

if __name__ == "__main__":
    stage_main("record_rollouts", run_record_rollouts)
