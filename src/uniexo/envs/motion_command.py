"""The reference-motion command: retarget/stitch clips on the device, sampled per env at reset.

All clips are concatenated into flat per-frame tensors, so looking up the current and future
reference frames of every env is one gather (`ReferenceLibrary.table[frame_index]`). A reset
samples a clip (weighted by its length, so every second of motion is equally likely) and a start
frame, and writes that frame's root pose and 28 joint angles (and velocities) into the simulation:
reference state initialisation. The per-env skill label of the current frame (`SKILL_ID`) is kept
for distillation, which routes each env to its own skill's expert.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from mjlab.managers.command_manager import CommandTerm, CommandTermCfg

from uniexo.envs import frames
from uniexo.envs.buffers import fill_rows
from uniexo.envs.layout import FUTURE_STEP_S, NUM_FUTURE_FRAMES
from uniexo.errors import InputError
from uniexo.model.myoleg import JOINT_NAMES, TRACKED_BODIES
from uniexo.motion.schema import FPS, MotionClip, read_motion
from uniexo.motion.skills import ALL_LABELS, SKILL_ID

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv

log = logging.getLogger(__name__)

NB = len(TRACKED_BODIES)
NJ = len(JOINT_NAMES)
# Columns of `ReferenceLibrary.table` (per frame, world frame): body positions, body 6D
# orientations, body velocities, joint angles, joint velocities.
POS = slice(0, 3 * NB)
ROT = slice(POS.stop, POS.stop + 6 * NB)
VEL = slice(ROT.stop, ROT.stop + 3 * NB)
Q = slice(VEL.stop, VEL.stop + NJ)
QD = slice(Q.stop, Q.stop + NJ)
TABLE_WIDTH = QD.stop


def _skill_ids(clip: MotionClip, where: str) -> np.ndarray:
    unknown = sorted(set(clip.skill.tolist()) - set(ALL_LABELS))
    if unknown:
        raise InputError(
            where, f"clip {clip.clip_id}: unknown skill labels {unknown}, expected {ALL_LABELS}", field="skill"
        )
    return np.array([SKILL_ID[s] for s in clip.skill], dtype=np.int64)


@dataclass
class ReferenceLibrary:
    """Every clip's frames as flat device tensors."""

    clip_names: list[str]
    clip_start: torch.Tensor  # (C,) first flat frame of each clip
    clip_length: torch.Tensor  # (C,) frames
    table: torch.Tensor  # (F, TABLE_WIDTH) see POS/ROT/VEL/Q/QD
    root_pos: torch.Tensor  # (F, 3)
    root_quat: torch.Tensor  # (F, 4)
    root_linvel: torch.Tensor  # (F, 3) world
    root_angvel: torch.Tensor  # (F, 3) world
    skill: torch.Tensor  # (F,) SKILL_ID of each frame

    @property
    def num_clips(self) -> int:
        return len(self.clip_names)

    @staticmethod
    def from_clips(clips: Sequence[MotionClip], device: str, where: str = "motion") -> "ReferenceLibrary":
        if not clips:
            raise InputError(where, "no motion clips to track (check the motion files and the skills filter)")
        t0 = time.perf_counter()
        rows, roots, skills, lengths = [], [], [], []
        for i, c in enumerate(clips):
            c.check(where)
            if c.num_frames < 2:
                raise InputError(
                    where, f"clip {c.clip_id} has {c.num_frames} frame(s); at least 2 are needed", field="frame"
                )
            T = c.num_frames
            # Orientations come with the clip (computed once at retarget/stitch), never recomputed here.
            rows.append(
                np.concatenate(
                    [c.body_pos.reshape(T, -1), c.body_rot6d.reshape(T, -1), c.body_vel.reshape(T, -1), c.q, c.qd],
                    axis=1,
                ).astype(np.float32)
            )
            roots.append(
                np.concatenate([c.root_pos, c.root_quat, c.root_linvel, c.root_angvel], axis=1).astype(np.float32)
            )
            skills.append(_skill_ids(c, where))
            lengths.append(T)
            if (i + 1) % 200 == 0:
                log.info("reference library: %d/%d clips (%.0f s)", i + 1, len(clips), time.perf_counter() - t0)
        lengths_np = np.array(lengths, dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(lengths_np)[:-1]])
        root = torch.as_tensor(np.concatenate(roots), device=device)
        lib = ReferenceLibrary(
            clip_names=[c.clip_id for c in clips],
            clip_start=torch.as_tensor(starts, device=device),
            clip_length=torch.as_tensor(lengths_np, device=device),
            table=torch.as_tensor(np.concatenate(rows), device=device),
            root_pos=root[:, 0:3].contiguous(),
            root_quat=root[:, 3:7].contiguous(),
            root_linvel=root[:, 7:10].contiguous(),
            root_angvel=root[:, 10:13].contiguous(),
            skill=torch.as_tensor(np.concatenate(skills), device=device),
        )
        log.info(
            "reference library: %d clips, %d frames on %s (%.1f s)",
            lib.num_clips,
            int(lengths_np.sum()),
            device,
            time.perf_counter() - t0,
        )
        return lib


