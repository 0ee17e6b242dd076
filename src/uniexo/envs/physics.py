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
    """Body poses, com velocities, tendon and actuator lengths/velocities, actuator forces.

    `fwd_velocity` would add passive forces and the bias (rne) pass, which no observation reads,
    so its two velocity kernels are launched directly (mujoco-warp 3.11 internals, pinned).
    """
    import mujoco_warp as mjwarp
    import warp as wp
    from mujoco_warp._src import forward as fw

    mjwarp.fwd_kinematics(m, d)
    mjwarp.transmission(m, d)
    wp.launch(fw._actuator_velocity, dim=(d.nworld, m.nu),
              inputs=[d.qvel, d.moment_rownnz, d.moment_rowadr, d.moment_colind, d.actuator_moment],
              outputs=[d.actuator_velocity], block_dim=m.block_dim.actuator_velocity)
    wp.launch(fw._tendon_velocity, dim=(d.nworld, m.ntendon),
              inputs=[m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind, d.qvel, d.ten_J], outputs=[d.ten_velocity])
    mjwarp.com_vel(m, d)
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
