"""Typed configuration: `params.yaml` loaded into dataclasses, one section per stage.

A value written as ``{smoke: A, paper: B}`` is resolved to the active profile's value (the
top-level ``profile`` key), so both scales live side by side in one file and
``dvc exp run -S profile=paper`` switches every stage at once. Every section, library configs
included, is built by the one loader `uniexo.typed_config.build`: unknown keys, wrong types and
out-of-range values are rejected at load with a message naming the dotted key. A new stage's
section is one field of `Config` (plus its block in params.yaml).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from uniexo.coadapt.config import CoadaptConfig
from uniexo.errors import InputError
from uniexo.learning.config import DaggerConfig
from uniexo.motion.retarget.config import RetargetConfig
from uniexo.motion.synthetic.config import SyntheticConfig
from uniexo.predictor.config import PredictorConfig
from uniexo.rl.config import TrainConfig
from uniexo.typed_config import PROFILES, bounds, build, check_ranges, resolve_profile, to_flat_dict

__all__ = [
    "PROFILES",
    "Config",
    "DataConfig",
    "EnvConfig",
    "RetargetStageConfig",
    "StitchConfig",
    "load_config",
    "resolve_profile",
    "to_flat_dict",
]

Profile = Literal["smoke", "fast", "paper"]
DEFAULT_PARAMS = Path("params.yaml")


# ---------------------------------------------------------------------------------------------
# Stage sections. Library modules own the configs of their algorithms; these compose them.
# ---------------------------------------------------------------------------------------------


@dataclass
class DataConfig:
    """Stage `data`: where clips come from and how they are split."""

    source: str = "synthetic"  # "synthetic" or a folder of real clips (BVH / SMPL .npz / MyoSkeleton .npz)
    manifest: str = "MANIFEST.tsv"  # skill labels for real data: a file inside `source` (columns file, skill)
    on_bad_clip: Literal["error", "skip"] = "error"
    test_fraction: float = field(default=0.1, metadata=bounds(gt=0, lt=1))  # every expert is evaluated on held-out
    validation_fraction: float = field(default=0.1, metadata=bounds(gt=0, lt=1))  # of the training clips, per skill
    synthetic: SyntheticConfig = field(default_factory=SyntheticConfig)


@dataclass
class RetargetStageConfig:
    """Stage `retarget`: IK settings and workers."""

    workers: int = field(default=2, metadata=bounds(ge=1))
    on_bad_clip: Literal["error", "skip"] = "error"
    ik: RetargetConfig = field(default_factory=RetargetConfig)


@dataclass
class StitchConfig:
    """Stage `stitch`: transition sequences through a standing pose (paper Sec. III-D)."""

    num_sequences: int = field(default=600, metadata=bounds(ge=1))
    clips_min: int = field(default=2, metadata=bounds(ge=2))  # a transition needs two clips
    clips_max: int = field(default=4, metadata=bounds(ge=2))
    stand_seconds: float = field(default=1.5, metadata=bounds(gt=0))
    blend_seconds: float = field(default=0.5, metadata=bounds(ge=0.01))
    max_junction_jump_m: float = field(default=0.01, metadata=bounds(gt=0))  # paper: pelvis continuous to within 1 cm

    def __post_init__(self) -> None:  # also built from the `uniexo stitch` flags, not only from params
        check_ranges(self, "stitch")
        self.validate()

    def validate(self) -> None:
        """The rules `motion.stitch` enforces, checked at load instead of after retargeting."""
        if self.clips_min > self.clips_max:
            raise InputError(
                "stitch", f"clips_min {self.clips_min} exceeds clips_max {self.clips_max}", field="clips_min"
            )
        if 2 * self.blend_seconds > self.stand_seconds:
            raise InputError(
                "stitch",
                f"must be at most half of stand_seconds ({self.stand_seconds}), got {self.blend_seconds}",
                field="blend_seconds",
            )


DAGGER_STAGE_ROUNDS = 4  # dvc.yaml's `dagger` foreach: [0, 1, 2, 3]
_DEVICE = re.compile(r"cpu|cuda(:\d+)?")


@dataclass
class EnvConfig:
    """The simulation every training stage shares (experts, DAgger, fine-tuning, rollouts)."""

    num_envs: int = field(default=8192, metadata=bounds(ge=1))
    device: str = "cuda:0"  # "cpu" (Warp's CPU device) or "cuda" / "cuda:N"
    episode_length_s: float | None = field(default=None, metadata=bounds(gt=0))  # None: from the data

    def validate(self) -> None:
        if not _DEVICE.fullmatch(self.device):
            raise InputError("env", f"expected cpu, cuda or cuda:N, got {self.device!r}", field="device")

    def episode_length(self, longest_motion_s: float) -> float:
        """The episode time limit: the set value, or (None) the longest clip or stitched sequence."""
        if self.episode_length_s is not None:
            return self.episode_length_s
        if not longest_motion_s > 0:
            raise InputError(
                "env",
                f"no motion to take the episode length from (longest {longest_motion_s} s)",
                field="episode_length_s",
            )
        return float(longest_motion_s)


@dataclass
class TrainExpertConfig(TrainConfig):
    """Stage `train_expert@<skill>`: PPO from scratch on one skill's training clips (paper Sec. III-A)."""

    eval_episodes_per_clip: int = field(default=1, metadata=bounds(ge=1))  # deterministic: 1 is enough


