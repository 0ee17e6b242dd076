"""Export an exo-controller checkpoint to a device bundle (ONNX + sidecar + parity data + manifest).

The sidecar carries everything the Pi rebuilds around the network: window layout, input
normalisation, tau_max and the command low-pass as second-order sections (designed here with
scipy, so training and device share the numbers). Parity (onnxruntime vs torch on recorded
windows, max abs error <= 1e-5) runs inside the export and fails it; the windows and the torch
outputs ship in the bundle so the Pi can repeat the check on its own onnxruntime. The layout of
the manifest and the bundle hash must match `uniexo_pi.bundle` (tests check they verify there).
"""

from __future__ import annotations

import json
import logging
import warnings
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort
import torch

from uniexo.errors import InputError
from uniexo.export.hil import hip_kinematics_from_motion
from uniexo.io import atomic_path
from uniexo.policies.exo_controller import (
    LEGS,
    WINDOW_LAYOUT,
    ExoController,
    ExoControllerConfig,
    build_windows,
    butter_lowpass_sos,
    load_checkpoint,
    predict_moment,
)
from uniexo.provenance import git_state as state

# The bundle format belongs to the runtime that reads it (deploy/): one definition of the
# format, the file hashes and the bundle hash for both sides.
from uniexo_pi.bundle import BUNDLE_FORMAT, bundle_hash, sha256_file, sums_text

log = logging.getLogger(__name__)

PARITY_TOLERANCE = 1e-5  # max abs error on M, onnxruntime vs torch (issue 4)
ONNX_INPUT, ONNX_OUTPUT, OPSET = "window", "moment", 17


def git_state(repo: Path | None = None) -> dict[str, Any]:
    """The commit the bundle came from (`uniexo.provenance`: the pipeline's own outputs do not count as dirty)."""
    return state(repo or Path(__file__).resolve().parents[3])


def synthetic_parity_windows(model: ExoController, n_per_speed: int = 64, seed: int = 0) -> np.ndarray:
    """Gait-like windows (walk to run cadences, standing) when no recorded kinematics are given."""
    cfg = model.cfg
    rng = np.random.default_rng(seed)
    out = []
    for f, amp in ((0.0, 0.0), (0.8, 0.35), (1.0, 0.45), (1.4, 0.6)):
        T = n_per_speed + cfg.window_samples - 1
        t = np.arange(T) / cfg.rate_hz + rng.uniform(0, 1)
        w = 2 * np.pi * f
        angle = np.stack([amp * np.sin(w * t), amp * np.sin(w * t + np.pi)], 1) + 0.1 + rng.normal(0, 0.01, (T, 2))
        vel = np.stack([amp * w * np.cos(w * t), amp * w * np.cos(w * t + np.pi)], 1) + rng.normal(0, 0.05, (T, 2))
        out.append(build_windows(angle, vel, cfg).reshape(-1, cfg.input_dim))
    return np.concatenate(out)


def export_onnx(model: ExoController, path: Path) -> None:
    """The MLP alone (normalised 122 -> M); the normalisation travels in the sidecar."""
    mlp = _MlpOnly(model).eval()
    dummy = torch.zeros(2, model.cfg.input_dim)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            mlp,
            (dummy,),
            str(path),
            input_names=[ONNX_INPUT],
            output_names=[ONNX_OUTPUT],
            dynamic_axes={ONNX_INPUT: {0: "batch"}, ONNX_OUTPUT: {0: "batch"}},
            opset_version=OPSET,
            dynamo=False,
        )


class _MlpOnly(torch.nn.Module):
    def __init__(self, model: ExoController):
        super().__init__()
        self.mlp = model.mlp

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.mlp(x).squeeze(-1)


