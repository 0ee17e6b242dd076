"""Observation terms of the imitation task, one function per row of the layout table (layout.py)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from uniexo.envs import frames
from uniexo.envs.layout import SCAN_SHAPE
from uniexo.envs.state import TrackingState, body_state_obs, tracking_error_obs

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv

TOUCH_THRESHOLD_N = 1.0


def foot_contacts(env: "ManagerBasedRlEnv") -> torch.Tensor:
    s = TrackingState.of(env)
    return (env.sim.data.sensordata[:, s.touch_adr] > TOUCH_THRESHOLD_N).to(torch.float32)


def root_height_tilt(env: "ManagerBasedRlEnv") -> torch.Tensor:
    kin = TrackingState.of(env).kinematics()
    return torch.cat([kin.pos[:, 0, 2:3], frames.remove_yaw(kin.root_quat)], dim=1)


def body_state(env: "ManagerBasedRlEnv") -> torch.Tensor:
    return body_state_obs(TrackingState.of(env).kinematics())


def tendon_state(env: "ManagerBasedRlEnv") -> torch.Tensor:
    s = TrackingState.of(env)
    d = env.sim.data
    return torch.cat([d.ten_length[:, s.muscle_tendons], d.ten_velocity[:, s.muscle_tendons]], dim=1)


def actuator_forces(env: "ManagerBasedRlEnv") -> torch.Tensor:
    s = TrackingState.of(env)
    return env.sim.data.actuator_force[:, s.muscle_ids] * s.inv_peak_force


def tracking_error(env: "ManagerBasedRlEnv") -> torch.Tensor:
    s = TrackingState.of(env)
    return tracking_error_obs(s.kinematics(), s.errors(), s.window()[:, 0])


def reference_pose(env: "ManagerBasedRlEnv") -> torch.Tensor:
    return TrackingState.of(env).reference_obs()[0]


def future_frames(env: "ManagerBasedRlEnv") -> torch.Tensor:
    return TrackingState.of(env).reference_obs()[1]


def phase(env: "ManagerBasedRlEnv") -> torch.Tensor:
    return TrackingState.of(env).command.phase[:, None]


def previous_action(env: "ManagerBasedRlEnv", action_name: str = "muscles") -> torch.Tensor:
    return env.action_manager.get_term(action_name).processed_action


def height_scan_flat(env: "ManagerBasedRlEnv", ground_height: float = 0.0) -> torch.Tensor:
    """Pelvis height above a flat floor at every scan point (13 x 9 values all equal, Sec. III-B).

    Every result of the paper is on flat ground, where the ray-cast scan reduces to this; a terrain
    task swaps in a ray-cast term of the same size.
    """
    z = TrackingState.of(env).kinematics().pos[:, 0, 2:3] - ground_height
    return z.expand(-1, SCAN_SHAPE[0] * SCAN_SHAPE[1])
