"""The post-step refresh of derived quantities behind mjlab's `Simulation.forward()`: cheaper, and deferred.

Cheaper: mjlab runs a full `mjwarp.forward` after the physics substeps so observations see current
kinematics. That repeats collision detection, constraint assembly and the constraint solve, which
none of the imitation observations read: they need body poses (kinematics), com velocities,
tendon lengths and velocities and actuator forces. `kinematic_refresh` computes exactly those.
Contacts, constraint forces and sensor values (the foot touch sensors) are then those of the last
physics substep's forward pass (one substep, 3.3 ms, old), like mjlab's own reward inputs.

Deferred: in `ManagerBasedRlEnv.step` the refresh is launched right before a line that reads a
value back from the device (`command_dt[reset_env_ids] = 0.0`), so the CPU sat idle for the whole
refresh (2.7 ms at 8192 envs on an H100) before it could queue the observation kernels.
`DeferredRefresh` makes `forward()` only mark the derived quantities stale; they are recomputed at
`sim.sense()` (which mjlab calls right before computing observations, in `step` and in `reset`) or
at the first read through `ensure_fresh` (the tracking terms), whichever comes first. A physics
step clears the mark, because `mj_step` recomputes them itself.
"""

from __future__ import annotations

import gc
from typing import TYPE_CHECKING

import mujoco_warp as mjwarp
import warp as wp
from mujoco_warp._src import forward as fw

if TYPE_CHECKING:
    from collections.abc import Callable

    from mjlab.sim.sim import Simulation


def _velocities(m, d) -> None:
    """The actuator and tendon velocity kernels of `fwd_velocity`, without its passive forces and
    bias (rne) pass, which no observation reads (mujoco-warp 3.11 internals, pinned)."""
    wp.launch(
        fw._actuator_velocity,
        dim=(d.nworld, m.nu),
        inputs=[d.qvel, d.moment_rownnz, d.moment_rowadr, d.moment_colind, d.actuator_moment],
        outputs=[d.actuator_velocity],
        block_dim=m.block_dim.actuator_velocity,
    )
    wp.launch(
        fw._tendon_velocity,
        dim=(d.nworld, m.ntendon),
        inputs=[m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind, d.qvel, d.ten_J],
        outputs=[d.ten_velocity],
    )


def kinematic_refresh_stages() -> "list[tuple[str, Callable]]":
    """The stages of `kinematic_refresh` in order, named (the benchmark times each)."""
    return [
        ("fwd_kinematics", mjwarp.fwd_kinematics),
        ("transmission", mjwarp.transmission),
        ("velocities", _velocities),
        ("com_vel", mjwarp.com_vel),
        ("fwd_actuation", mjwarp.fwd_actuation),
    ]


def kinematic_refresh(m, d) -> None:
    """Body poses, com velocities, tendon and actuator lengths/velocities, actuator forces."""
    for _, stage in kinematic_refresh_stages():
        stage(m, d)


def capture_refresh(sim: "Simulation", refresh) -> "Callable[[], None]":
    """`refresh(m, d)` as one call: a captured CUDA graph on GPU, the kernels themselves on CPU."""
    if not sim.use_cuda_graph:

        def run() -> None:
            with wp.ScopedDevice(sim.wp_device):
                refresh(sim.wp_model, sim.wp_data)

        return run

    enabled = gc.isenabled()
    gc.disable()  # a collection during capture would record destructor calls into the graph
    try:
        with wp.ScopedDevice(sim.wp_device), wp.ScopedCapture() as capture:
            refresh(sim.wp_model, sim.wp_data)
    finally:
        if enabled:
            gc.enable()
    graph = capture.graph

    def launch() -> None:
        with wp.ScopedDevice(sim.wp_device):
            wp.capture_launch(graph)

    return launch


class DeferredRefresh:
    """`sim.forward()` marks derived quantities stale; `flush()` (at `sim.sense()` or `ensure_fresh`)
    recomputes them; `sim.step()` clears the mark. See the module docstring for why."""

    def __init__(self, sim: "Simulation", launch: "Callable[[], None]"):
        self.launch = launch
        self.stale = False
        self.launches = 0
        step, sense = sim.step, sim.sense

        def forward() -> None:
            self.stale = True

        def step_() -> None:
            self.stale = False
            step()

        def sense_() -> None:
            self.flush()
            sense()

        sim.forward, sim.step, sim.sense = forward, step_, sense_
        sim.deferred_refresh = self

    def flush(self) -> None:
        if self.stale:
            self.stale = False
            self.launches += 1
            self.launch()


def install_refresh(sim: "Simulation", mode: str = "kinematic", defer: bool = True) -> None:
    """Put the task's refresh behind `sim.forward()`: `mode` "kinematic" (`kinematic_refresh`) or
    "full" (mjlab's own `mjwarp.forward`); `defer` as in `DeferredRefresh`."""
    if mode == "kinematic":
        launch = capture_refresh(sim, kinematic_refresh)
    elif mode == "full":
        launch = sim.forward
    else:
        raise ValueError(f"refresh must be 'kinematic' or 'full', got {mode!r}")
    if defer:
        DeferredRefresh(sim, launch)
    elif mode == "kinematic":
        sim.forward = launch


def ensure_fresh(sim: "Simulation") -> None:
    """Run a refresh that `sim.forward()` deferred, before reading derived quantities directly."""
    deferred = getattr(sim, "deferred_refresh", None)
    if deferred is not None:
        deferred.flush()
