"""DVC stage `deploy` (see dvc.yaml)."""

from uniexo.pipeline.common import stage_main
from uniexo.pipeline.deploy import run_deploy

if __name__ == "__main__":
    stage_main("deploy", run_deploy)
