"""The exported controller bundle as the device reads it: manifest, sidecar, ONNX and parity data.

A bundle directory holds `manifest.json` (sha256 of every file, the git commit), `SHA256SUMS`
(the same hashes in coreutils format, so `sha256sum -c` works on the Pi too), `sidecar.json`
(window layout, normalisation, tau_max, the command filter's second-order sections) and the
ONNX graph. The bundle hash is the sha256 of SHA256SUMS: one number names the exact files.
Nothing runs from a bundle that fails verification. `verify_bundle` needs only the standard
library, so a fresh install can check a bundle before its heavy dependencies are in place.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uniexo_pi.errors import BundleIntegrityError, DeployError

BUNDLE_FORMAT = "uniexo-exo-bundle/1"
MANIFEST = "manifest.json"
SUMS = "SHA256SUMS"
SIDECAR = "sidecar.json"

if TYPE_CHECKING:  # numpy is imported where arrays are made: `verify_bundle` needs only the stdlib
    import numpy as np


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def sums_text(files: dict[str, str]) -> str:
    """coreutils `sha256sum` format, sorted by name: the text whose hash is the bundle hash."""
    return "".join(f"{files[name]}  {name}\n" for name in sorted(files))


def bundle_hash(files: dict[str, str]) -> str:
    return hashlib.sha256(sums_text(files).encode()).hexdigest()


def verify_bundle(bundle_dir: str | Path) -> dict[str, Any]:
    """Check every file against the manifest and the bundle hash; return the manifest."""
    bundle_dir = Path(bundle_dir)
    mpath = bundle_dir / MANIFEST
    if not mpath.is_file():
        raise BundleIntegrityError(mpath, "manifest not found; not an exported bundle")
    try:
        manifest = json.loads(mpath.read_text())
    except json.JSONDecodeError as exc:
        raise BundleIntegrityError(mpath, f"not valid JSON ({exc})") from exc
    if manifest.get("format") != BUNDLE_FORMAT:
        raise BundleIntegrityError(
            mpath, f"format {manifest.get('format')!r}; expected {BUNDLE_FORMAT!r}", field="format"
        )
    files = manifest.get("files")
    if not isinstance(files, dict) or not files:
        raise BundleIntegrityError(mpath, "expected a non-empty {name: sha256} mapping", field="files")
    for name, expected in sorted(files.items()):
        p = bundle_dir / name
        if Path(name).is_absolute() or ".." in Path(name).parts:
            raise BundleIntegrityError(mpath, f"file name {name!r} escapes the bundle", field="files")
        if not p.is_file():
            raise BundleIntegrityError(p, "listed in the manifest but missing")
        actual = sha256_file(p)
        if actual != expected:
            raise BundleIntegrityError(p, f"sha256 {actual} differs from the manifest's {expected}")
    expected_hash = bundle_hash(files)
    if manifest.get("bundle_sha256") != expected_hash:
        raise BundleIntegrityError(
            mpath, f"bundle_sha256 {manifest.get('bundle_sha256')} != {expected_hash}", field="bundle_sha256"
        )
    sums = bundle_dir / SUMS
    if sums.is_file() and sums.read_text() != sums_text(files):
        raise BundleIntegrityError(sums, "differs from the manifest's file hashes")
    return manifest


@dataclass(frozen=True)
class Sidecar:
    """What the runtime needs from the export, parsed and checked."""

    rate_hz: float
    window_samples: int
    input_dim: int
    legs: tuple[str, ...]
    obs_mean: "np.ndarray"  # (input_dim,)
    obs_std: "np.ndarray"  # (input_dim,)
    tau_max: float
    filter_sos: "np.ndarray"  # (n_sections, 6)
    onnx_file: str
    onnx_input: str
    onnx_output: str
    parity_windows_file: str | None
    parity_moments_file: str | None
    parity_tolerance: float

    @classmethod
    def from_json(cls, data: dict[str, Any], where: str) -> "Sidecar":
        import numpy as np  # lazy: `uniexo-pi verify` must need the stdlib alone (verify_bundle)

        def get(section: str, key: str) -> Any:
            try:
                return data[section][key]
            except (KeyError, TypeError):
                raise DeployError(where, "missing", field=f"{section}.{key}") from None

        n = int(get("window", "samples"))
        dim = int(get("window", "input_dim"))
        if dim != 4 * n + 2:
            raise DeployError(
                where, f"input_dim {dim} does not match 4 * samples + 2 = {4 * n + 2}", field="window.input_dim"
            )
        legs = tuple(get("window", "legs"))
        if legs != ("l", "r"):
            raise DeployError(where, f"legs {legs}; the runtime drives ('l', 'r')", field="window.legs")
        mean = np.asarray(get("normalization", "mean"), dtype=np.float32)
        std = np.asarray(get("normalization", "std"), dtype=np.float32)
        for name, arr in (("mean", mean), ("std", std)):
            if arr.shape != (dim,) or not np.all(np.isfinite(arr)):
                raise DeployError(
                    where, f"shape {arr.shape} or non-finite; expected ({dim},) finite", field=f"normalization.{name}"
                )
        if np.any(std <= 0):
            raise DeployError(where, "std must be > 0", field="normalization.std")
        sos = np.asarray(get("filter", "sos"), dtype=np.float64)
        if sos.ndim != 2 or sos.shape[1] != 6 or not np.allclose(sos[:, 3], 1.0):
            raise DeployError(
                where, f"shape {sos.shape}; expected (n, 6) second-order sections with a0 = 1", field="filter.sos"
            )
        # (NaN coefficients pass allclose on a0 alone; an unstable section would grow without bound)
        if not np.all(np.isfinite(sos)) or any(np.any(np.abs(np.roots(row[3:])) >= 1.0) for row in sos):
            raise DeployError(
                where, "expected finite coefficients with every pole inside the unit circle", field="filter.sos"
            )
        tau_max = float(get("output", "tau_max"))
        if not (math.isfinite(tau_max) and tau_max > 0):
            raise DeployError(where, f"{tau_max}; expected finite and > 0 N*m", field="output.tau_max")
        rate_hz = float(get("window", "rate_hz"))
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise DeployError(where, f"{rate_hz}; expected finite and > 0 Hz", field="window.rate_hz")
        parity = data.get("parity") or {}
        tolerance = float(parity.get("tolerance", 1e-5))
        if not (math.isfinite(tolerance) and tolerance >= 0):
            raise DeployError(where, f"{tolerance}; expected finite and >= 0", field="parity.tolerance")
        return cls(
            rate_hz=rate_hz,
            window_samples=n,
            input_dim=dim,
            legs=legs,
            obs_mean=mean,
            obs_std=std,
            tau_max=tau_max,
            filter_sos=sos,
            onnx_file=str(get("onnx", "file")),
            onnx_input=str(get("onnx", "input")),
            onnx_output=str(get("onnx", "output")),
            parity_windows_file=parity.get("windows_file"),
            parity_moments_file=parity.get("moments_file"),
            parity_tolerance=tolerance,
        )


@dataclass(frozen=True)
class Bundle:
    path: Path
    manifest: dict[str, Any]
    sidecar: Sidecar

    @property
    def sha256(self) -> str:
        return str(self.manifest["bundle_sha256"])

    @property
    def onnx_path(self) -> Path:
        return self.path / self.sidecar.onnx_file


def load_bundle(bundle_dir: str | Path, verify: bool = True) -> Bundle:
    bundle_dir = Path(bundle_dir)
    manifest = verify_bundle(bundle_dir) if verify else json.loads((bundle_dir / MANIFEST).read_text())
    spath = bundle_dir / SIDECAR
    if not spath.is_file():
        raise DeployError(spath, "sidecar not found")
    sidecar = Sidecar.from_json(json.loads(spath.read_text()), where=str(spath))
    if not (bundle_dir / sidecar.onnx_file).is_file():
        raise DeployError(spath, f"ONNX file {sidecar.onnx_file!r} not in the bundle", field="onnx.file")
    return Bundle(bundle_dir, manifest, sidecar)
