import textwrap

import pytest

from uniexo.config import Config, load_config, resolve_profile
from uniexo.errors import InputError
from uniexo.motion.retarget import RetargetConfig
from uniexo.motion.synthetic import SyntheticConfig


def write(tmp_path, text):
    p = tmp_path / "params.yaml"
    p.write_text(textwrap.dedent(text))
    return p


def test_repo_params_load_in_both_profiles():
    smoke = load_config("params.yaml")
    paper = load_config("params.yaml", overrides={"profile": "paper"})
    assert isinstance(smoke, Config) and smoke.profile == "smoke"
    assert paper.stitch.num_sequences == 600  # paper Table I
    assert smoke.stitch.num_sequences < paper.stitch.num_sequences


def test_profile_values_resolve_recursively():
    assert resolve_profile({"a": {"smoke": 1, "paper": 2}, "b": [{"smoke": "x", "paper": "y"}]}, "paper") == {"a": 2, "b": ["y"]}
    # a mapping with other keys is an ordinary mapping
    assert resolve_profile({"smoke": 1, "other": 2}, "paper") == {"smoke": 1, "other": 2}


@pytest.mark.parametrize(
    "text, key, problem",
    [
        ("profile: smoke\nstitch:\n  num_sequencs: 3\n", "stitch.num_sequencs", "unknown key"),
        ("profile: smoke\nstitch:\n  num_sequences: 2.5\n", "stitch.num_sequences", "integer"),
        ("profile: smoke\nstitch:\n  blend_seconds: fast\n", "stitch.blend_seconds", "number"),
        ("profile: large\n", "profile", "one of"),
        ("profile: smoke\ndata:\n  on_bad_clip: ignore\n", "data.on_bad_clip", "one of"),
        ("profile: smoke\nstitch:\n  num_sequences: {smoke: x, paper: 3}\n", "stitch.num_sequences", "integer"),
        ("profile: smoke\nmystage: {}\n", "mystage", "unknown key"),
    ],
)
def test_bad_params_name_the_key(tmp_path, text, key, problem):
    with pytest.raises(InputError) as info:
        load_config(write(tmp_path, text))
    assert info.value.field == key
    assert problem in info.value.problem
    assert str(tmp_path / "params.yaml") in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_config(tmp_path / "nope.yaml")


@pytest.mark.parametrize(
    "text, match",
    [
        ("profile: smoke\nretarget:\n  ik:\n    iteratons: 3\n", "iteratons"),
        ("profile: smoke\ndata:\n  synthetic:\n    walk_speed: [2, 1]\n", "data.synthetic.walk_speed"),
        ("profile: smoke\ndata:\n  synthetic:\n    clips_per_skill: {hop: 2}\n", "hop"),
    ],
)
def test_library_sections_are_checked(tmp_path, text, match):
    with pytest.raises(InputError, match=match):
        load_config(write(tmp_path, text))


def test_repo_library_sections_are_valid():
    for profile in ("smoke", "paper"):
        cfg = load_config("params.yaml", overrides={"profile": profile})
        assert isinstance(cfg.retarget.ik, RetargetConfig) and isinstance(cfg.data.synthetic, SyntheticConfig)
