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
# the ceiling of any torque limit (X8-25: 25 N*m peak); the device config holds its own, lower one
MAX_TAU_NM = 30.0
_MISSING = object()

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


def _read_json_object(path: Path, error=DeployError) -> dict[str, Any]:
    """A JSON file that must hold one object: anything else is one line naming the file."""
    try:
        data = json.loads(path.read_bytes())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise error(path, f"not valid JSON ({exc})") from None
    except OSError as exc:
        raise error(path, f"cannot be read ({exc.strerror or exc})") from None
    if not isinstance(data, dict):
        raise error(path, f"expected a JSON object, got {type(data).__name__}")
    return data


def _plain_name(name: Any) -> bool:
    """A file directly in the bundle folder: no folder part, no `..`, no absolute path."""
    return isinstance(name, str) and name not in ("", ".", "..") and "/" not in name and "\\" not in name


def verify_bundle(bundle_dir: str | Path) -> dict[str, Any]:
    """Check the bundle as a whole and return its manifest.

    The folder must hold exactly the manifest's files (plus `manifest.json` and `SHA256SUMS`), each a
    plain file (no links, no folders) whose sha256 is the manifest's, and the manifest must list the
    sidecar: a file the manifest leaves out is a file nobody hashed, and a link keeps its hash while
    what it points at changes. The folder itself may be a link (the Pi's `current`).
    """
    bundle_dir = Path(bundle_dir)
    mpath = bundle_dir / MANIFEST
    if not bundle_dir.is_dir() or not (mpath.is_file() or mpath.is_symlink()):
        raise BundleIntegrityError(mpath, "manifest not found; not an exported bundle")
    for entry in sorted(bundle_dir.iterdir()):
        if entry.is_symlink():
            raise BundleIntegrityError(entry, "is a link; a bundle holds plain files only")
        if not entry.is_file():
            raise BundleIntegrityError(entry, "is not a plain file (a folder?); a bundle holds plain files only")
    manifest = _read_json_object(mpath, BundleIntegrityError)
    if manifest.get("format") != BUNDLE_FORMAT:
        raise BundleIntegrityError(
            mpath, f"format {manifest.get('format')!r}; expected {BUNDLE_FORMAT!r}", field="format"
        )
    files = manifest.get("files")
    if not isinstance(files, dict) or not files:
        raise BundleIntegrityError(mpath, "expected a non-empty {name: sha256} mapping", field="files")
    for name, expected in sorted(files.items(), key=lambda kv: str(kv[0])):
        if not _plain_name(name) or name in (MANIFEST, SUMS):
            raise BundleIntegrityError(
                mpath, f"file name {name!r} is not a plain file name inside the bundle", field="files"
            )
        if not (isinstance(expected, str) and len(expected) == 64 and all(c in "0123456789abcdef" for c in expected)):
            raise BundleIntegrityError(mpath, f"{expected!r} is not a sha256 (64 hex digits)", field=f"files.{name}")
    if SIDECAR not in files:
        raise BundleIntegrityError(mpath, f"{SIDECAR} is not listed, so nothing vouches for it", field="files")
    present = {p.name for p in bundle_dir.iterdir()}
    unlisted = sorted(present - set(files) - {MANIFEST, SUMS})
    if unlisted:
        raise BundleIntegrityError(
            bundle_dir / unlisted[0], "in the bundle but not in the manifest (every file must be listed and hashed)"
        )
    for name, expected in sorted(files.items()):
        p = bundle_dir / name
        if name not in present:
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
    if sums.is_file() and sums.read_bytes() != sums_text(files).encode():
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

        if not isinstance(data, dict):
            raise DeployError(where, f"expected a JSON object, got {type(data).__name__}")

        def get(section: str, key: str, default: Any = _MISSING) -> Any:
            block = data.get(section)
            if block is None and default is not _MISSING:
                block = {}
            if not isinstance(block, dict):
                raise DeployError(where, "missing or not an object", field=section)
            if key not in block:
                if default is _MISSING:
                    raise DeployError(where, "missing", field=f"{section}.{key}")
                return default
            return block[key]

        def number(section: str, key: str, default: Any = _MISSING) -> float:
            v = get(section, key, default)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise DeployError(where, f"{v!r} is not a number", field=f"{section}.{key}")
            return float(v)

        def integer(section: str, key: str) -> int:
            v = get(section, key)
            if isinstance(v, bool) or not isinstance(v, int) or not 0 < v <= 10_000:
                raise DeployError(where, f"{v!r}; expected an integer in 1 .. 10000", field=f"{section}.{key}")
            return v

        def text(section: str, key: str, default: Any = _MISSING) -> str | None:
            v = get(section, key, default)
            if v is None and default is None:
                return None
            if not isinstance(v, str) or not v:
                raise DeployError(where, f"{v!r} is not a non-empty string", field=f"{section}.{key}")
            return v

        def array(section: str, key: str, dtype) -> "np.ndarray":
            v = get(section, key)
            try:
                return np.asarray(v, dtype=dtype)
            except (TypeError, ValueError):
                raise DeployError(where, "expected an array of numbers", field=f"{section}.{key}") from None

        n = integer("window", "samples")
        dim = integer("window", "input_dim")
        if dim != 4 * n + 2:
            raise DeployError(
                where, f"input_dim {dim} does not match 4 * samples + 2 = {4 * n + 2}", field="window.input_dim"
            )
        legs = get("window", "legs")
        if not isinstance(legs, list) or tuple(legs) != ("l", "r"):
            raise DeployError(where, f"legs {legs!r}; the runtime drives ['l', 'r']", field="window.legs")
        legs = tuple(legs)
        mean = array("normalization", "mean", np.float32)
        std = array("normalization", "std", np.float32)
        for name, arr in (("mean", mean), ("std", std)):
            if arr.shape != (dim,) or not np.all(np.isfinite(arr)):
                raise DeployError(
                    where, f"shape {arr.shape} or non-finite; expected ({dim},) finite", field=f"normalization.{name}"
                )
        if np.any(std <= 0):
            raise DeployError(where, "std must be > 0", field="normalization.std")
        sos = array("filter", "sos", np.float64)
        if sos.ndim != 2 or sos.shape[1] != 6 or not np.allclose(sos[:, 3], 1.0):
            raise DeployError(
                where, f"shape {sos.shape}; expected (n, 6) second-order sections with a0 = 1", field="filter.sos"
            )
        # (NaN coefficients pass allclose on a0 alone; an unstable section would grow without bound)
        if not np.all(np.isfinite(sos)) or any(np.any(np.abs(np.roots(row[3:])) >= 1.0) for row in sos):
            raise DeployError(
                where, "expected finite coefficients with every pole inside the unit circle", field="filter.sos"
            )
        tau_max = number("output", "tau_max")
        if not (math.isfinite(tau_max) and 0 < tau_max <= MAX_TAU_NM):
            raise DeployError(
                where, f"{tau_max}; expected finite, > 0 and <= {MAX_TAU_NM:g} N*m", field="output.tau_max"
            )
        rate_hz = number("window", "rate_hz")
        if not (math.isfinite(rate_hz) and 0 < rate_hz <= 1000):
            raise DeployError(where, f"{rate_hz}; expected finite, in (0, 1000] Hz", field="window.rate_hz")
        if data.get("parity") is not None and not isinstance(data["parity"], dict):
            raise DeployError(where, "expected an object", field="parity")
        tolerance = number("parity", "tolerance", 1e-5)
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
            onnx_file=text("onnx", "file"),
            onnx_input=text("onnx", "input"),
            onnx_output=text("onnx", "output"),
            parity_windows_file=text("parity", "windows_file", None),
            parity_moments_file=text("parity", "moments_file", None),
            parity_tolerance=tolerance,
        )

    def files(self) -> dict[str, str | None]:
        """The bundle files the sidecar names, by their sidecar field."""
        return {
            "onnx.file": self.onnx_file,
            "parity.windows_file": self.parity_windows_file,
            "parity.moments_file": self.parity_moments_file,
        }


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
    """The bundle, verified as a whole (`verify_bundle`), its sidecar parsed; every file the sidecar names is one
    the manifest lists (hashed, inside the bundle). `verify=False` skips the hashing only, for a bundle verified
    just before."""
    bundle_dir = Path(bundle_dir)
    manifest = verify_bundle(bundle_dir) if verify else _read_json_object(bundle_dir / MANIFEST, BundleIntegrityError)
    listed = manifest.get("files") if isinstance(manifest.get("files"), dict) else {}
    spath = bundle_dir / SIDECAR
    if not spath.is_file():
        raise DeployError(spath, "sidecar not found")
    sidecar = Sidecar.from_json(_read_json_object(spath), where=str(spath))
    for field, name in sidecar.files().items():
        if name is not None and (not _plain_name(name) or name not in listed):
            raise DeployError(
                spath, f"{name!r} is not a file the manifest lists (a plain name inside the bundle)", field=field
            )
    return Bundle(bundle_dir, manifest, sidecar)
