"""The per-leg exoskeleton controller pi_e (paper Sec. "Stage 1" / "Stage 2").

One 256-128 SiLU MLP maps a 300 ms window of hip kinematics (100 Hz, 30 samples) to a
normalised hip moment M; it is run once per leg with shared weights, each time with *that* leg
first, so symmetric gait gives symmetric torque. The command is tau_max * clip(M, -1, 1) through
a causal 6 Hz Butterworth low-pass. The window layout, normalisation and filter coefficients
defined here are exactly what the export writes into the bundle's sidecar and what the Pi
runtime (`deploy/`, which cannot import this module) rebuilds; tests check both sides agree.

Leg order everywhere: ("l", "r"). Window layout for one leg (122 = 4 * 30 + 2), oldest first:
    [angle_this(30), vel_this(30), angle_other(30), vel_other(30), mean|vel_this|, mean|vel_other|]
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from uniexo.errors import InputError
from uniexo.io import atomic_path, read_checkpoint
from uniexo.typed_config import bounds, build

LEGS = ("l", "r")
CHECKPOINT_FORMAT = "uniexo-exo-controller/1"
WINDOW_LAYOUT = "angle_this,vel_this,angle_other,vel_other,mean_abs_vel_this,mean_abs_vel_other"


TAU_MAX_CEILING_NM = 30.0  # the device runtime refuses any bundle above it (X8-25: 25 N*m peak)


@dataclass(frozen=True)
class ExoControllerConfig:
    """Shape and output mapping of pi_e; defaults are the paper's values."""

    window_s: float = field(default=0.3, metadata=bounds(gt=0))  # 300 ms history
    rate_hz: float = field(default=100.0, metadata=bounds(gt=0))  # control and logging rate
    hidden_dims: tuple[int, ...] = field(default=(256, 128), metadata=bounds(ge=1))
    activation: str = "silu"
    # N*m, training and hardware experiments; never above the Pi's ceiling (uniexo_pi.bundle.MAX_TAU_NM)
    tau_max: float = field(default=15.0, metadata=bounds(gt=0, le=TAU_MAX_CEILING_NM))
    lowpass_hz: float = 6.0  # command low-pass cutoff
    lowpass_order: int = field(default=2, metadata=bounds(ge=1))  # Butterworth order of the causal command filter

    @property
    def window_samples(self) -> int:
        return int(round(self.window_s * self.rate_hz))

    @property
    def input_dim(self) -> int:
        return 4 * self.window_samples + 2

    def validate(self, where: str = "exo controller config") -> None:
        if self.window_samples < 2:
            raise InputError(where, f"window of {self.window_samples} samples; need >= 2", field="window_s")
        if not 0.0 < self.lowpass_hz < self.rate_hz / 2:
            raise InputError(where, f"{self.lowpass_hz} Hz; expected in (0, {self.rate_hz / 2})", field="lowpass_hz")
        if not 0 < self.tau_max <= TAU_MAX_CEILING_NM:  # (also for a config built in code, not through `build`)
            raise InputError(where, f"{self.tau_max}; expected > 0 and <= {TAU_MAX_CEILING_NM:g} N*m", field="tau_max")
        if self.activation not in _ACTIVATIONS:
            raise InputError(where, f"{self.activation!r}; expected one of {sorted(_ACTIVATIONS)}", field="activation")


_ACTIVATIONS = {"silu": nn.SiLU, "elu": nn.ELU, "tanh": nn.Tanh, "relu": nn.ReLU}


class ExoController(nn.Module):
    """Per-leg MLP with its input normalisation as buffers (so a checkpoint carries it)."""

    def __init__(self, cfg: ExoControllerConfig = ExoControllerConfig()):
        super().__init__()
        cfg.validate()
        self.cfg = cfg
        dims = (cfg.input_dim, *cfg.hidden_dims)
        layers: list[nn.Module] = []
        for a, b in zip(dims[:-1], dims[1:]):
            layers += [nn.Linear(a, b), _ACTIVATIONS[cfg.activation]()]
        layers.append(nn.Linear(dims[-1], 1))
        self.mlp = nn.Sequential(*layers)
        self.register_buffer("obs_mean", torch.zeros(cfg.input_dim))
        self.register_buffer("obs_std", torch.ones(cfg.input_dim))

    def forward(self, window: torch.Tensor) -> torch.Tensor:
        """(..., 122) raw windows -> (...,) normalised moment M."""
        return self.mlp((window - self.obs_mean) / self.obs_std).squeeze(-1)

    def set_normalizer(self, windows: np.ndarray, min_std: float = 1e-3) -> None:
        """Fit mean/std on raw windows (N, 122); std floored so constant inputs stay finite."""
        w = np.asarray(windows, dtype=np.float64).reshape(-1, self.cfg.input_dim)
        self.obs_mean.copy_(torch.as_tensor(w.mean(0), dtype=torch.float32))
        self.obs_std.copy_(torch.as_tensor(np.maximum(w.std(0), min_std), dtype=torch.float32))


