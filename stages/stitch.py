"""DVC stage `stitch` (see dvc.yaml)."""

from uniexo.pipeline.common import stage_main
from uniexo.pipeline.stitch import run_stitch

if __name__ == "__main__":
    stage_main("stitch", run_stitch)
