"""DVC stage `coadapt` (see dvc.yaml)."""

from uniexo.pipeline.coadapt import run_coadapt
from uniexo.pipeline.common import stage_main

if __name__ == "__main__":
    stage_main("coadapt", run_coadapt)
