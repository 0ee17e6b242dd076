"""DVC stage `data` (see dvc.yaml)."""

from uniexo.pipeline.common import stage_main
from uniexo.pipeline.data import run_data

if __name__ == "__main__":
    stage_main("data", run_data)