def build_windows(angle: np.ndarray, vel: np.ndarray, cfg: ExoControllerConfig = ExoControllerConfig()) -> np.ndarray:
    """Hip angle/velocity (T, 2) in (l, r) order -> windows (T - N + 1, 2, 122), row j = leg j first.

    Window k ends at sample k + N - 1 (the newest sample is last in each block).
    """
    angle = np.asarray(angle, dtype=np.float64)
    vel = np.asarray(vel, dtype=np.float64)
    n = cfg.window_samples
    if angle.shape != vel.shape or angle.ndim != 2 or angle.shape[1] != 2:
        raise InputError("build_windows", f"angle {angle.shape} / vel {vel.shape}; expected equal (T, 2)")
    if angle.shape[0] < n:
        raise InputError("build_windows", f"{angle.shape[0]} samples; need at least {n}")
    a = np.lib.stride_tricks.sliding_window_view(angle, n, axis=0)  # (K, 2, n)
    v = np.lib.stride_tricks.sliding_window_view(vel, n, axis=0)
    mav = np.abs(v).mean(-1)  # (K, 2)
    out = np.empty((a.shape[0], 2, cfg.input_dim))
    for j, o in ((0, 1), (1, 0)):
        out[:, j] = np.concatenate([a[:, j], v[:, j], a[:, o], v[:, o], mav[:, j : j + 1], mav[:, o : o + 1]], axis=1)
    return out


def butter_lowpass_sos(cfg: ExoControllerConfig = ExoControllerConfig()) -> np.ndarray:
    """Causal Butterworth low-pass of the command as second-order sections (n_sections, 6)."""
    from scipy.signal import butter  # lazy: scipy.signal (~1 s); the predictor section config imports this module

    return butter(cfg.lowpass_order, cfg.lowpass_hz, btype="low", fs=cfg.rate_hz, output="sos")


def commanded_torque(moment: np.ndarray, cfg: ExoControllerConfig = ExoControllerConfig()) -> np.ndarray:
    """tau_cmd = lowpass(tau_max * clip(M, -1, 1)) along axis 0, filter state starting at zero."""
    from scipy.signal import sosfilt  # lazy: as in butter_lowpass_sos

    tau = cfg.tau_max * np.clip(np.asarray(moment, dtype=np.float64), -1.0, 1.0)
    return sosfilt(butter_lowpass_sos(cfg), tau, axis=0)


@torch.no_grad()
def predict_moment(model: ExoController, windows: np.ndarray) -> np.ndarray:
    """Windows (..., 122) -> M (...) in float64 (the network itself runs in float32)."""
    x = torch.as_tensor(np.asarray(windows), dtype=torch.float32)
    return model(x).double().numpy()


@dataclass
class Checkpoint:
    model: ExoController
    config: ExoControllerConfig
    meta: dict[str, Any] = field(default_factory=dict)


def save_checkpoint(path: str | Path, model: ExoController, meta: dict[str, Any] | None = None) -> None:
    """The one checkpoint format every controller stage writes (predictor, co-adaptation)."""
    payload = {
        "format": CHECKPOINT_FORMAT,
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "config": asdict(model.cfg),
        "meta": dict(meta or {}),
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def load_checkpoint(path: str | Path) -> Checkpoint:
    path = Path(path)
    payload = read_checkpoint(path, "cpu", what="exo controller checkpoint")
    if not isinstance(payload, dict):
        raise InputError(path, f"checkpoint holds a {type(payload).__name__}; expected a dict")
    for key in ("state_dict", "config"):
        if key not in payload:
            raise InputError(path, "missing; expected the exo controller checkpoint format", field=key)
    cfg = build(ExoControllerConfig, payload["config"], where=str(path), prefix="config")
    model = ExoController(cfg)
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as exc:
        raise InputError(path, f"weights do not fit the config: {exc}", field="state_dict") from exc
    model.eval()
    return Checkpoint(model, cfg, dict(payload.get("meta") or {}))