def load_clips(paths: Sequence[str | Path], skills: Sequence[str] | None = None) -> list[MotionClip]:
    """Clips of the given retarget/stitch Parquet files; with `skills`, only clips whose every frame
    label is one of them (include "stand" to keep standing clips)."""
    if skills is not None:
        bad = sorted(set(skills) - set(ALL_LABELS))
        if bad:
            raise InputError(
                "imitation task config", f"unknown skills {bad}, expected a subset of {ALL_LABELS}", field="skills"
            )
    clips: list[MotionClip] = []
    for p in paths:
        for c in read_motion(p):
            if skills is None or set(c.skill.tolist()) <= set(skills):
                clips.append(c)
    if not clips:
        raise InputError(
            ", ".join(map(str, paths)) or "imitation task config",
            f"no clips match skills {list(skills) if skills else 'any'}",
            field="motion_files",
        )
    return clips


@dataclass(kw_only=True)
class MotionCommandCfg(CommandTermCfg):
    """Reference-motion command. `clips` (already loaded) wins over `motion_files`."""

    motion_files: tuple[str, ...] = ()
    skills: tuple[str, ...] | None = None
    clips: list[MotionClip] | None = field(default=None, repr=False)
    entity_name: str = "robot"
    root_body: str = "Full Body"
    resampling_time_range: tuple[float, float] = (1.0e9, 1.0e9)

    def build(self, env: "ManagerBasedRlEnv") -> "MotionCommand":
        return MotionCommand(self, env)


