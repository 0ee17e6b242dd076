"""Fixtures for the Pi runtime tests: bundles built without the training side (onnx + numpy only).

`make_bundle` writes the same files the export writes (ONNX of a 122-256-128-1 SiLU MLP, sidecar,
parity data, SHA256SUMS, manifest), so these tests pin the bundle contract from the device side.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from uniexo_pi.bundle import BUNDLE_FORMAT, bundle_hash, sha256_file, sums_text

BUTTER_6HZ_100HZ_SOS = [[0.02785976611713602, 0.05571953223427204, 0.02785976611713602, 1.0, -1.475480443592646, 0.5869195080611902]]  # scipy butter(2, 6, fs=100)


def mlp_weights(seed: int = 0, dims=(122, 256, 128, 1), scale: float = 1.0):
    rng = np.random.default_rng(seed)
    return [(rng.normal(0, scale / np.sqrt(a), (a, b)).astype(np.float32), rng.normal(0, 0.05, b).astype(np.float32))
            for a, b in zip(dims[:-1], dims[1:])]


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
        nodes += [helper.make_node("MatMul", [cur, f"W{i}"], [f"mm{i}"]), helper.make_node("Add", [f"mm{i}", f"b{i}"], [f"z{i}"])]
        cur = f"z{i}"
        if i < len(weights) - 1:
            nodes += [helper.make_node("Sigmoid", [cur], [f"s{i}"]), helper.make_node("Mul", [cur, f"s{i}"], [f"h{i}"])]
            cur = f"h{i}"
    nodes.append(helper.make_node("Squeeze", [cur, "axes"], ["moment"]))
    inits.append(numpy_helper.from_array(np.array([1], dtype=np.int64), "axes"))
    graph = helper.make_graph(nodes, "exo", [helper.make_tensor_value_info("window", TensorProto.FLOAT, ["batch", 122])],
                              [helper.make_tensor_value_info("moment", TensorProto.FLOAT, ["batch"])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, path)


def write_bundle(out: Path, weights, *, tau_max=15.0, mean=None, std=None, sos=BUTTER_6HZ_100HZ_SOS, parity_n=16) -> Path:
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
