"""C MuJoCo physics behind mjlab's `Simulation` on the CPU: the substeps in the C engine, one `MjData` per world,
stepped by a thread pool with the GIL released.

Why: Warp's CPU device runs each kernel serially, so on a 2-core machine the physics substeps were 81 % of an
env step (1,365 physics steps/s raw at 32 worlds), while the C engine steps the same MyoLeg model at about 4,200
physics steps/s on one thread. Everything else stays the Warp path: the state lives in the Warp arrays (host
memory on the CPU device, read and written in place through numpy views), so observations, rewards,
terminations, events (pushes through `xfrc_applied`), actions and the motion command are the same code on both
engines, and after the substeps the same Warp kinematic refresh (`envs.physics`) computes the derived quantities.

One `sim.step()` per world: the integration state and the inputs (time, qpos, qvel, act, the warm start, ctrl,
qfrc_applied, xfrc_applied, eq_active) are packed from the Warp arrays with one vectorised copy per field,
`mj_setState` / `mj_step` / `mj_getState` run through the C library (`mj_step` in a `ctypes` call that releases
the GIL, which the bindings' `mujoco.mj_step` holds: `_CLibrary`), and the new state, the sensor values and `qacc`
of the step's forward pass and the derived quantities of that pass (as `mjwarp.step` leaves them: mjlab's
terminations and rewards read them one substep stale) are unpacked. `mujoco.rollout` would not do: it returns
neither the warm start nor `qacc`.

Divergence: the C engine resets a world whose accelerations, positions or velocities turn bad and warns; Warp
lets the NaN through to the termination. To keep Warp's behaviour the warning counters are checked after every
step, and a world that was reset gets NaN in its qpos and qvel (`diverged` counts them).

`reset`: `mjwarp.reset_data` rebuilds its kernels on every call on the CPU (about 12 ms at 32 worlds); the
selected worlds' state is reset here with numpy instead, to what `reset_data` writes.

The integrator must be one both engines implement alike: MuJoCo Warp's implicitfast leaves out the muscle
force-velocity derivative that the C engine's includes, while with Euler (the task's) they agree to 1e-4.
"""

from __future__ import annotations

import ctypes
import os
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import warp as wp

if TYPE_CHECKING:
    from mjlab.sim.sim import Simulation

ENGINES = ("warp", "mujoco")
S = mujoco.mjtState
# mj_getState packs fields in the order of their bits
STATE_IN = (
    ("time", S.mjSTATE_TIME),
    ("qpos", S.mjSTATE_QPOS),
    ("qvel", S.mjSTATE_QVEL),
    ("act", S.mjSTATE_ACT),
    ("qacc_warmstart", S.mjSTATE_WARMSTART),
    ("ctrl", S.mjSTATE_CTRL),
    ("qfrc_applied", S.mjSTATE_QFRC_APPLIED),
    ("xfrc_applied", S.mjSTATE_XFRC_APPLIED),
    ("eq_active", S.mjSTATE_EQ_ACTIVE),
)
STATE_OUT = STATE_IN[:5]  # what a step changes
FORWARD_OUT = ("sensordata", "qacc")  # of the step's forward pass, as mjwarp.step leaves them
# Derived quantities of the step's forward pass (the pre-integration state), as mjwarp.step leaves them too: mjlab's
# terminations and rewards read them one substep stale, before the post-step refresh (`ManagerBasedRlEnv.step`)
DERIVED = (
    "xpos",
    "xquat",
    "xmat",
    "xipos",
    "ximat",
    "cvel",
    "subtree_com",
    "ten_length",
    "ten_velocity",
    "actuator_length",
    "actuator_velocity",
    "actuator_force",
    "qfrc_actuator",
)
W = mujoco.mjtWarning
BAD_STATE_WARNINGS = (int(W.mjWARN_BADQPOS), int(W.mjWARN_BADQVEL), int(W.mjWARN_BADQACC))  # the C engine resets


def default_threads() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