class MotionCommand(CommandTerm):
    """Per-env clip, frame and derived reference quantities; see the module docstring."""

    cfg: MotionCommandCfg

    def __init__(self, cfg: MotionCommandCfg, env: "ManagerBasedRlEnv"):
        super().__init__(cfg, env)
        clips = cfg.clips if cfg.clips is not None else load_clips(cfg.motion_files, cfg.skills)
        self.library = ReferenceLibrary.from_clips(
            clips, self.device, where=", ".join(cfg.motion_files) or "motion clips"
        )
        mj = env.sim.mj_model
        prefix = f"{cfg.entity_name}/"
        self.qpos_adr = torch.tensor([mj.jnt_qposadr[mj.joint(prefix + n).id] for n in JOINT_NAMES], device=self.device)
        self.qvel_adr = torch.tensor([mj.jnt_dofadr[mj.joint(prefix + n).id] for n in JOINT_NAMES], device=self.device)
        root_joint = [
            j for j in range(mj.njnt) if mj.jnt_type[j] == 0 and mj.jnt_bodyid[j] == mj.body(prefix + cfg.root_body).id
        ]
        if len(root_joint) != 1:
            raise InputError("model", f"expected one free joint on body {cfg.root_body!r}", field="root_body")
        self.root_qadr = int(mj.jnt_qposadr[root_joint[0]])
        self.root_vadr = int(mj.jnt_dofadr[root_joint[0]])
        self.env_origins = env.scene.env_origins
        n = self.num_envs
        self.clip = torch.zeros(n, dtype=torch.long, device=self.device)
        self.frame = torch.zeros(n, dtype=torch.long, device=self.device)  # frame within the clip
        # Per-env copies of the clip's start and length, refreshed at resample (saves gathers per step).
        self.env_clip_start = torch.zeros(n, dtype=torch.long, device=self.device)
        self.env_clip_length = torch.full((n,), 2, dtype=torch.long, device=self.device)
        self._num_frames = int(self.library.clip_length.sum())
        self._placed: torch.Tensor | None = None  # (num_envs,) clips the next reset starts at frame 0 (`place`)
        self._offsets = torch.arange(NUM_FUTURE_FRAMES + 1, device=self.device) * round(FUTURE_STEP_S * FPS)
        self.version = 0  # bumped whenever the reference or the sim state it pairs with changes
        self._q_full_idx = torch.cat(
            [torch.arange(self.root_qadr, self.root_qadr + 7, device=self.device), self.qpos_adr]
        )
        self._v_full_idx = torch.cat(
            [torch.arange(self.root_vadr, self.root_vadr + 6, device=self.device), self.qvel_adr]
        )

    # Reference lookups -------------------------------------------------------------------

    @property
    def command(self) -> torch.Tensor:
        """Current reference joint angles and velocities (the generic mjlab command view)."""
        return self.library.table[self.flat_frame, Q.start : QD.stop]

    @property
    def flat_frame(self) -> torch.Tensor:
        return self.env_clip_start + self.frame

    @property
    def clip_length(self) -> torch.Tensor:
        return self.env_clip_length

    @property
    def skill_id(self) -> torch.Tensor:
        """(num_envs,) SKILL_ID of each env's current reference frame."""
        return self.library.skill[self.flat_frame]

    @property
    def phase(self) -> torch.Tensor:
        return self.frame.to(torch.float32) / (self.clip_length - 1).to(torch.float32)

    @property
    def at_end(self) -> torch.Tensor:
        return self.frame >= self.clip_length - 1

    def window(self) -> torch.Tensor:
        """(num_envs, 1 + NUM_FUTURE_FRAMES, TABLE_WIDTH): the current frame and the future frames
        (+0.2 s steps, clamped at the clip's last frame); positions without the env origin."""
        frame = torch.minimum(self.frame[:, None] + self._offsets[None, :], (self.env_clip_length - 1)[:, None])
        return self.library.table[self.env_clip_start[:, None] + frame]

    # CommandTerm hooks ---------------------------------------------------------------------

    def _update_metrics(self) -> None:
        pass

    def reset(self, env_ids: torch.Tensor | slice | None) -> dict[str, float]:
        """The base class's reset (no metrics to log) with a sync-free counter reset."""
        assert isinstance(env_ids, torch.Tensor)
        fill_rows(self.command_counter, env_ids, 0)
        self._resample(env_ids)
        return {}

    def compute(self, dt, env_ids: torch.Tensor | None = None) -> None:
        """Advance the reference one frame. Clips end in a time-out, never in a timer resample, so
        the base class's timer check (a `nonzero()`, i.e. a device sync every step) is skipped."""
        self._update_command(env_ids)

    def place(self, clips: torch.Tensor | None) -> None:
        """The next resets start env i on clip `clips[i]` at frame 0 instead of a sampled start (`None`: sample
        again). Evaluation places its episodes this way, so they start through the env's own reset, exactly as
        training's do (state written, derived quantities refreshed, the reference advanced one frame)."""
        self._placed = None if clips is None else clips.to(self.device, torch.long)

    def _resample_command(self, env_ids: torch.Tensor) -> None:
        if self._placed is not None:
            clip = self._placed[env_ids]
            start = torch.zeros_like(clip)
        else:
            # A uniform flat frame picks its clip with probability proportional to the clip's length
            # (and a uniform start within it); randint + searchsorted is cheaper than multinomial.
            flat = torch.randint(0, self._num_frames, (len(env_ids),), device=self.device)
            clip = torch.searchsorted(self.library.clip_start, flat, right=True) - 1
            start = flat - self.library.clip_start[clip]
        length = self.library.clip_length[clip]
        self.clip[env_ids] = clip
        self.env_clip_start[env_ids] = self.library.clip_start[clip]
        self.env_clip_length[env_ids] = length
        self.frame[env_ids] = torch.minimum(start, length - 2)
        self.write_reference_state(env_ids)

    def write_reference_state(self, env_ids: torch.Tensor) -> None:
        """Reference state initialisation: root pose + 28 joints (and velocities) of the current
        frame; activations stay as the sim reset left them (zero)."""
        f = self.env_clip_start[env_ids] + self.frame[env_ids]
        lib = self.library
        quat = lib.root_quat[f]
        qpos = torch.cat([lib.root_pos[f] + self.env_origins[env_ids], quat, lib.table[f, Q]], dim=1)
        # MuJoCo's free joint takes the angular velocity in the body frame.
        qvel = torch.cat(
            [lib.root_linvel[f], frames.quat_rotate_inverse(quat, lib.root_angvel[f]), lib.table[f, QD]], dim=1
        )
        data = self._env.sim.data
        data.qpos[env_ids[:, None], self._q_full_idx[None, :]] = qpos
        data.qvel[env_ids[:, None], self._v_full_idx[None, :]] = qvel
        self.version += 1

    def _update_command(self, env_ids: torch.Tensor | None) -> None:
        if env_ids is None:
            self.frame += 1
        else:
            self.frame[env_ids] += 1
        torch.minimum(self.frame, self.env_clip_length - 1, out=self.frame)
        self.version += 1
