"""The Stage-1 fit: MSE between the per-leg output and the normalised 6 Hz moment, over both legs and all steps.

With randomization on, every epoch draws fresh variants of every training rollout from one seeded
generator (so a run is reproducible and no two epochs see the same inputs); the input normaliser of the
controller is fitted once, on the first epoch's windows, and saved with the weights. Evaluation reports,
per skill label, the MSE and R^2 of the normalised moment and the output's smoothness (mean |Delta M| per
step, within rollouts and legs).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from uniexo.policies.exo_controller import ExoController
from uniexo.predictor.config import PredictorConfig
from uniexo.predictor.dataset import WindowSet, window_set
from uniexo.predictor.rollouts import Rollout


@dataclass
class FitResult:
    model: ExoController
    history: list[dict] = field(default_factory=list)  # per epoch: epoch, loss, seconds


def fit(
    rollouts: list[Rollout],
    targets: list[np.ndarray],
    cfg: PredictorConfig,
    seed: int,
    on_epoch: Callable[[dict], None] | None = None,
) -> FitResult:
    """Train a fresh `ExoController` (`cfg.controller`: window, MLP, tau_max, filter) on the rollouts."""
    model_cfg = cfg.controller
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    gen = torch.Generator().manual_seed(seed)
    model = ExoController(model_cfg)
    randomization = cfg.randomization if cfg.domain_randomization else None
    fixed = None if randomization else window_set(rollouts, targets, model_cfg)
    device = torch.device(cfg.device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
    result = FitResult(model)
    t0 = time.perf_counter()
    for epoch in range(1, cfg.epochs + 1):
        ws = fixed if fixed is not None else window_set(rollouts, targets, model_cfg, randomization, rng)
        if epoch == 1:
            model.set_normalizer(ws.x)
            model.to(device)
        x = torch.as_tensor(ws.x, device=device)
        y = torch.as_tensor(ws.y, device=device)
        order = torch.randperm(len(ws), generator=gen).to(device)
        model.train()
        total = 0.0
        for b in range(0, len(ws), cfg.batch_size):
            idx = order[b : b + cfg.batch_size]
            loss = torch.mean((model(x[idx]) - y[idx]) ** 2)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        row = {"epoch": epoch, "loss": total / max(len(ws), 1), "seconds": time.perf_counter() - t0}
        result.history.append(row)
        if on_epoch is not None:
            on_epoch(row)
    model.cpu().eval()
    return result


@torch.no_grad()
def predict(model: ExoController, x: np.ndarray, batch: int = 65536) -> np.ndarray:
    """(N, 122) -> (N,) float64 output M on the CPU."""
    model = model.cpu().eval()
    out = [
        model(torch.as_tensor(x[i : i + batch], dtype=torch.float32)).double().numpy() for i in range(0, len(x), batch)
    ]
    return np.concatenate(out) if out else np.zeros(0)


def smoothness(pred: np.ndarray, ws: WindowSet) -> float:
    """Mean |M_t - M_{t-1}| over consecutive steps of the same rollout and leg (rows in `WindowSet` order)."""
    diffs = []
    for leg in (0, 1):
        sel = ws.leg == leg
        p, r = pred[sel], ws.rollout[sel]
        diffs.append(np.abs(np.diff(p))[r[1:] == r[:-1]])
    d = np.concatenate(diffs)
    return float(d.mean()) if len(d) else float("nan")


def scores(pred: np.ndarray, ws: WindowSet) -> dict[str, dict[str, float]]:
    """Per skill label (and "all"): rows, MSE and R^2 of the normalised moment."""
    out = {}
    for label in ["all", *sorted(set(ws.skill.tolist()))]:
        sel = np.ones(len(ws), bool) if label == "all" else ws.skill == label
        y, p = ws.y[sel].astype(np.float64), pred[sel]
        sse, sst = float(((y - p) ** 2).sum()), float(((y - y.mean()) ** 2).sum())
        out[label] = {"rows": int(sel.sum()), "mse": sse / len(y), "r2": 1.0 - sse / sst if sst > 0 else None}
    return out


def evaluate(
    model: ExoController, rollouts: list[Rollout], targets: list[np.ndarray], cfg: PredictorConfig, seed: int
) -> dict[str, dict]:
    """Scores and smoothness on clean inputs and on randomized ones (one seeded draw), plus the target's own
    smoothness for scale: {"clean": {...}, "randomized": {...}}."""
    out = {}
    mcfg = model.cfg
    for name, randomization in (("clean", None), ("randomized", cfg.randomization)):
        ws = window_set(rollouts, targets, mcfg, randomization, np.random.default_rng(seed))
        pred = predict(model, ws.x)
        out[name] = {
            "skills": scores(pred, ws),
            "smoothness": smoothness(pred, ws),
            "target_smoothness": smoothness(ws.y.astype(np.float64), ws),
        }
    return out
