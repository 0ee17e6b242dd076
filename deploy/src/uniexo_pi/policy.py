"""The exported controller on onnxruntime, and the 300 ms window it reads.

The window layout is the training side's (uniexo.policies.exo_controller.build_windows): per leg,
oldest sample first, [angle_this, vel_this, angle_other, vel_other, mean|vel_this|, mean|vel_other|].
Both legs go through the network as one batch of two rows: shared weights, so this is exactly the
per-leg evaluation, in one call per tick.

Per tick nothing is allocated on the numpy side: the ring buffer, the (2, 122) window, the float32
normalised input and the output are preallocated and filled in place (numpy's per-call and
allocation overheads dominate at this size, more so with the caches cold after a 10 ms sleep).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from uniexo_pi.bundle import SIDECAR, Bundle
from uniexo_pi.errors import BundleIntegrityError, DeployError

# ring rows: the leg-l window is rows 0:4, the leg-r window rows 2:6 (angle_l, vel_l repeated)
_RING_ROWS = 6


class WindowBuffer:
    """The last N samples of (angle_l, angle_r, vel_l, vel_r), and the (2, 4N+2) network input.

    Rows of the ring are (angle_l, vel_l, angle_r, vel_r, angle_l, vel_l), so both legs' inputs
    are contiguous row ranges; samples are written twice into 2N columns so the newest N are
    always one slice. `windows()` copies them into a preallocated array (valid until the next call).
    """

    def __init__(self, samples: int):
        self.n = samples
        self._ring = np.zeros((_RING_ROWS, 2 * samples))
        self._i = 0
        self.count = 0
        self._x = np.empty((2, 4 * samples + 2))
        self._x_blocks = self._x[:, : 4 * samples].reshape(2, 4, samples)  # a view: (leg, signal, time)
        self._abs = np.empty((2, samples))
        self._mav = np.empty(2)

    def push(self, angle, vel) -> None:
        """Append one sample; `angle`, `vel` are (l, r) pairs (sequences or arrays)."""
        al, ar, vl, vr = float(angle[0]), float(angle[1]), float(vel[0]), float(vel[1])
        r, i, n = self._ring, self._i, self.n
        r[0, i] = r[0, i + n] = r[4, i] = r[4, i + n] = al
        r[1, i] = r[1, i + n] = r[5, i] = r[5, i + n] = vl
        r[2, i] = r[2, i + n] = ar
        r[3, i] = r[3, i + n] = vr
        self._i = i + 1 if i + 1 < n else 0
        if self.count < n:
            self.count += 1

    def reset(self) -> None:
        self._i = 0
        self.count = 0

    @property
    def full(self) -> bool:
        return self.count >= self.n

    def windows(self) -> np.ndarray:
        n, i = self.n, self._i
        w = self._ring[:, i : i + n]  # oldest first
        xb = self._x_blocks
        xb[0] = w[0:4]
        xb[1] = w[2:6]
        np.abs(w[1:4:2], out=self._abs)  # |vel_l|, |vel_r|
        np.mean(self._abs, axis=1, out=self._mav)
        x = self._x
        x[0, 4 * n] = x[1, 4 * n + 1] = self._mav[0]
        x[0, 4 * n + 1] = x[1, 4 * n] = self._mav[1]
        return x


class OnnxPolicy:
    """Raw windows (B, 122) -> normalised moments M (B,), normalisation from the sidecar.

    The session is tuned for a tiny MLP on one core: one intra-op thread (no thread pool to wake),
    sequential execution, all graph optimisations. A batch of two (both legs, the tick's case)
    reuses preallocated float32 buffers; other batch sizes (tests, parity checks) allocate.
    """

    BATCH = 2

    def __init__(self, bundle: Bundle, threads: int = 1):
        import onnxruntime as ort  # lazy: onnxruntime ~35 ms; WindowBuffer and the controller module load without it

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")  # never burn the loop's core
        sc = bundle.sidecar
        where = bundle.onnx_path
        # the graph from the bytes whose sha256 is the manifest's (no window between the check and the load);
        # external data, if any, only from the bundle folder, whose every file the manifest lists
        graph = where.read_bytes()
        if hashlib.sha256(graph).hexdigest() != bundle.manifest.get("files", {}).get(sc.onnx_file):
            raise BundleIntegrityError(where, "sha256 differs from the manifest's (changed since verification?)")
        opts.add_session_config_entry("session.model_external_initializers_file_folder_path", str(bundle.path))
        try:
            self._session = ort.InferenceSession(graph, sess_options=opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # noqa: BLE001 - onnxruntime's errors share no base class (InvalidProtobuf, Fail, ...)
            raise DeployError(where, f"onnxruntime cannot load it: {_first_line(exc)}", field="onnx.file") from None
        inputs = {i.name: i.shape for i in self._session.get_inputs()}
        outputs = {o.name for o in self._session.get_outputs()}
        if sc.onnx_input not in inputs or len(inputs) != 1:
            raise DeployError(
                where, f"graph inputs {sorted(inputs)}; expected only {sc.onnx_input!r}", field="onnx.input"
            )
        if sc.onnx_output not in outputs:
            raise DeployError(
                where, f"graph outputs {sorted(outputs)}; expected {sc.onnx_output!r}", field="onnx.output"
            )
        shape = inputs[sc.onnx_input]
        if len(shape) != 2 or (isinstance(shape[1], int) and shape[1] != sc.input_dim):
            raise DeployError(where, f"input shape {shape}; expected [batch, {sc.input_dim}]", field="onnx.input")
        self._input, self._output = sc.onnx_input, sc.onnx_output
        self._outputs = [self._output]
        self._mean = sc.obs_mean.astype(np.float32)
        self._std = sc.obs_std.astype(np.float32)  # divide, as torch does, for bit-close parity
        self._xn = np.empty((self.BATCH, self._mean.shape[-1]), dtype=np.float32)

    def _normalise(self, windows: np.ndarray, out: np.ndarray) -> np.ndarray:
        # float32 first, then subtract and divide in float32: the torch side's arithmetic
        np.copyto(out, windows, casting="same_kind")
        np.subtract(out, self._mean, out=out)
        np.divide(out, self._std, out=out)
        return out

    def moments(self, windows: np.ndarray) -> np.ndarray:
        w = np.asarray(windows)
        if w.shape == self._xn.shape:
            (m,) = self._session.run(self._outputs, {self._input: self._normalise(w, self._xn)})
            return m.astype(np.float64).reshape(self.BATCH)
        x = self._normalise(w.reshape(-1, w.shape[-1]), np.empty((int(np.prod(w.shape[:-1])), w.shape[-1]), np.float32))
        (m,) = self._session.run(self._outputs, {self._input: x})
        return np.asarray(m, dtype=np.float64).reshape(w.shape[:-1])


def selftest(bundle: Bundle) -> float:
    """Run the bundle's recorded parity windows through onnxruntime on *this* machine.

    Returns the max abs error against the training side's torch outputs; raises when it exceeds
    the sidecar's tolerance (e.g. an onnxruntime build that computes differently on ARM).
    """
    sc = bundle.sidecar
    if not (sc.parity_windows_file and sc.parity_moments_file):
        raise DeployError(bundle.path / SIDECAR, "no parity data to self-test with", field="parity")
    windows = _parity_array(bundle.path / sc.parity_windows_file, "parity.windows_file", (-1, sc.input_dim))
    expected = _parity_array(bundle.path / sc.parity_moments_file, "parity.moments_file", (len(windows),))
    policy = OnnxPolicy(bundle)
    got = policy.moments(windows)
    err = float(np.max(np.abs(got - expected))) if len(expected) else 0.0
    if not err <= sc.parity_tolerance:
        raise BundleIntegrityError(bundle.path, f"on-device parity error {err:.3g} > tolerance {sc.parity_tolerance:g}")
    return err


def _first_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: " + (str(exc).strip().splitlines() or [""])[0][:300]


def _parity_array(path: Path, field: str, shape: tuple[int, ...]) -> np.ndarray:
    """A parity array: a plain numeric .npy (never a pickle), of `shape` (-1: any length), finite."""
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise DeployError(path, f"not a plain numeric .npy array ({_first_line(exc)})", field=field) from None
    ok_shape = arr.ndim == len(shape) and all(want in (-1, got) for want, got in zip(shape, arr.shape))
    if arr.dtype.kind not in "fiu" or not ok_shape or not np.all(np.isfinite(arr)):
        want = "(" + ", ".join("n" if d == -1 else str(d) for d in shape) + ("," if len(shape) == 1 else "") + ")"
        raise DeployError(path, f"{arr.dtype} {arr.shape}; expected finite numbers of shape {want}", field=field)
    return arr
