"""The unified human policy of Eq. 6 (paper Sec. II-D): encoder -> skill latent z -> decoder.

    z_t ~ enc(o_ref_t, z_{t-1}) = N(mu_t, diag(std_t^2)),    a_t = dec(o_prop_t, o_scan_t, z_t)

The encoder is a 1024-512 LayerNorm-SiLU MLP (the expert's `layer_norm_mlp`) whose 64 outputs are
the mean and the std of a Gaussian over z in R^32; the decoder has the expert's layer sizes and
rsl_rl's Gaussian action head over the 80 excitations. Choices the paper leaves open:

- std = softplus(raw) + `min_latent_std`: positive, grows linearly rather than exponentially in the
  raw output (no overflow early in training), and the floor keeps the KL of Eq. 7 finite.
- The latent is carried per env across steps and reset to ZEROS at episode start (only the done
  envs: `reset(dones)`), the same value the DAgger sequences start from (`uniexo.learning.distill`).
- z is sampled (reparameterised, mu + std * eps) when the output is stochastic (PPO acting and
  updates, DAgger training) and is its mean when deterministic (evaluation, export); with
  `sample_latent=False` it is always the mean. With sampling, a PPO update re-draws the latents of the
  replayed trajectories, so its importance ratios carry that noise; `sample_latent=False` replays
  the rollout's action distribution exactly (tested).

- `freeze_obs_normalization`: the normaliser stops learning (rsl_rl's `EmpiricalNormalization(until=...)`,
  with until = 0), for PPO from a pretrained policy. rsl_rl updates it after every rollout step, so the update
  replays the rollout with a normaliser the actions were not drawn under: from a checkpoint whose normaliser has
  seen ~1e3 samples, the first update's importance ratios start at 0.7-1.2 instead of 1 (smoke env), a policy
  change no gradient step made and the clip cannot bound. Frozen, the replay is exact.

It is an rsl_rl model the recurrent way (`is_recurrent`, hidden state = z_{t-1} of shape
[1, num_envs, latent_dim], as a one-layer GRU's), so rsl_rl's `RolloutStorage` records z_{t-1} per step
and its recurrent mini-batches replay each trajectory from the latent it started with. One empirical
normaliser (saved in the state dict) covers the encoder groups followed by the decoder groups; z itself
is not normalised. The module knows the observation groups only by name (`obs_groups`), never the env.
"""

from __future__ import annotations

import copy
import warnings
from pathlib import Path
from typing import NamedTuple

import torch
import torch.nn.functional as F
from rsl_rl.models import MLPModel
from rsl_rl.utils import unpad_trajectories
from torch import nn

from uniexo.io import atomic_path
from uniexo.policies.expert import layer_norm_mlp

LATENT_DIM = 32  # paper: z in R^32
ENCODER_HIDDEN = (1024, 512)  # paper
DECODER_HIDDEN = (2048, 1536, 1024, 1024, 512, 512)  # paper: the expert's layer sizes
ONNX_OPSET = 17


class LatentRollout(NamedTuple):
    """One unroll over time-major sequences [T, B, ...]: what Eq. 7 needs."""

    actions: torch.Tensor  # decoder output (the action mean) [T, B, A]
    mu: torch.Tensor  # encoder mean [T, B, Z]
    std: torch.Tensor  # encoder std [T, B, Z]
    z: torch.Tensor  # the latent fed to the decoder [T, B, Z]
    z_prev: torch.Tensor  # the latent fed to the encoder (zeros after a done) [T, B, Z]


