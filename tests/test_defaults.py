"""One source for each value: every field of every params section is written in params.yaml, and the dataclass
defaults are the paper profile's values, so code that builds a config without params gets what the paper
profile would give it, never a second, drifting number."""

from __future__ import annotations

import dataclasses

import yaml

from tests.conftest import REPO
from uniexo.config import config_class, load_config

PARAMS = REPO / "params.yaml"


def _leaves(obj, raw, key="", default=None):
    """(dotted key, value in the paper profile, default value, written in params.yaml) for every leaf field; a
    nested section's default is its parent's default field (a default_factory may differ from the class's)."""
    default = type(obj)() if default is None else default
    unused = getattr(type(obj), "UNUSED_FIELDS", ())
    for f in dataclasses.fields(obj):
        if f.name in unused:
            continue
        dotted = f"{key}.{f.name}" if key else f.name
        value, written = getattr(obj, f.name), isinstance(raw, dict) and f.name in raw
        if dataclasses.is_dataclass(value):
            yield from _leaves(value, raw.get(f.name) if written else None, dotted, getattr(default, f.name))
        else:
            yield dotted, value, getattr(default, f.name), written


def _paper_leaves():
    cfg = load_config(PARAMS, overrides={"profile": "paper"})
    raw = yaml.safe_load(PARAMS.read_text())
    return [leaf for leaf in _leaves(cfg, raw) if leaf[0] != "profile"]


def test_every_field_of_every_section_is_written_in_params():
    unwritten = sorted(key for key, _, _, written in _paper_leaves() if not written)
    assert not unwritten, (
        f"fields only the code sets (write them in params.yaml, or list them as UNUSED_FIELDS): {unwritten}"
    )


def test_the_dataclass_defaults_are_the_paper_profile():
    drift = {key: (value, default) for key, value, default, _ in _paper_leaves() if value != default}
    assert not drift, f"params.yaml (paper) vs the code default: {drift}"


def test_the_check_sees_a_drifted_default(monkeypatch):
    from uniexo.sections.deploy import DeployConfig

    monkeypatch.setattr(DeployConfig, "__init__", _with_default(DeployConfig.__init__, hil_seconds=10.0))
    drift = {key for key, value, default, _ in _paper_leaves() if value != default}
    assert drift == {"deploy.hil_seconds"}
    assert config_class(("deploy",))().deploy.hil_seconds == 10.0


def _with_default(init, **defaults):
    def patched(self, *args, **kwargs):
        init(self, *args, **{**defaults, **kwargs})

    return patched


def test_the_torque_limit_has_one_value():
    """tau_max lives in params once (`predictor.controller.tau_max`); the model's and the exo action's own
    defaults (used only where no controller is at hand, e.g. model tests) mirror it."""
    from uniexo.envs.exo.actions import ExoTorqueActionCfg
    from uniexo.envs.exo.config import ExoTaskConfig
    from uniexo.model.assembly import ModelConfig

    tau_max = load_config(PARAMS, overrides={"profile": "paper"}).predictor.controller.tau_max
    assert ModelConfig().tau_max == tau_max
    assert ExoTorqueActionCfg.__dataclass_fields__["tau_max"].default == tau_max
    assert "tau_max" not in {f.name for f in dataclasses.fields(ExoTaskConfig)}
