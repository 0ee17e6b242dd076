"""The exoskeleton controllers of Stage 1 and Stage 2 on the unified policy's hip kinematics (Table III).

As in the paper, both controllers receive the same recorded hip kinematics (here: the unified
policy's push-free evaluation episodes on the test clips) and differ only in the torque they command:
each `uniexo.policies.exo_controller` checkpoint (the predictor's and the co-adapted one, same format)
maps every 300 ms window to M, per leg with shared weights, and tau = lowpass(tau_max clip(M, -1, 1)).
The filter starts at zero with the first full window; the first N - 1 samples have no torque.
Power P = tau * omega at the hip, metrics from `uniexo.eval.metrics.exo_power_metrics`.

Which torque Table III integrates: the delivered one, tau_cmd = lowpass_6Hz(tau_exo) with
tau_exo = tau_max clip(M, -1, 1) (Eq. 8), not tau_exo itself. Eq. 10 writes W_t = tau_exo,t omega_t dt,
but the paper uses tau_exo for the torque that reaches the joint wherever it means power: Eq. 9's
power term is "the mechanical power the exoskeleton delivers to the joint", its tau_muscle = tau_net -
tau_exo is the muscles' share only for the delivered torque, and Table III reports power (W), which
only a torque acting on the hip has; on the device the same W is computed from the logged command sent
to the motors, after the filter (`eval.device_logs`, column tau_cmd). The co-adaptation's power reward
uses the delivered torque for the same reasons (`envs.exo.rewards`), so Table III scores what Stage 2
optimised. tests/eval/test_exo.py checks the phase lag of the filter shows in P- and eta+.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from uniexo.eval.metrics import exo_power_metrics, resample_cycle
from uniexo.model.myoleg import HIP_FLEXION_JOINTS, JOINT_NAMES

HIP = [JOINT_NAMES.index(j) for j in HIP_FLEXION_JOINTS]  # (l, r), the controller's leg order


def controller_torque(checkpoint, angle: np.ndarray, vel: np.ndarray) -> np.ndarray:
    """Delivered torque tau_cmd (T, 2) N m, the 6 Hz-filtered command, of a controller `Checkpoint` on hip
    angle/velocity (T, 2) in (l, r) order; zero before the first full window (fewer samples: all zero)."""
    from uniexo.policies.exo_controller import (  # lazy: torch; pipeline.evaluate imports this module
        build_windows,
        commanded_torque,
        predict_moment,
    )

    cfg = checkpoint.config
    angle = np.asarray(angle, dtype=np.float64)
    tau = np.zeros_like(angle)
    n = cfg.window_samples
    if len(angle) < n:
        return tau
    moment = predict_moment(checkpoint.model, build_windows(angle, vel, cfg))  # (T - n + 1, 2)
    tau[n - 1 :] = commanded_torque(moment, cfg)
    return tau


def hip_kinematics(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hip flexion angle and velocity (T, 2) in (l, r) order from the 28 joint angles/velocities."""
    return np.asarray(q)[:, HIP], np.asarray(qd)[:, HIP]


def evaluate_controllers(
    controllers: Mapping[str, object], episodes: Sequence[Mapping], dt: float
) -> tuple[dict[str, dict[str, dict[str, float]]], dict]:
    """Per controller and skill: P+/P- of the right leg and eta+ over all steps with torque, and the traces.

    `episodes`: {"skill", "q" (T, 28), "qd" (T, 28)} each. Returns (metrics, traces) with
    traces[controller][i] = {"tau": (T, 2), "angle", "vel"} of episode i.
    """
    metrics: dict[str, dict[str, dict[str, float]]] = {}
    traces: dict[str, list[dict]] = {}
    for name, ck in controllers.items():
        traces[name] = []
        by_skill: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        for ep in episodes:
            angle, vel = hip_kinematics(ep["q"], ep["qd"])
            tau = controller_torque(ck, angle, vel)
            traces[name].append({"tau": tau, "angle": angle, "vel": vel})
            start = ck.config.window_samples - 1
            if len(tau) > start:
                by_skill.setdefault(ep["skill"], []).append((tau[start:], vel[start:]))
        metrics[name] = {
            skill: {
                **exo_power_metrics(np.concatenate([t for t, _ in parts]), np.concatenate([v for _, v in parts]), dt),
                "steps": int(sum(len(t) for t, _ in parts)),
            }
            for skill, parts in by_skill.items()
        }
    return metrics, traces


def cycle_profiles(
    parts: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[int, int]]]], start: int
) -> dict[str, np.ndarray] | None:
    """Right-leg torque, power and hip angle averaged over every gait cycle of `parts` (tau, angle, vel, cycles
    of each episode) that starts after the first full window (`start`); None without such a cycle."""
    rows = []
    for tau, angle, vel, cycles in parts:
        signals = np.stack([tau[:, 1], tau[:, 1] * vel[:, 1], angle[:, 1]], 1)
        rows += [resample_cycle(signals, a, b) for a, b in cycles if a >= start]
    if not rows:
        return None
    mean = np.mean(rows, axis=0)
    return {"torque": mean[:, 0], "power": mean[:, 1], "angle": mean[:, 2], "cycles": len(rows)}