@dataclass
class DaggerStageConfig(DaggerConfig):
    """Stages `dagger@<r>`: DAgger rounds distilling the four experts into the unified policy (Sec. III-B)."""

    envs_per_skill: int = field(default=8192, metadata=bounds(ge=1))  # paper: 4 skills x 8192 envs x 30 steps
    latent_dim: int = field(default=32, metadata=bounds(ge=1))  # paper: z in R^32
    encoder_hidden_dims: tuple[int, ...] = (1024, 512)  # paper
    decoder_hidden_dims: tuple[int, ...] = (2048, 1536, 1024, 1024, 512, 512)  # paper: the expert's sizes
    student_std: Literal["experts", "initial"] = "experts"  # open: the std fine-tuning's PPO starts from

    def validate(self) -> None:
        if self.rounds != DAGGER_STAGE_ROUNDS:
            raise InputError("dagger", f"dvc.yaml runs rounds 0-{DAGGER_STAGE_ROUNDS - 1} (stages dagger@0..3, as the "
                             f"paper); got {self.rounds}: change dvc.yaml's dagger foreach list with it",
                             field="rounds")  # fmt: skip


@dataclass
class FinetuneConfig(TrainConfig):
    """Stage `finetune`: PPO on the unified set from the selected DAgger student (Sec. III-C). The actor is the
    student (its sizes come from `dagger`); `actor.*` here is unused, `critic.*` builds the fresh critic."""

    critic_warmup_iterations: int = field(default=0, metadata=bounds(ge=0))  # open: see params.yaml


@dataclass
class RecordRolloutsConfig:
    """Stage `record_rollouts`: the fine-tuned unified policy rolled out on every clip and transition sequence."""

    num_envs: int = field(default=1024, metadata=bounds(ge=1))  # envs per batch (more items run in later batches)
    max_seconds: float | None = field(default=None, metadata=bounds(gt=0))  # None: every item to its end
    min_swing_s: float = field(default=0.1, metadata=bounds(gt=0))  # a touchdown needs this long off the ground
    inverse_dynamics_rollouts: int = field(default=64, metadata=bounds(ge=0))  # rollouts compared with mj_inverse


@dataclass
class EvaluateConfig:
    """Stage `evaluate`: Tables II-III and the figures of the paper's Results from the pipeline's checkpoints."""

    num_envs: int = field(default=8192, metadata=bounds(ge=1))  # episodes run side by side (stages, pushes, clips)
    episodes_per_clip: int = field(default=1, metadata=bounds(ge=1))  # Table II: push-free, from frame 0
    push_episodes_per_clip: int = field(default=5, metadata=bounds(ge=1))  # per impulse: pushes come at random phases
    push_impulses_ns: tuple[float, ...] = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0)  # paper: 0-60 N s, 10 N s steps
    keyframes_per_clip: int = field(default=4, metadata=bounds(ge=1))  # rendered poses per skill
    render_size: int = field(default=320, metadata=bounds(ge=32))  # pixels per rendered view
    animation_seconds: float = field(default=4.0, metadata=bounds(ge=0))  # of the walk clip; 0: no animation
    lda_directions: int = field(default=3, metadata=bounds(ge=1))  # paper: three directions
    heldout_sequences: int = field(default=60, metadata=bounds(ge=0))  # stitched from the test clips (no-fall rate)

    def validate(self) -> None:
        if not self.push_impulses_ns or any(p < 0 for p in self.push_impulses_ns):
            raise InputError("evaluate", f"non-negative impulses expected, got {self.push_impulses_ns}",
                             field="push_impulses_ns")  # fmt: skip


