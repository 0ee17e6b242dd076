"""Fixtures for the Pi runtime tests: bundles built without the training side (onnx + numpy only).

`make_bundle` writes the same files the export writes (ONNX of a 122-256-128-1 SiLU MLP, sidecar,
parity data, SHA256SUMS, manifest), so these tests pin the bundle contract from the device side.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from uniexo_pi.bundle import BUNDLE_FORMAT, bundle_hash, sha256_file, sums_text

BUTTER_6HZ_100HZ_SOS = [
    [0.02785976611713602, 0.05571953223427204, 0.02785976611713602, 1.0, -1.475480443592646, 0.5869195080611902]
]  # scipy butter(2, 6, fs=100)


def mlp_weights(seed: int = 0, dims=(122, 256, 128, 1), scale: float = 1.0):
    rng = np.random.default_rng(seed)
    return [
        (rng.normal(0, scale / np.sqrt(a), (a, b)).astype(np.float32), rng.normal(0, 0.05, b).astype(np.float32))
        for a, b in zip(dims[:-1], dims[1:])
    ]


def mlp_numpy(weights, x):
    h = np.asarray(x, dtype=np.float64)
    for i, (w, b) in enumerate(weights):
        h = h @ w + b
        if i < len(weights) - 1:
            h = h / (1.0 + np.exp(-h))
    return h[..., 0]


def write_onnx(path: Path, weights) -> None:
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    nodes, inits = [], []
    cur = "window"
    for i, (w, b) in enumerate(weights):
        inits += [numpy_helper.from_array(w, f"W{i}"), numpy_helper.from_array(b, f"b{i}")]
        nodes += [
            helper.make_node("MatMul", [cur, f"W{i}"], [f"mm{i}"]),
            helper.make_node("Add", [f"mm{i}", f"b{i}"], [f"z{i}"]),
        ]
        cur = f"z{i}"
        if i < len(weights) - 1:
            nodes += [helper.make_node("Sigmoid", [cur], [f"s{i}"]), helper.make_node("Mul", [cur, f"s{i}"], [f"h{i}"])]
            cur = f"h{i}"
    nodes.append(helper.make_node("Squeeze", [cur, "axes"], ["moment"]))
    inits.append(numpy_helper.from_array(np.array([1], dtype=np.int64), "axes"))
    graph = helper.make_graph(
        nodes,
        "exo",
        [helper.make_tensor_value_info("window", TensorProto.FLOAT, ["batch", 122])],
        [helper.make_tensor_value_info("moment", TensorProto.FLOAT, ["batch"])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, path)


def write_bundle(
    out: Path, weights, *, tau_max=15.0, mean=None, std=None, sos=BUTTER_6HZ_100HZ_SOS, parity_n=16
) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    write_onnx(out / "policy.onnx", weights)
    mean = np.zeros(122) if mean is None else mean
    std = np.ones(122) if std is None else std
    rng = np.random.default_rng(1)
    pw = rng.normal(0, 1, (parity_n, 122)).astype(np.float32)
    np.save(out / "parity_windows.npy", pw)
    np.save(out / "parity_moments.npy", mlp_numpy(weights, (pw - mean) / std).astype(np.float64))
    sidecar = {
        "format": BUNDLE_FORMAT,
        "onnx": {"file": "policy.onnx", "input": "window", "output": "moment", "opset": 17},
        "window": {"rate_hz": 100.0, "samples": 30, "input_dim": 122, "legs": ["l", "r"], "layout": "test"},
        "normalization": {"mean": list(map(float, mean)), "std": list(map(float, std))},
        "output": {"tau_max": tau_max, "clip": 1.0},
        "filter": {"type": "butterworth", "order": 2, "cutoff_hz": 6.0, "fs_hz": 100.0, "sos": sos},
        "parity": {"windows_file": "parity_windows.npy", "moments_file": "parity_moments.npy", "tolerance": 1e-5},
    }
    (out / "sidecar.json").write_text(json.dumps(sidecar, indent=2))
    files = {p.name: sha256_file(p) for p in sorted(out.iterdir()) if p.name not in ("manifest.json", "SHA256SUMS")}
    (out / "SHA256SUMS").write_text(sums_text(files))
    manifest = {"format": BUNDLE_FORMAT, "files": files, "bundle_sha256": bundle_hash(files), "git_commit": "test"}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    return out


def resign(out: Path, names=None, edit_sidecar=None) -> Path:
    """Re-sign a bundle after a test changed it, as an attacker with the export's tools would: `edit_sidecar`
    changes the sidecar's JSON first; the manifest then lists `names` (default: every plain file there)."""
    if edit_sidecar is not None:
        sc = json.loads((out / "sidecar.json").read_text())
        edit_sidecar(sc)
        (out / "sidecar.json").write_text(json.dumps(sc))
    if names is None:
        names = [p.name for p in out.iterdir() if p.name not in ("manifest.json", "SHA256SUMS")]
    files = {n: sha256_file(out / n) for n in sorted(names)}
    (out / "SHA256SUMS").write_text(sums_text(files))
    manifest = {"format": BUNDLE_FORMAT, "files": files, "bundle_sha256": bundle_hash(files), "git_commit": "test"}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    return out