class UnifiedModel(MLPModel):
    """Encoder-latent-decoder actor of Eq. 6 with rsl_rl's model interface (usable as PPO's actor)."""

    is_recurrent: bool = True

    def __init__(
        self,
        obs,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        encoder_groups: tuple[str, ...] | list[str] = ("reference",),
        decoder_groups: tuple[str, ...] | list[str] = ("proprio", "scan"),
        latent_dim: int = LATENT_DIM,
        encoder_hidden_dims: tuple[int, ...] | list[int] = ENCODER_HIDDEN,
        hidden_dims: tuple[int, ...] | list[int] = DECODER_HIDDEN,
        activation: str = "silu",
        layer_norm: bool = True,
        obs_normalization: bool = True,
        distribution_cfg: dict | None = None,
        init_std: float = 1.0,
        sample_latent: bool = True,
        min_latent_std: float = 1e-4,
        freeze_obs_normalization: bool = False,
    ) -> None:
        """`hidden_dims` are the decoder's (named as rsl_rl's models name theirs); `init_std` is the action
        std when `distribution_cfg` is None (rsl_rl's scalar Gaussian)."""
        # set before MLPModel.__init__, which calls _get_obs_dim (as rsl_rl's RNNModel sets latent_dim)
        self.encoder_groups, self.decoder_groups = list(encoder_groups), list(decoder_groups)
        self.latent_dim = int(latent_dim)
        if distribution_cfg is None:
            distribution_cfg = {"class_name": "GaussianDistribution", "init_std": init_std, "std_type": "scalar"}
        # a 1-unit placeholder MLP (rsl_rl builds one), replaced by the encoder and decoder below
        super().__init__(
            obs,
            obs_groups,
            obs_set,
            output_dim,
            hidden_dims=(1,),
            obs_normalization=obs_normalization,
            distribution_cfg=dict(distribution_cfg),
        )
        del self.mlp
        if self.distribution is None:
            raise ValueError("UnifiedModel needs an action distribution (distribution_cfg)")
        if not min_latent_std > 0:
            raise ValueError(f"min_latent_std must be > 0, got {min_latent_std}")
        self.sample_latent = bool(sample_latent)
        self.min_latent_std = float(min_latent_std)
        self.encoder_dim = sum(self.group_dims[g] for g in self.encoder_groups)
        self.decoder_dim = sum(self.group_dims[g] for g in self.decoder_groups)
        self.encoder = layer_norm_mlp(
            self.encoder_dim + self.latent_dim, 2 * self.latent_dim, tuple(encoder_hidden_dims), activation, layer_norm
        )
        self.decoder = layer_norm_mlp(
            self.decoder_dim + self.latent_dim, self.distribution.input_dim, tuple(hidden_dims), activation, layer_norm
        )
        self.distribution.init_mlp_weights(self.decoder)
        self.freeze_obs_normalization = bool(freeze_obs_normalization)
        if self.freeze_obs_normalization and obs_normalization:
            self.obs_normalizer.until = 0  # rsl_rl: learns while count < until, i.e. never
        self._z: torch.Tensor | None = None  # z_{t-1} per env, [1, num_envs, latent_dim]; None = zeros

    # --- observation routing ---------------------------------------------------------------------------------

    def _get_obs_dim(self, obs, obs_groups: dict[str, list[str]], obs_set: str) -> tuple[list[str], int]:
        """The encoder groups then the decoder groups; each must be in `obs_groups[obs_set]` and 1-D."""
        active = list(obs_groups[obs_set])
        groups = [*self.encoder_groups, *self.decoder_groups]
        if not self.encoder_groups or not self.decoder_groups:
            raise ValueError(
                f"encoder and decoder need at least one group each, got {self.encoder_groups} / {self.decoder_groups}"
            )
        if len(set(groups)) != len(groups):
            raise ValueError(f"encoder groups {self.encoder_groups} and decoder groups {self.decoder_groups} overlap")
        missing = [g for g in groups if g not in active]
        unused = [g for g in active if g not in groups]
        if missing or unused:
            raise ValueError(
                f"obs_groups[{obs_set!r}] = {active} must be exactly the encoder groups {self.encoder_groups} "
                f"and decoder groups {self.decoder_groups} (missing {missing}, unused {unused})"
            )
        self.group_dims = {}
        for g in groups:
            if g not in obs.keys():
                raise ValueError(f"observation group {g!r} is not in the observations ({sorted(obs.keys())})")
            if len(obs[g].shape) != 2:
                raise ValueError(f"observation group {g!r} must be 1-D per env, got shape {tuple(obs[g].shape)}")
            self.group_dims[g] = int(obs[g].shape[-1])
        return groups, sum(self.group_dims.values())

    def _get_latent_dim(self) -> int:
        return self.obs_dim

    def split_inputs(self, obs) -> tuple[torch.Tensor, torch.Tensor]:
        """Normalised (encoder input, decoder input) without z; any leading dims ([N] or [T, B])."""
        x = self.obs_normalizer(torch.cat([obs[g] for g in self.obs_groups], dim=-1))
        return x[..., : self.encoder_dim], x[..., self.encoder_dim :]

    # --- the step of Eq. 6 --------------------------------------------------------------------------------

    def latent_step(
        self, enc_x: torch.Tensor, dec_x: torch.Tensor, z_prev: torch.Tensor, sample: bool
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """(action mean, mu, std, z) of one step from normalised inputs and z_{t-1}."""
        h = self.encoder(torch.cat([enc_x, z_prev.to(enc_x.dtype)], dim=-1))
        mu, raw = h.split(self.latent_dim, dim=-1)
        std = F.softplus(raw) + self.min_latent_std
        z = mu + std * torch.randn_like(std) if sample else mu
        return self.decoder(torch.cat([dec_x, z.to(dec_x.dtype)], dim=-1)), mu, std, z

    def unroll(
        self,
        obs,
        dones: torch.Tensor | None = None,
        z0: torch.Tensor | None = None,
        sample: bool | None = None,
    ) -> LatentRollout:
        """Run time-major sequences (`obs[g]`: [T, B, D]) carrying z from `z0` ([B, Z]; None: zeros).

        `dones[t]` (shape [T, B]) marks an episode ending after step t: z is reset to zeros before step t + 1.
        `sample` None: sample z when `sample_latent` and the model is in training mode.
        """
        sample = (self.sample_latent and self.training) if sample is None else sample
        enc_x, dec_x = self.split_inputs(obs)
        steps, batch = enc_x.shape[:2]
        z_prev = enc_x.new_zeros(batch, self.latent_dim, dtype=torch.float32) if z0 is None else z0
        out: list[tuple[torch.Tensor, ...]] = []
        for t in range(steps):
            if t > 0 and dones is not None:
                z_prev = z_prev.masked_fill(dones[t - 1].reshape(batch, 1).bool(), 0.0)
            action, mu, std, z = self.latent_step(enc_x[t], dec_x[t], z_prev, sample)
            out.append((action, mu, std, z, z_prev))
            z_prev = z
        return LatentRollout(*(torch.stack(x) for x in zip(*out, strict=True)))

    # --- rsl_rl model interface ----------------------------------------------------------------------------

    def forward(self, obs, masks: torch.Tensor | None = None, hidden_state=None, stochastic_output: bool = False):
        """Rollout (no masks): one step per env, z carried in the hidden state. Update (masks): rsl_rl's padded
        trajectories [T, B], each run from its saved z_{t-1} (`hidden_state`), then unpadded."""
        sample = self.sample_latent and stochastic_output
        if masks is None:
            enc_x, dec_x = self.split_inputs(obs)
            n = enc_x.shape[0]
            if self._z is None:
                z_prev = enc_x.new_zeros(n, self.latent_dim, dtype=torch.float32)
            elif self._z.shape[1] != n:
                raise ValueError(f"latent carried for {self._z.shape[1]} envs, got {n}: call reset() first")
            else:
                z_prev = self._z[0]
            mean, _, _, z = self.latent_step(enc_x, dec_x, z_prev, sample)
            self._z = z.unsqueeze(0)
        else:
            if hidden_state is None:
                raise ValueError("hidden states (z_{t-1} at each trajectory start) not passed during the update")
            z0 = hidden_state[0] if isinstance(hidden_state, (tuple, list)) else hidden_state
            mean = unpad_trajectories(self.unroll(obs, z0=z0[0], sample=sample).actions, masks)
        if stochastic_output:
            self.distribution.update(mean)
            return self.distribution.sample()
        return self.distribution.deterministic_output(mean)

    def reset(self, dones: torch.Tensor | None = None, hidden_state=None) -> None:
        """No dones: set the latent to `hidden_state` (None: zeros). Dones: zero the latent of the done envs only."""
        if dones is None:
            self._z = hidden_state
        elif hidden_state is not None:
            raise NotImplementedError("resetting done envs to a given latent is not implemented (zeros only)")
        elif self._z is not None:
            done = dones.reshape(1, -1, 1).to(device=self._z.device, dtype=torch.bool)
            self._z = self._z.masked_fill(done, 0.0)

    def get_hidden_state(self) -> torch.Tensor | None:
        """z_{t-1} per env, [1, num_envs, latent_dim] (None before the first step: zeros)."""
        return self._z

    def detach_hidden_state(self, dones: torch.Tensor | None = None) -> None:
        """Cut the latent's graph (all envs, or the done ones) for truncated backpropagation."""
        if self._z is None:
            return
        if dones is None:
            self._z = self._z.detach()
        else:
            done = dones.reshape(1, -1, 1).to(device=self._z.device, dtype=torch.bool)
            self._z = torch.where(done, self._z.detach(), self._z)

    def as_jit(self) -> nn.Module:
        raise NotImplementedError("UnifiedModel exports to ONNX (as_onnx), with the latent as input and output")

    def as_onnx(self, verbose: bool = False) -> nn.Module:
        """Deterministic export: inputs = each observation group by name + `z_prev`; outputs `actions`, `z`."""
        return _OnnxUnifiedModel(self, verbose)


class _OnnxUnifiedModel(nn.Module):
    """One deterministic step of Eq. 6 (z = mu), with the latent an explicit input and output."""

    is_recurrent: bool = True

    def __init__(self, model: UnifiedModel, verbose: bool = False) -> None:
        super().__init__()
        self.verbose = verbose
        self.obs_normalizer = copy.deepcopy(model.obs_normalizer).cpu()
        self.encoder = copy.deepcopy(model.encoder).cpu()
        self.decoder = copy.deepcopy(model.decoder).cpu()
        self.deterministic_output = model.distribution.as_deterministic_output_module()
        self.groups = list(model.obs_groups)
        self.group_dims = dict(model.group_dims)
        self.encoder_dim, self.latent_dim = model.encoder_dim, model.latent_dim
        self.min_latent_std = model.min_latent_std

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        *groups, z_prev = inputs
        x = self.obs_normalizer(torch.cat(groups, dim=-1))
        mu = self.encoder(torch.cat([x[..., : self.encoder_dim], z_prev], dim=-1))[..., : self.latent_dim]
        out = self.decoder(torch.cat([x[..., self.encoder_dim :], mu], dim=-1))
        return self.deterministic_output(out), mu

    def get_dummy_inputs(self) -> tuple[torch.Tensor, ...]:
        return (*(torch.zeros(1, self.group_dims[g]) for g in self.groups), torch.zeros(1, self.latent_dim))

    @property
    def input_names(self) -> list[str]:
        return [*self.groups, "z_prev"]

    @property
    def output_names(self) -> list[str]:
        return ["actions", "z"]

    @property
    def dynamic_axes(self) -> dict[str, dict[int, str]]:
        return {name: {0: "batch"} for name in self.input_names + self.output_names}


def export_onnx(model: UnifiedModel, path: str | Path, opset: int = ONNX_OPSET) -> Path:
    """Write the deterministic step (`as_onnx`) to `path` atomically, batch size dynamic."""
    onnx_model = model.as_onnx().eval()
    path = Path(path)
    with atomic_path(path) as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            onnx_model,
            onnx_model.get_dummy_inputs(),
            str(tmp),
            input_names=onnx_model.input_names,
            output_names=onnx_model.output_names,
            dynamic_axes=onnx_model.dynamic_axes,
            opset_version=opset,
            dynamo=False,
        )
    return path
