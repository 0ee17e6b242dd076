"""Typed configuration of PPO training, filled from params.yaml, turned into rsl_rl's train dict.

Paper values (Sec. III-A) are the defaults; what the paper leaves open carries a reason here and
in params.yaml.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Literal

from uniexo.errors import InputError
from uniexo.typed_config import bounds, check_ranges

GROUPS = ("proprio", "reference", "scan")  # the env's observation groups (uniexo.envs.layout.GROUPS)


@dataclass
class ModelConfig:
    """One network (actor or critic) of the expert actor-critic."""

    hidden_dims: tuple[int, ...] = (2048, 1536, 1024, 1024, 512, 512)  # paper, as KINESIS
    activation: Literal["silu", "elu", "relu", "tanh", "gelu", "leaky_relu"] = "silu"  # paper; rsl_rl's names
    layer_norm: bool = True  # paper
    obs_normalization: bool = True  # open: empirical normalisation, saved in the checkpoint
    obs_groups: tuple[str, ...] = GROUPS  # open: experts read the scan too (flat ground: 117 x pelvis height)


@dataclass
class PpoConfig:
    """rsl_rl PPO hyper-parameters (paper Sec. III-A; entries marked open are ours)."""

    num_learning_epochs: int = field(default=10, metadata=bounds(ge=1))
    num_mini_batches: int = field(default=4, metadata=bounds(ge=1))
    learning_rate: float = field(default=5.0e-5, metadata=bounds(gt=0))  # 0 would silently become 1e-5
    schedule: Literal["adaptive", "fixed"] = "adaptive"
    desired_kl: float = field(default=0.01, metadata=bounds(gt=0))
    gamma: float = field(default=0.99, metadata=bounds(gt=0, le=1))
    lam: float = field(default=0.95, metadata=bounds(ge=0, le=1))
    clip_param: float = field(default=0.2, metadata=bounds(gt=0))
    entropy_coef: float = field(default=0.0, metadata=bounds(ge=0))
    value_loss_coef: float = field(default=1.0, metadata=bounds(gt=0))  # open: rsl_rl's default
    max_grad_norm: float = field(default=1.0, metadata=bounds(gt=0))  # open: rsl_rl's default
    use_clipped_value_loss: bool = True  # open: rsl_rl's default
    normalize_advantage_per_mini_batch: bool = False


@dataclass
class TrainConfig:
    """A PPO training run: sizes, schedule, precision and the two networks."""

    num_steps_per_env: int = field(default=50, metadata=bounds(ge=1))  # paper: 8192 envs x 50 steps per iteration
    iterations: int = field(default=10000, metadata=bounds(ge=1))  # paper: 2.9-4.9e9 steps = 7k-12k iterations
    save_interval: int = field(default=100, metadata=bounds(ge=1))  # iterations between checkpoints (and at the end)
    resume: bool = False  # continue from the last checkpoint of an interrupted run
    max_minutes: float | None = field(default=None, metadata=bounds(gt=0))  # wall-clock budget; None: none
    init_std: float = field(default=0.3, metadata=bounds(gt=0))  # open: excitations in [0, 1]; std 1 saturates them
    # TF32 matmuls on a GPU (no effect on a CPU): bf16 autocast lowered the smoke curve (params.yaml); bf16 = autocast
    # matmuls, fp32 heads and losses
    precision: Literal["fp32", "tf32", "bf16"] = "tf32"
    fused_optimizer: bool = True  # torch's fused Adam, on CUDA only (a CPU run keeps the plain one)
    # torch.compile of the actor's and critic's layer stacks (LayerNorm + SiLU fused), in place so checkpoints keep
    # their keys; off until a GPU run shows its compile time pays back within a stage's budget
    compile: bool = False
    actor: ModelConfig = field(default_factory=ModelConfig)
    critic: ModelConfig = field(default_factory=ModelConfig)  # open: same inputs as the actor (no privileged state)
    ppo: PpoConfig = field(default_factory=PpoConfig)

    def validate(self, where: str = "train config") -> "TrainConfig":
        check_ranges(self, where)  # the declared bounds, also for a config built in code
        check_ranges(self.ppo, where, prefix="ppo")
        for name, model in (("actor", self.actor), ("critic", self.critic)):
            unknown = sorted(set(model.obs_groups) - set(GROUPS))
            if unknown or not model.obs_groups:
                raise InputError(
                    where,
                    f"observation groups {list(model.obs_groups)}: expected a non-empty subset of {list(GROUPS)}",
                    field=f"{name}.obs_groups",
                )
            if not model.hidden_dims or min(model.hidden_dims) < 1:
                raise InputError(
                    where, f"hidden_dims must be positive, got {model.hidden_dims}", field=f"{name}.hidden_dims"
                )
        return self


MODEL_CLASS = "uniexo.policies.expert:ExpertModel"


def rsl_rl_train_cfg(cfg: TrainConfig, seed: int) -> dict:
    """The train dict rsl_rl's `PPO.construct_algorithm` reads (it pops keys: build a new one per call)."""

    def model(m: ModelConfig, distribution: dict | None) -> dict:
        d = {
            "class_name": MODEL_CLASS,
            "hidden_dims": tuple(m.hidden_dims),
            "activation": m.activation,
            "obs_normalization": m.obs_normalization,
            "layer_norm": m.layer_norm,
        }
        if distribution is not None:
            d["distribution_cfg"] = distribution
        return d

    return {
        "seed": seed,
        "num_steps_per_env": cfg.num_steps_per_env,
        "save_interval": cfg.save_interval,
        "obs_groups": {"actor": list(cfg.actor.obs_groups), "critic": list(cfg.critic.obs_groups)},
        "actor": model(
            cfg.actor, {"class_name": "GaussianDistribution", "init_std": cfg.init_std, "std_type": "scalar"}
        ),
        "critic": model(cfg.critic, None),
        "algorithm": {"class_name": "PPO", "rnd_cfg": None, "symmetry_cfg": None, **asdict(cfg.ppo)},
        "multi_gpu": None,
        "check_for_nan": True,
    }
