"""DVC stage `retarget` (see dvc.yaml)."""

from uniexo.runners.common import stage_main
from uniexo.runners.retarget import run_retarget

if __name__ == "__main__":
    stage_main("retarget", run_retarget)