def gait(T: int, dt: float = 0.01, f: float = 1.0, amp: float = 0.45, offset: float = 0.2):
    """Sinusoidal hip flexion of both legs in anti-phase, (T, 2) angle and velocity."""
    t = np.arange(T) * dt
    w = 2 * np.pi * f
    angle = np.stack([offset + amp * np.sin(w * t), offset + amp * np.sin(w * t + np.pi)], axis=1)
    vel = np.stack([amp * w * np.cos(w * t), amp * w * np.cos(w * t + np.pi)], axis=1)
    return angle, vel


_rig_count = [0]


class Rig:
    """Simulated IMUs + simulated motors on fresh virtual CAN channels + a runtime on a SimClock."""

    def __init__(
        self,
        bundle_dir,
        seconds: float = 5.0,
        cfg_overrides: dict | None = None,
        log_path=None,
        log_format="parquet",
        angle=None,
        vel=None,
    ):
        from uniexo_pi.bundle import load_bundle
        from uniexo_pi.config import config_from_dict
        from uniexo_pi.imu import SimulatedLpms
        from uniexo_pi.kinematics import synthesize_imu_streams
        from uniexo_pi.log import SessionLog
        from uniexo_pi.motor import MotorLink, SimulatedMotor, open_bus
        from uniexo_pi.runtime import Runtime, SimClock

        _rig_count[0] += 1
        tag = f"rig{_rig_count[0]}_{id(self)}"
        data = {
            "imu": {"backend": "sim"},
            "motors": {
                "interface": "virtual",
                "reply_timeout_s": 0.05,
                "l": {"channel": f"{tag}_l"},
                "r": {"channel": f"{tag}_r", "direction": -1},
            },
        }
        for section, values in (cfg_overrides or {}).items():
            data.setdefault(section, {}).update(values)
        self.cfg = config_from_dict(data)
        T = int(seconds * 100) + 400
        if angle is None:
            angle, vel = gait(T)
        self.angle, self.vel = angle, vel
        streams = synthesize_imu_streams(angle, vel, 0.01)
        self.imus = {n: SimulatedLpms(n, *streams[n], sensor_id=i + 1) for i, n in enumerate(streams)}
        self.clock = SimClock()
        mc = self.cfg.motors
        self.sim_motors = {}
        self.links = {}
        for j, leg in enumerate(("l", "r")):
            lc = getattr(mc, leg)
            self.sim_motors[leg] = SimulatedMotor(lc.channel, lc.motor_id, speed_fn=lambda t, j=j, d=lc.direction: 0.0)
            self.links[leg] = MotorLink(
                open_bus("virtual", lc.channel),
                lc.motor_id,
                kt_nm_per_a=mc.kt_nm_per_a,
                direction=lc.direction,
                iq_limit_a=mc.iq_limit_a,
                send_retries=mc.send_retries,
                send_retry_s=mc.send_retry_s,
                tau_limit_nm=self.cfg.safety.tau_max_nm,
            )
        self.bundle = load_bundle(bundle_dir)
        self.log = SessionLog(log_path, {"bundle_sha256": self.bundle.sha256}, fmt=log_format) if log_path else None
        self.runtime = Runtime(self.cfg, self.bundle, self.imus, self.links, self.log, clock=self.clock)

    def run(self, seconds: float):
        self.runtime.start_motors()
        try:
            return self.runtime.run(seconds)
        finally:
            if self.log is not None:
                self.log.close()

    def close(self):
        for m in self.sim_motors.values():
            m.close()
        for link in self.links.values():
            link.close()


def read_log(rig):
    """The rig's device log as a DataFrame."""
    import pyarrow.parquet as pq

    return pq.read_table(rig.log.path).to_pandas()