class _CLibrary:
    """The C calls of a substep. `mj_step` (~150 us on MyoLeg) through `ctypes.CDLL`, which releases the GIL, so
    the threads step in parallel; the short copies (`mj_setState`, `mj_getState`, `memmove`: ~1 us each) through
    `ctypes.PyDLL`, which keeps it: released and taken back around every short call, the GIL's hand-offs between the
    threads cost more than the calls (64 worlds, 2 threads: 6.2 ms a substep with every call releasing it, 5.3 ms
    like this, 8.7 ms on one thread)."""

    def __init__(self):
        folder = os.path.dirname(mujoco.__file__)
        name = next(f for f in sorted(os.listdir(folder)) if f.startswith("libmujoco.so"))
        path = os.path.join(folder, name)  # the library the bindings loaded: one global MuJoCo state
        ptr = ctypes.c_void_p
        self.mj_step = ctypes.CDLL(path).mj_step
        self.mj_step.argtypes, self.mj_step.restype = [ptr, ptr], None
        held = ctypes.PyDLL(path)
        self.mj_setState, self.mj_getState = held.mj_setState, held.mj_getState
        for f in (self.mj_setState, self.mj_getState):
            f.argtypes, f.restype = [ptr, ptr, ptr, ctypes.c_uint], None
        self.memmove = ctypes.PyDLL(None).memmove  # libc's, through the process's own symbols
        self.memmove.argtypes, self.memmove.restype = [ptr, ptr, ctypes.c_size_t], ptr


def _view(sim: "Simulation", name: str) -> np.ndarray:
    """A (nworld, n) numpy view of a Warp data field (host memory on the CPU device: no copy)."""
    base = wp.to_torch(getattr(sim.wp_data, name)).numpy()
    view = base.reshape(sim.num_envs, -1)
    if not np.shares_memory(view, base):
        raise RuntimeError(f"Warp field {name} is not contiguous: a numpy view of it would be a copy")
    return view


