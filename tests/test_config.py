import re
import textwrap

import pytest

from uniexo.config import Config, load_config, resolve_profile
from uniexo.errors import InputError
from uniexo.motion.retarget.config import RetargetConfig
from uniexo.motion.synthetic import SyntheticConfig
from uniexo.sections.env import EnvConfig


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


def test_the_fast_profile_takes_its_own_values_or_the_papers():
    fast = load_config("params.yaml", overrides={"profile": "fast"})
    paper = load_config("params.yaml", overrides={"profile": "paper"})
    assert fast.profile == "fast" and fast.env.device == paper.env.device == "cuda:0"
    assert fast.env.num_envs == paper.env.num_envs  # no fast entry: the paper's
    assert fast.train_expert.actor.hidden_dims == (512, 256, 128)  # its own
    assert paper.train_expert.actor.hidden_dims == (2048, 1536, 1024, 1024, 512, 512)  # the paper stays the paper's
    assert resolve_profile({"smoke": 1, "paper": 2}, "fast") == 2
    assert resolve_profile({"smoke": 1, "fast": 3, "paper": 2}, "fast") == 3
    assert resolve_profile({"smoke": 1, "fast": 3, "paper": 2}, "smoke") == 1


def test_profile_values_resolve_recursively():
    resolved = resolve_profile({"a": {"smoke": 1, "paper": 2}, "b": [{"smoke": "x", "paper": "y"}]}, "paper")
    assert resolved == {"a": 2, "b": ["y"]}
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


@pytest.mark.parametrize(
    "text, key, problem",
    [
        ("retarget:\n  ik:\n    iterations: three\n", "retarget.ik.iterations", "integer"),
        ("retarget:\n  ik:\n    per_segment_scaling: 1\n", "retarget.ik.per_segment_scaling", "true or false"),
        ("retarget:\n  ik:\n    fps: 0\n", "retarget.ik.fps", ">= 10"),
        ("retarget:\n  ik:\n    lock_talus_share: 1.5\n", "retarget.ik.lock_talus_share", "<= 1"),
        ("retarget:\n  ik:\n    damping: .nan\n", "retarget.ik.damping", "finite"),
        ("retarget:\n  ik:\n    solver: no_such_solver\n", "retarget.ik.solver", "QP solver"),
        ("retarget:\n  ik:\n    lowpass_hz: 60.0\n", "retarget.ik.lowpass_hz", "Nyquist"),
        ("retarget:\n  workers: 0\n", "retarget.workers", ">= 1"),
        ("stitch:\n  num_sequences: 0\n", "stitch.num_sequences", ">= 1"),
        ("stitch:\n  num_sequences: {smoke: -3, paper: 600}\n", "stitch.num_sequences", ">= 1"),
        ("stitch:\n  clips_min: 4\n  clips_max: 3\n", "stitch.clips_min", "exceeds"),
        ("stitch:\n  blend_seconds: 1.0\n", "stitch.blend_seconds", "half of stand_seconds"),
        ("data:\n  test_fraction: 1.0\n", "data.test_fraction", "< 1"),
        ("data:\n  test_fraction: -0.1\n", "data.test_fraction", "> 0"),
        ("data:\n  test_fraction: 0\n", "data.test_fraction", "> 0"),
        ("seed: -1\n", "seed", ">= 0"),
        ("train_expert:\n  ppo:\n    gamma: 1.5\n", "train_expert.ppo.gamma", "<= 1"),
        ("train_expert:\n  ppo:\n    lam: 3\n", "train_expert.ppo.lam", "<= 1"),
        ("train_expert:\n  ppo:\n    desired_kl: -0.01\n", "train_expert.ppo.desired_kl", "> 0"),
        ("train_expert:\n  ppo:\n    learning_rate: 0\n", "train_expert.ppo.learning_rate", "> 0"),
        ("train_expert:\n  actor:\n    activation: swish\n", "train_expert.actor.activation", "silu"),
        ("dagger:\n  rounds: 3\n", "dagger.rounds", "dvc.yaml runs rounds 0-3"),
        ("dagger:\n  beta: [1.0, 0.0]\n", "dagger.beta", "one beta per round: 4 rounds, 2 values"),
        ("dagger:\n  beta: [1.5, 0.0, 0.0, 0.0]\n", "dagger.beta[0]", "<= 1"),
        ("data:\n  synthetic:\n    fps: 0.0\n", "data.synthetic.fps", "10..1000"),
        ("data:\n  synthetic:\n    clips_per_skill: {walk: 1.5}\n", "data.synthetic.clips_per_skill.walk", "integer"),
        ("env:\n  num_envs: 0\n", "env.num_envs", ">= 1"),
        ("env:\n  device: gpu\n", "env.device", "cuda:N"),
        ("env:\n  episode_length_s: 0\n", "env.episode_length_s", "> 0"),
    ],
)
def test_every_section_is_type_and_range_checked_at_load(tmp_path, text, key, problem):
    with pytest.raises(InputError) as info:
        load_config(write(tmp_path, "profile: smoke\n" + text))
    assert info.value.field == key
    assert problem in info.value.problem
    assert str(tmp_path / "params.yaml") in str(info.value)