def onnx_moments(onnx_path: Path, windows: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """What the device computes: float32 normalisation with the sidecar's numbers, then onnxruntime."""
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    x = (windows.astype(np.float32) - mean.astype(np.float32)) / std.astype(np.float32)
    return np.asarray(sess.run([ONNX_OUTPUT], {ONNX_INPUT: x})[0], dtype=np.float64)


def build_sidecar(model: ExoController) -> dict[str, Any]:
    cfg = model.cfg
    return {
        "format": BUNDLE_FORMAT,
        "onnx": {"file": "policy.onnx", "input": ONNX_INPUT, "output": ONNX_OUTPUT, "opset": OPSET},
        "window": {
            "rate_hz": cfg.rate_hz,
            "samples": cfg.window_samples,
            "input_dim": cfg.input_dim,
            "legs": list(LEGS),
            "layout": WINDOW_LAYOUT,
            "order": "oldest_first",
        },
        "normalization": {"mean": model.obs_mean.tolist(), "std": model.obs_std.tolist()},
        "output": {"tau_max": cfg.tau_max, "clip": 1.0, "mapping": "tau = tau_max * clip(M, -1, 1) -> lowpass"},
        "filter": {
            "type": "butterworth",
            "order": cfg.lowpass_order,
            "cutoff_hz": cfg.lowpass_hz,
            "fs_hz": cfg.rate_hz,
            "causal": True,
            "sos": butter_lowpass_sos(cfg).tolist(),
        },
        "controller_config": asdict(cfg),
    }


def export_bundle(
    checkpoint: str | Path,
    out: str | Path,
    *,
    windows: np.ndarray | None = None,
    source_run_ids: list[str] | None = None,
    tolerance: float = PARITY_TOLERANCE,
) -> dict[str, Any]:
    """Write a bundle directory at `out` (atomically) and return its manifest.

    `windows` (N, 122): recorded network inputs for the parity check (e.g. from rollouts or the
    retargeted motions via `windows_from_motion`); synthetic gait windows when None.
    """
    checkpoint = Path(checkpoint)
    ck = load_checkpoint(checkpoint)
    model = ck.model.eval()
    if windows is None:
        windows = synthetic_parity_windows(model)
    windows = np.asarray(windows, dtype=np.float32).reshape(-1, model.cfg.input_dim)
    if not np.all(np.isfinite(windows)) or len(windows) == 0:
        raise InputError(
            "parity windows",
            f"{len(windows)} windows, finite={bool(np.all(np.isfinite(windows)))}; need some, all finite",
        )
    sidecar = build_sidecar(model)
    run_ids = sorted({*(source_run_ids or []), *([ck.meta["mlflow_run_id"]] if ck.meta.get("mlflow_run_id") else [])})
    with atomic_path(out) as tmp:
        tmp.mkdir()
        export_onnx(model, tmp / "policy.onnx")
        expected = predict_moment(model, windows)
        got = onnx_moments(tmp / "policy.onnx", windows, model.obs_mean.numpy(), model.obs_std.numpy())
        err = float(np.max(np.abs(got - expected)))
        log.info(
            "export parity: onnxruntime vs torch on %d windows, max abs err %.3g (tolerance %.1g)",
            len(windows),
            err,
            tolerance,
        )
        if not err <= tolerance:
            raise InputError(
                checkpoint, f"ONNX parity failed: max abs error {err:.3g} > {tolerance:g} on {len(windows)} windows"
            )
        np.save(tmp / "parity_windows.npy", windows)
        np.save(tmp / "parity_moments.npy", expected)
        sidecar["parity"] = {
            "windows_file": "parity_windows.npy",
            "moments_file": "parity_moments.npy",
            "tolerance": tolerance,
            "n_windows": len(windows),
            "max_abs_err": err,
        }
        (tmp / "sidecar.json").write_text(json.dumps(sidecar, indent=2, sort_keys=True) + "\n")
        files = {p.name: sha256_file(p) for p in sorted(tmp.iterdir())}
        (tmp / "SHA256SUMS").write_text(sums_text(files))
        manifest = {
            "format": BUNDLE_FORMAT,
            "files": files,
            "bundle_sha256": bundle_hash(files),
            **git_state(),
            "source": {
                "checkpoint": checkpoint.name,
                "checkpoint_sha256": sha256_file(checkpoint),
                "run_ids": run_ids,
                "meta": {k: v for k, v in ck.meta.items() if isinstance(v, (str, int, float, bool))},
            },
            "parity_max_abs_err": err,
        }
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return manifest


def windows_from_motion(path: str | Path, cfg=None, max_windows: int = 2000, seed: int = 0) -> np.ndarray:
    """Network inputs (N, 122) from the hip flexion of retargeted clips (both legs' rows)."""
    cfg = cfg or ExoControllerConfig()
    rows = []
    for _clip_id, angle, vel in hip_kinematics_from_motion(path):
        if len(angle) >= cfg.window_samples:
            rows.append(build_windows(angle, vel, cfg).reshape(-1, cfg.input_dim))
    if not rows:
        raise InputError(path, f"no clip has {cfg.window_samples} frames for a window")
    w = np.concatenate(rows)
    if len(w) > max_windows:
        w = w[np.sort(np.random.default_rng(seed).choice(len(w), max_windows, replace=False))]
    return w
