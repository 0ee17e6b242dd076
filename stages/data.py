"""DVC stage `data` (see dvc.yaml)."""

from uniexo.runners.common import stage_main
from uniexo.runners.data import run_data

if __name__ == "__main__":
    stage_main("data", run_data)