def test_sections_are_typed_dataclasses_with_profile_values_resolved(tmp_path):
    text = (
        "profile: paper\nenv:\n  num_envs: {smoke: 2, paper: 64}\n"
        "retarget:\n  ik:\n    iterations: {smoke: 1, paper: 5}\n"
    )
    cfg = load_config(write(tmp_path, text))
    assert cfg.env.num_envs == 64 and cfg.retarget.ik.iterations == 5
    assert cfg.retarget.ik.foot_cost == RetargetConfig().foot_cost  # unset keys keep the library default


def test_env_section_in_both_profiles():
    smoke, paper = (load_config("params.yaml", overrides={"profile": p}).env for p in ("smoke", "paper"))
    assert (smoke.num_envs, smoke.device) == (2, "cpu")
    assert (paper.num_envs, paper.device) == (8192, "cuda:0")
    assert smoke.episode_length_s is None and paper.episode_length_s is None


def test_episode_length_comes_from_the_data_unless_set():
    assert EnvConfig().episode_length(36.4) == 36.4  # the longest stitched sequence, not a fixed 20 s
    assert EnvConfig(episode_length_s=20.0).episode_length(36.4) == 20.0
    with pytest.raises(InputError, match="episode_length_s"):
        EnvConfig().episode_length(0.0)


@pytest.mark.parametrize(
    "text, key",
    [
        ("profile: smoke\nstitch:\n  num_sequences: -1\n", "stitch.num_sequences"),
        ("profile: smoke\ndata:\n  test_fraction: 1.5\n", "data.test_fraction"),
        ("profile: smoke\nretarget:\n  ik:\n    fps: 0\n", "retarget.ik.fps"),
        ("profile: smoke\nretarget:\n  ik:\n    iterations: [3]\n", "retarget.ik.iterations"),
    ],
)
def test_params_command_reports_the_dotted_key(tmp_path, text, key):
    from typer.testing import CliRunner

    from uniexo.cli import app

    result = CliRunner().invoke(app, ["params", "--params", str(write(tmp_path, text))])
    assert result.exit_code == 2
    assert f"[{key}]" in result.output


def test_params_command_prints_the_typed_sections():
    import json

    from typer.testing import CliRunner

    from uniexo.cli import app

    result = CliRunner().invoke(app, ["params", "--profile", "paper"])
    assert result.exit_code == 0, result.output
    printed = json.loads(result.output)
    assert printed["env"]["num_envs"] == 8192 and printed["retarget"]["ik"]["fps"] == 100.0


def test_stitch_config_built_in_code_is_range_checked_too():
    from uniexo.sections.stitch import StitchConfig

    with pytest.raises(InputError) as info:
        StitchConfig(num_sequences=0)
    assert info.value.field == "num_sequences"
    with pytest.raises(InputError, match="half of stand_seconds"):
        StitchConfig(stand_seconds=0.5, blend_seconds=0.5)


def test_stitch_command_rejects_zero_sequences_before_reading(tmp_path):
    from typer.testing import CliRunner

    from uniexo.cli import app

    args = ["stitch", str(tmp_path / "absent.parquet"), "--out", str(tmp_path / "out"), "--sequences", "0"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2 and "[num_sequences]" in result.output


def test_a_key_written_twice_is_refused_as_dvc_refuses_it(tmp_path):
    with pytest.raises(InputError, match=r"duplicate key 'seed' \(line 3\)") as info:
        load_config(write(tmp_path, "profile: smoke\nseed: 0\nseed: 1\n"))
    assert str(tmp_path / "params.yaml") in str(info.value)


def test_resolved_params_are_the_whole_file_at_its_profile(tmp_path):
    from uniexo.config import resolved_params
    from uniexo.sections import SECTIONS

    p = tmp_path / "params.yaml"
    p.write_text("profile: paper\nenv:\n  num_envs: {smoke: 2, paper: 8192}\nseed: 1\n")
    assert resolved_params(p) == {"profile": "paper", "env": {"num_envs": 8192}, "seed": 1}
    assert set(resolved_params()) == {"profile", "seed", *SECTIONS}  # the real file, every section: what a report shows


@pytest.mark.parametrize(
    "text, problem",
    [
        ("profile: smoke\n1: 2\n", "key 1 is not a name (line 2)"),
        ("profile: smoke\nstitch:\n  seed_x: 1\n  7: 2\n", "key 7 is not a name (line 4)"),
        ("profile: smoke\n? [a, b]\n: 2\n", "key a sequence is not a name (line 2)"),
    ],
)
def test_a_key_that_is_not_a_name_is_one_line(tmp_path, text, problem):
    """Was: a TypeError from sorting str against int keys, or from hashing a list."""
    with pytest.raises(InputError, match=re.escape(problem)) as info:
        load_config(write(tmp_path, text))
    assert "\n" not in str(info.value)


def test_a_key_that_is_not_a_name_in_a_mapping_built_in_code_is_an_input_error():
    from uniexo.typed_config import build

    with pytest.raises(InputError, match="key 3 is not a name"):
        build(RetargetConfig, {"iterations": 3, 3: "x"}, where="here")


def test_the_controller_torque_limit_stays_within_the_devices_ceiling(tmp_path):
    with pytest.raises(InputError) as info:
        load_config(overrides={"predictor.controller.tau_max": 1e6}, sections=("predictor",))
    assert info.value.field == "predictor.controller.tau_max"
