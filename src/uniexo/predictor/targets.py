"""The predictor's target: the hip moment low-passed at 6 Hz without lag, divided by its skill's peak.

Zero phase: the target is a recorded signal, so it is filtered forwards and backwards (scipy's
`sosfiltfilt`); a causal filter would teach the network a moment that lags the kinematics. An order-2
Butterworth run both ways is the zero-lag 4th-order filter of gait biomechanics (gain 0.5 at the cutoff).
Peaks come from the training rollouts only; rows labelled "stand" (the standing parts of transition
sequences) are divided by the peak of `stand_normaliser`'s skill, not their own tiny peak, which would
blow quiet standing up to full-scale torque.
"""

from __future__ import annotations

import numpy as np

from uniexo.errors import InputError

SKILLS = ("walk", "turn", "backward", "run")


def lowpass_sos(cutoff_hz: float, order: int, rate_hz: float = 100.0) -> np.ndarray:
    from scipy.signal import butter  # lazy: scipy.signal (~1 s); record_rollouts/train_predictor import this module

    if not 0 < cutoff_hz < rate_hz / 2:
        raise InputError("predictor", f"{cutoff_hz} Hz; expected in (0, {rate_hz / 2})", field="target_lowpass_hz")
    return butter(order, cutoff_hz, btype="low", fs=rate_hz, output="sos")


def lowpass_zero_phase(x: np.ndarray, sos: np.ndarray) -> np.ndarray:
    """Forward-backward filter along axis 0 (odd-extension padding shortened for short rollouts)."""
    from scipy.signal import sosfiltfilt  # lazy: as in lowpass_sos

    x = np.asarray(x, dtype=np.float64)
    if len(x) < 2:
        return x.copy()
    default = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum()))
    return sosfiltfilt(sos, x, axis=0, padlen=min(default, len(x) - 1))


def skill_peaks(moments: list[np.ndarray], skills: list[np.ndarray]) -> dict[str, float]:
    """Peak |moment| (both legs) per skill label over the given (already filtered) rollouts."""
    peaks: dict[str, float] = {}
    for m, s in zip(moments, skills):
        m = np.abs(np.asarray(m)).max(axis=1)
        for label in np.unique(s):
            peaks[str(label)] = max(peaks.get(str(label), 0.0), float(m[s == label].max()))
    return peaks


def normalisers(peaks: dict[str, float], stand_normaliser: str, where: str = "rollouts") -> dict[str, float]:
    """The divisor of every label: each of the four skills its own peak, "stand" `stand_normaliser`'s."""
    out = {k: v for k, v in peaks.items() if k in SKILLS}
    for k, v in out.items():
        if not v > 0:
            raise InputError(where, f"skill {k} has a peak moment of {v} N*m; nothing to normalise by", field="skill")
    if "stand" in peaks:
        if stand_normaliser not in out:
            raise InputError(
                where,
                f"no {stand_normaliser} rows in the training rollouts to normalise standing by",
                field="stand_normaliser",
            )
        out["stand"] = out[stand_normaliser]
    unknown = sorted(set(peaks) - set(out))
    if unknown:
        raise InputError(where, f"unknown skill labels {unknown}", field="skill")
    return out


def normalised_target(moment: np.ndarray, skill: np.ndarray, sos: np.ndarray, divisor: dict[str, float]) -> np.ndarray:
    """(T, 2) raw moment and (T,) labels of one rollout -> (T, 2) low-passed moment / its skill's peak."""
    missing = sorted(set(np.unique(skill).tolist()) - set(divisor))
    if missing:
        raise InputError(
            "rollouts", f"no peak moment for skill labels {missing} (none in the training rollouts)", field="skill"
        )
    scale = np.array([divisor[str(s)] for s in skill])
    return lowpass_zero_phase(moment, sos) / scale[:, None]
