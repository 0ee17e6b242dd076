"""The single-skill expert's actor and critic (paper Sec. III-A): MLPs with LayerNorm and SiLU.

rsl_rl's `MLPModel` brings what an rsl_rl model needs (observation-group routing, the empirical
observation normaliser saved in its state dict, the Gaussian head, ONNX/JIT export); only its MLP
is swapped for the paper's 2048-1536-1024-1024-512-512 Linear-LayerNorm-SiLU stack (sized as in
KINESIS). The stack ends in a cast to float32 so that, under bf16 autocast, the Gaussian's mean,
log-probabilities and PPO ratios are computed in full precision: 80 summed log-densities in bf16
would make the importance ratio noise.
"""

from __future__ import annotations

import torch
from rsl_rl.models import MLPModel
from rsl_rl.utils import resolve_nn_activation
from torch import nn

ACTIVATIONS = {
    "silu": "swish",
    "swish": "swish",
    "elu": "elu",
    "relu": "relu",
    "tanh": "tanh",
}  # rsl_rl calls SiLU swish


class Float32(nn.Module):
    """Casts to float32 (identity outside autocast)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.float()


def layer_norm_mlp(
    input_dim: int, output_dim: int, hidden_dims: tuple[int, ...], activation: str = "silu", layer_norm: bool = True
) -> nn.Sequential:
    """Linear -> [LayerNorm] -> activation per hidden layer, a linear output layer, then a float32 cast.

    The output layer is `[-2]`, where rsl_rl's distributions expect it (`init_mlp_weights`).
    """
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation {activation!r}: expected one of {sorted(ACTIVATIONS)}")
    layers: list[nn.Module] = []
    width = input_dim
    for h in hidden_dims:
        layers.append(nn.Linear(width, h))
        if layer_norm:
            layers.append(nn.LayerNorm(h))
        layers.append(resolve_nn_activation(ACTIVATIONS[activation]))
        width = h
    layers += [nn.Linear(width, output_dim), Float32()]
    return nn.Sequential(*layers)


class ExpertModel(MLPModel):
    """rsl_rl `MLPModel` whose MLP is `layer_norm_mlp` (actor: with a Gaussian head; critic: without)."""

    def __init__(
        self,
        obs,
        obs_groups,
        obs_set,
        output_dim,
        hidden_dims=(2048, 1536, 1024, 1024, 512, 512),
        activation: str = "silu",
        obs_normalization: bool = True,
        distribution_cfg: dict | None = None,
        layer_norm: bool = True,
    ) -> None:
        super().__init__(
            obs,
            obs_groups,
            obs_set,
            output_dim,
            hidden_dims=hidden_dims,
            activation="elu",
            obs_normalization=obs_normalization,
            distribution_cfg=distribution_cfg,
        )
        out = self.distribution.input_dim if self.distribution is not None else output_dim
        self.mlp = layer_norm_mlp(self._get_latent_dim(), out, tuple(hidden_dims), activation, layer_norm)
        if self.distribution is not None:
            self.distribution.init_mlp_weights(self.mlp)
