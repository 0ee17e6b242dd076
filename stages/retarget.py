"""DVC stage `retarget` (see dvc.yaml)."""

from uniexo.pipeline.common import stage_main
from uniexo.pipeline.retarget import run_retarget

if __name__ == "__main__":
    stage_main("retarget", run_retarget)
