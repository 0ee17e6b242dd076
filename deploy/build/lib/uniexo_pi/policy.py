"""The exported controller on onnxruntime, and the 300 ms window it reads.

The window layout is the training side's (uniexo.policies.exo_controller.build_windows): per leg,
oldest sample first, [angle_this, vel_this, angle_other, vel_other, mean|vel_this|, mean|vel_other|].
Both legs go through the network as one batch of two rows: shared weights, one call per tick.
"""

from __future__ import annotations

import numpy as np

from uniexo_pi.bundle import Bundle


class WindowBuffer:
    """The last N samples of (angle_l, angle_r, vel_l, vel_r), and the (2, 4N+2) network input.

    Samples are written twice into a 2N ring so the newest N are always one contiguous slice.
    """

    def __init__(self, samples: int):
        self.n = samples
        self._buf = np.zeros((2 * samples, 4))
        self._i = 0
        self.count = 0
        self._x = np.empty((2, 4 * samples + 2))

    def push(self, angle: np.ndarray, vel: np.ndarray) -> None:
        row = (angle[0], angle[1], vel[0], vel[1])
        self._buf[self._i] = row
        self._buf[self._i + self.n] = row
        self._i = (self._i + 1) % self.n
        self.count = min(self.count + 1, self.n)

    def reset(self) -> None:
        self._i = 0
        self.count = 0

    @property
    def full(self) -> bool:
        return self.count >= self.n

    def windows(self) -> np.ndarray:
        n = self.n
        w = self._buf[self._i:self._i + n]  # oldest first
        mav = np.abs(w[:, 2:4]).mean(0)
        x = self._x
        for j, o in ((0, 1), (1, 0)):
            x[j, 0:n] = w[:, j]
            x[j, n:2 * n] = w[:, 2 + j]
            x[j, 2 * n:3 * n] = w[:, o]
            x[j, 3 * n:4 * n] = w[:, 2 + o]
            x[j, 4 * n] = mav[j]
            x[j, 4 * n + 1] = mav[o]
        return x


class OnnxPolicy:
    """Raw windows (B, 122) -> normalised moments M (B,), normalisation from the sidecar."""

    def __init__(self, bundle: Bundle, threads: int = 1):
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        self._session = ort.InferenceSession(str(bundle.onnx_path), sess_options=opts, providers=["CPUExecutionProvider"])
        sc = bundle.sidecar
        self._input, self._output = sc.onnx_input, sc.onnx_output
        self._mean = sc.obs_mean.astype(np.float32)
        self._std = sc.obs_std.astype(np.float32)  # divide, as torch does, for bit-close parity

    def moments(self, windows: np.ndarray) -> np.ndarray:
        x = (np.asarray(windows, dtype=np.float32) - self._mean) / self._std
        (m,) = self._session.run([self._output], {self._input: x.reshape(-1, x.shape[-1])})
        return np.asarray(m, dtype=np.float64).reshape(x.shape[:-1])