class CMujocoPhysics:
    """`sim.step()` and `sim.reset()` of an mjlab `Simulation` on the CPU device through C MuJoCo (module
    docstring). `install` replaces the two methods on the instance; everything else is mjlab's."""

    def __init__(self, sim: "Simulation", threads: int | None = None):
        if sim.wp_device.is_cuda:
            raise ValueError("the C MuJoCo engine is for the CPU device; CUDA runs MuJoCo Warp")
        self.sim, self.model = sim, sim.mj_model
        self.lib = _CLibrary()
        self.threads = max(1, min(threads or default_threads(), sim.num_envs))
        self.datas = [mujoco.MjData(self.model) for _ in range(sim.num_envs)]
        self.spec_in = sum(int(bit) for _, bit in STATE_IN)
        self.spec_out = sum(int(bit) for _, bit in STATE_OUT)
        n = sim.num_envs
        self.state_in = np.zeros((n, mujoco.mj_stateSize(self.model, self.spec_in)))
        self.state_out = np.zeros((n, mujoco.mj_stateSize(self.model, self.spec_out)))
        # the Warp arrays themselves, and float64 rows per world for what each step's forward pass leaves
        self.views = {name: _view(sim, name) for name in (*(f for f, _ in STATE_IN), *FORWARD_OUT, *DERIVED)}
        self.columns = self._columns()
        self.forward = {f: np.zeros((n, self.views[f].shape[1])) for f in (*FORWARD_OUT, *DERIVED)}
        for f, buf in self.forward.items():
            if buf[0].nbytes != getattr(self.datas[0], f).nbytes:
                raise RuntimeError(
                    f"{f}: Warp holds {buf.shape[1]} values a world, C MuJoCo {getattr(self.datas[0], f).size}"
                )
        self.warnings = [d.warning.number for d in self.datas]  # live views of the warning counters
        self.warned = np.zeros((n, len(BAD_STATE_WARNINGS)), dtype=np.int64)
        self.diverged = 0
        self.chunks = np.array_split(np.arange(n), self.threads)
        self.pool = ThreadPoolExecutor(self.threads, thread_name_prefix="mujoco") if self.threads > 1 else None
        self._qpos0 = self.model.qpos0.copy()
        self._eq_active0 = self.model.eq_active0.astype(np.float64)
        self._step_pointers = [
            (
                self.model._address,
                d._address,
                self.state_in[w].ctypes.data,
                self.state_out[w].ctypes.data,
                [(buf[w].ctypes.data, (a := getattr(d, f)).ctypes.data, a.nbytes) for f, buf in self.forward.items()],
            )
            for w, d in enumerate(self.datas)
        ]

    def _columns(self) -> dict[str, slice]:
        """Each STATE_IN field's columns in the packed state (STATE_OUT is its prefix, packed alike)."""
        out, start = {}, 0
        for name, _ in STATE_IN:
            width = self.views[name].shape[1]
            out[name] = slice(start, start + width)
            start += width
        if start != self.state_in.shape[1]:
            raise RuntimeError(f"state layout {start} values, mj_stateSize {self.state_in.shape[1]}")
        return out

    # -- the substep ---------------------------------------------------------------------------------------

    def _step_worlds(self, worlds: np.ndarray) -> None:
        lib, spec_in, spec_out = self.lib, self.spec_in, self.spec_out
        for w in worlds:
            m, d, state_in, state_out, forward = self._step_pointers[w]
            lib.mj_setState(m, d, state_in, spec_in)
            lib.mj_step(m, d)
            lib.mj_getState(m, d, state_out, spec_out)
            for dst, src, nbytes in forward:
                lib.memmove(dst, src, nbytes)

    def step(self) -> None:
        for name, _ in STATE_IN:
            self.state_in[:, self.columns[name]] = self.views[name]
        if self.pool is None:
            self._step_worlds(self.chunks[0])
        else:
            list(self.pool.map(self._step_worlds, self.chunks))
        for name, _ in STATE_OUT:
            self.views[name][:] = self.state_out[:, self.columns[name]]
        for name, buf in self.forward.items():
            self.views[name][:] = buf
        self._mark_diverged()

    def _mark_diverged(self) -> None:
        counts = np.stack([w[list(BAD_STATE_WARNINGS)] for w in self.warnings])
        bad = (counts > self.warned).any(axis=1)
        if bad.any():
            self.warned[:] = counts
            self.views["qpos"][bad] = np.nan
            self.views["qvel"][bad] = np.nan
            self.diverged += int(bad.sum())

    # -- reset ----------------------------------------------------------------------------------------------

    def reset(self, env_ids=None) -> None:
        """What `mjwarp.reset_data` writes, for the worlds `env_ids` (None: all)."""
        rows = slice(None) if env_ids is None else np.asarray(env_ids.cpu() if hasattr(env_ids, "cpu") else env_ids)
        v = self.views
        v["qpos"][rows] = self._qpos0
        v["eq_active"][rows] = self._eq_active0
        for name in ("time", "qvel", "act", "qacc_warmstart", "ctrl", "qfrc_applied", "xfrc_applied", *FORWARD_OUT):
            v[name][rows] = 0.0
        for name in ("act_dot", "userdata"):
            field = getattr(self.sim.wp_data, name, None)
            if field is not None and field.size:
                _view(self.sim, name)[rows] = 0.0

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True)


def install_cpu_engine(sim: "Simulation", engine: str = "mujoco", threads: int | None = None) -> CMujocoPhysics | None:
    """On the CPU device with `engine` "mujoco": the substeps and resets of `sim` in C MuJoCo (`CMujocoPhysics`,
    kept as `sim.cpu_engine`); "warp" or a CUDA device: nothing changes. Install before `physics.install_refresh`,
    which wraps `sim.step`."""
    if engine not in ENGINES:
        raise ValueError(f"cpu engine must be one of {ENGINES}, got {engine!r}")
    if engine == "warp" or sim.wp_device.is_cuda:
        return None
    physics = CMujocoPhysics(sim, threads)
    nan_guard = sim.nan_guard

    def step() -> None:
        with nan_guard.watch(sim.data):
            physics.step()

    sim.step, sim.reset = step, physics.reset
    sim.cpu_engine = physics
    return physics
