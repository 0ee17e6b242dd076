"""The sections of params.yaml and the dataclass each is built into, named by string.

A stage imports the config modules of the sections it reads and no others (`uniexo.config.load_config`
imports them by name), so editing one section's module re-runs only the stages that read that section:
each stage's DVC deps are its import closure plus these modules of its params sections
(`tests/pipeline/test_dvc_yaml.py`). A new stage's section is one line here, its module, and its block in
params.yaml.
"""

from __future__ import annotations

import importlib

SECTIONS: dict[str, str] = {
    "data": "uniexo.sections.data:DataConfig",
    "retarget": "uniexo.sections.retarget:RetargetStageConfig",
    "stitch": "uniexo.sections.stitch:StitchConfig",
    "env": "uniexo.sections.env:EnvConfig",
    "train_expert": "uniexo.sections.train_expert:TrainExpertConfig",
    "dagger": "uniexo.sections.dagger:DaggerStageConfig",
    "finetune": "uniexo.sections.finetune:FinetuneConfig",
    "record_rollouts": "uniexo.sections.record_rollouts:RecordRolloutsConfig",
    "predictor": "uniexo.predictor.config:PredictorConfig",
    "evaluate": "uniexo.sections.evaluate:EvaluateConfig",
    "export": "uniexo.sections.export:ExportConfig",
    "deploy": "uniexo.sections.deploy:DeployConfig",
    "coadapt": "uniexo.coadapt.config:CoadaptConfig",
}


def section_module(name: str) -> str:
    """The module that defines section `name`'s dataclass."""
    return SECTIONS[name].split(":")[0]


def section_class(name: str) -> type:
    """Section `name`'s dataclass (its module imported on first use)."""
    module, cls = SECTIONS[name].split(":")
    return getattr(importlib.import_module(module), cls)
