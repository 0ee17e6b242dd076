"""Reading `.npz` motion files without ever unpickling them.

Motion files come from elsewhere (labs download them); an object array in an npz is a pickle, and
unpickling runs whatever code it names. So arrays are read with `allow_pickle=False`, and an object
array (or a pickled file renamed `.npz`) is an input error naming the file and the array.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uniexo.errors import InputError

# Reading frame rates in Hz a clip may plausibly have (frame time 1 ms .. 1 s, as for BVH).
MIN_FPS, MAX_FPS = 1.0, 1000.0


def read_npz(path: str | Path) -> dict[str, np.ndarray]:
    """Every array of an npz file by name, read pickle-free."""
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(path, f"cannot read npz file: {exc}") from exc
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise InputError(path, "not an npz archive (a single .npy array)")
    out: dict[str, np.ndarray] = {}
    with data:
        for key in data.files:
            try:
                out[key] = data[key]
            except ValueError as exc:
                raise InputError(
                    path,
                    "holds an object array, i.e. pickled Python objects, which are never loaded "
                    "from input files (store names as a string array, numbers as numeric arrays)",
                    field=key,
                ) from exc
            except (OSError, EOFError) as exc:
                raise InputError(path, f"cannot read array: {exc}", field=key) from exc
    return out


def frame_rate(path: str | Path, value, field: str) -> float:
    """A scalar frame rate within MIN_FPS..MAX_FPS Hz, or an InputError naming the array."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf" or arr.size != 1:
        raise InputError(
            path, f"frame rate must be one number, got {arr.dtype} array of shape {arr.shape}", field=field
        )
    fps = float(arr.reshape(-1)[0])
    if not np.isfinite(fps) or not MIN_FPS <= fps <= MAX_FPS:
        raise InputError(path, f"implausible frame rate {fps!r} Hz: expected {MIN_FPS:g}..{MAX_FPS:g}", field=field)
    return fps
