"""DVC stage `dagger@<round>` (see dvc.yaml): `python stages/dagger.py 2`."""

from uniexo.pipeline.common import stage_main
from uniexo.pipeline.dagger import run_dagger

if __name__ == "__main__":
    stage_main("dagger", run_dagger)