@dataclass
class ExportConfig:
    """Stage `export`: the exoskeleton controller as the device bundle (ONNX + sidecar), parity-checked, registered."""

    controller: Literal["coadapt", "predictor"] = "coadapt"  # paper: the co-adapted controller goes on the device
    parity_windows: int = field(default=2000, metadata=bounds(ge=1))  # test-clip windows onnxruntime must match
    register: bool = True  # a new version in the MLflow model registry (a tracking failure is one warning)


@dataclass
class DeployConfig:
    """Stage `deploy`: pre-flash checks and the flash plan; with a host, the flash itself (as `make deploy`)."""

    host: str = ""  # the Pi; empty: plan and checks only, no network (CI). User and key: UNIEXO_PI_USER / _KEY
    port: int = field(default=22, metadata=bounds(ge=1, le=65535))
    device_config: str = ""  # a device.yaml to check and install on the Pi; empty: the one already there
    hil_seconds: float = field(default=10.0, metadata=bounds(ge=0))  # walk + run through the runtime loop; 0: none


@dataclass
class Config:
    """The whole of params.yaml: one field per section (a new stage adds one line here)."""

    profile: Profile = "smoke"
    seed: int = field(default=0, metadata=bounds(ge=0))  # numpy's seeds are non-negative
    data: DataConfig = field(default_factory=DataConfig)
    retarget: RetargetStageConfig = field(default_factory=RetargetStageConfig)
    stitch: StitchConfig = field(default_factory=StitchConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    train_expert: TrainExpertConfig = field(default_factory=TrainExpertConfig)
    dagger: DaggerStageConfig = field(default_factory=DaggerStageConfig)
    finetune: FinetuneConfig = field(default_factory=FinetuneConfig)
    record_rollouts: RecordRolloutsConfig = field(default_factory=RecordRolloutsConfig)
    predictor: PredictorConfig = field(default_factory=PredictorConfig)
    evaluate: EvaluateConfig = field(default_factory=EvaluateConfig)
    export: ExportConfig = field(default_factory=ExportConfig)
    deploy: DeployConfig = field(default_factory=DeployConfig)
    coadapt: CoadaptConfig = field(default_factory=CoadaptConfig)


# ---------------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------------


def load_config(path: str | Path = DEFAULT_PARAMS, overrides: dict[str, Any] | None = None) -> Config:
    """Read params.yaml (plus dotted-key overrides) into a Config, resolving profile values."""
    import yaml

    path = Path(path)
    if not path.exists():
        raise InputError(path, "params file not found (run from the repository root)")
    try:
        raw = yaml.load(path.read_text(), Loader=_unique_key_loader()) or {}
    except yaml.YAMLError as exc:
        raise InputError(path, f"not valid YAML: {exc}") from exc
    if not isinstance(raw, dict):
        raise InputError(path, "top level must be a mapping of sections")
    for key, value in (overrides or {}).items():
        set_dotted(raw, key, value)
    profile = raw.get("profile", "smoke")
    if profile not in PROFILES:
        raise InputError(path, f"must be one of {PROFILES}, got {profile!r}", field="profile")
    return build(Config, raw, profile=profile, where=str(path))


def _unique_key_loader():
    """PyYAML's safe loader refusing a key written twice in one mapping (YAML forbids it, DVC refuses it; PyYAML
    would keep the last silently)."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    def mapping(loader, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = loader.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (line {key_node.start_mark.line + 1})", key_node.start_mark
                )
            seen.add(key)
        return loader.construct_mapping(node, deep=deep)

    Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, mapping)
    return Loader


def set_dotted(raw: dict, dotted: str, value: Any) -> None:
    """Set `a.b.c` in a nested params mapping (the `dvc exp run -S` key form), making sections as needed."""
    node = raw
    parts = dotted.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value
