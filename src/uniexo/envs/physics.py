"""A cheaper post-step refresh of derived quantities for mjlab's `Simulation.forward()`.

mjlab runs a full `mjwarp.forward` after the physics substeps so observations see current
kinematics. That repeats collision detection, constraint assembly and the constraint solve, which
none of the imitation observations read: they need body poses (kinematics), com velocities,
tendon lengths and velocities and actuator forces. `kinematic_refresh` computes exactly those.
Contacts, constraint forces and sensor values (the foot touch sensors) are then those of the last
physics substep's forward pass (one substep, 3.3 ms, old), like mjlab's own reward inputs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mjlab.sim.sim import Simulation


def kinematic_refresh(m, d) -> None:
    import mujoco_warp as mjwarp

    mjwarp.fwd_kinematics(m, d)
    mjwarp.transmission(m, d)
    mjwarp.fwd_velocity(m, d)
    mjwarp.fwd_actuation(m, d)


def install_kinematic_refresh(sim: "Simulation") -> None:
    """Make `sim.forward()` run `kinematic_refresh` (re-capturing its CUDA graph on GPU)."""
    import warp as wp

    def forward() -> None:
        with wp.ScopedDevice(sim.wp_device):
            if graph is not None:
                wp.capture_launch(graph)
            else:
                kinematic_refresh(sim.wp_model, sim.wp_data)

    graph = None
    if sim.use_cuda_graph:
        import gc

        enabled = gc.isenabled()
        gc.disable()
        try:
            with wp.ScopedDevice(sim.wp_device), wp.ScopedCapture() as capture:
                kinematic_refresh(sim.wp_model, sim.wp_data)
        finally:
            if enabled:
                gc.enable()
        graph = capture.graph
    sim.forward = forward
