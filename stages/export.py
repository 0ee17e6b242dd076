"""DVC stage `export` (see dvc.yaml)."""

from uniexo.pipeline.common import stage_main
from uniexo.pipeline.export import run_export

if __name__ == "__main__":
    stage_main("export", run_export)
