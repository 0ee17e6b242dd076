"""The co-adaptation stage's settings: PPO (the experts' hyper-parameters), the exo-on task and the two actors.

Paper (Sec. "Stage 2"): 2048 envs, tau_max 15 N m, Eq. 9's weights; PPO as for the human policy.
Open, with a reason each in params.yaml: the iteration count, the exo exploration std, whether r_root
stays on, the critic's start, the omega scale, which torque the smoothness term differences.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import ClassVar

from uniexo.envs.exo.config import ExoTaskConfig
from uniexo.errors import InputError
from uniexo.rl.config import GROUPS, ModelConfig, TrainConfig
from uniexo.typed_config import bounds

EXO_GROUPS = ("exo", "exo_state")  # the exo-on task's extra observation groups (envs.exo.env_cfg)
CRITIC_GROUPS = GROUPS + EXO_GROUPS


@dataclass
class CoadaptConfig(TrainConfig):
    """Stage `coadapt`: PPO over both actors with one critic. `actor.*` is unused (the actors come from the
    fine-tuned policy and the predictor); `critic.*` builds the shared critic."""

    UNUSED_FIELDS: ClassVar[tuple[str, ...]] = ("actor",)  # not in params.yaml: the actors come from earlier stages

    num_envs: int = field(default=2048, metadata=bounds(ge=1))  # paper: 2048 envs for co-adaptation
    exo_init_std: float = field(default=0.2, metadata=bounds(gt=0))  # open: see params.yaml
    iterations: int = field(default=2000, metadata=bounds(ge=1))  # open: see params.yaml
    critic_warmup_iterations: int = field(default=50, metadata=bounds(ge=0))  # open: see params.yaml
    root_velocity_reward: bool = True  # open: the human keeps Eq. 4 as it was fine-tuned with
    exo: ExoTaskConfig = field(default_factory=ExoTaskConfig)
    critic: ModelConfig = field(default_factory=lambda: ModelConfig(obs_groups=CRITIC_GROUPS))

    def validate(self, where: str = "coadapt") -> "CoadaptConfig":
        unknown = sorted(set(self.critic.obs_groups) - set(CRITIC_GROUPS))
        if unknown or not self.critic.obs_groups:
            raise InputError(
                where,
                f"observation groups {list(self.critic.obs_groups)}: expected a non-empty subset "
                f"of {list(CRITIC_GROUPS)}",
                field="critic.obs_groups",
            )
        # the base checks, with the critic's groups those the base knows (the actor's are not used here)

        TrainConfig.validate(replace(self, critic=replace(self.critic, obs_groups=GROUPS)), where)
        self.exo.validate(f"{where}.exo")
        return self
