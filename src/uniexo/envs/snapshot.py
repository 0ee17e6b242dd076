"""The mutable state of a running env as a dict of tensors, so training can stop and resume exactly.

A resumed PPO run only reproduces the uninterrupted one bit for bit if its next rollout starts
from the same env state. That state is (a) the integration state of every world (the MuJoCo
fields one physics step reads: positions, velocities, activations, controls, the solver's warm
start, applied forces, time) and (b) every tensor the managers and their terms keep between steps
(episode counters, the motion command's clip and frame, previous actions, push timers, ...).
Derived quantities are not saved: restoring marks them stale and the next read recomputes them.

(b) is collected by walking the managers' attributes rather than from a list, so a buffer that
mjlab or a term adds later is saved without anyone remembering to add it here.
"""

from __future__ import annotations

import random
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
import warp as wp

from uniexo.envs.physics import ensure_fresh

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv

# MuJoCo Warp data fields one step reads (everything else is recomputed from them).
SIM_FIELDS = (
    "qpos",
    "qvel",
    "act",
    "ctrl",
    "qacc_warmstart",
    "time",
    "xfrc_applied",
    "qfrc_applied",
    "mocap_pos",
    "mocap_quat",
)
MANAGERS = (
    "action_manager",
    "command_manager",
    "event_manager",
    "reward_manager",
    "termination_manager",
    "observation_manager",
    "curriculum_manager",
    "metrics_manager",
)
SKIP = {"_env", "env", "cfg", "sim", "scene", "library"}  # back-references and constants (the motion library)


def _walk(obj: Any, prefix: str, out: dict[str, Any], seen: set[int], depth: int) -> None:
    if id(obj) in seen or depth < 0:
        return
    seen.add(id(obj))
    attrs = vars(obj) if hasattr(obj, "__dict__") else {}
    for name, value in attrs.items():
        if name in SKIP:
            continue
        key = f"{prefix}.{name}"
        if isinstance(value, torch.Tensor):
            out[key] = value
        elif isinstance(value, dict):
            for k, v in value.items():
                if isinstance(v, torch.Tensor):
                    out[f"{key}[{k}]"] = v
                elif _is_term(v):
                    _walk(v, f"{key}[{k}]", out, seen, depth - 1)
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                if _is_term(v):
                    _walk(v, f"{key}[{i}]", out, seen, depth - 1)
                elif hasattr(v, "func") and _is_term(v.func):  # class-based terms live in their cfg's func
                    _walk(v.func, f"{key}[{i}].func", out, seen, depth - 1)


def _is_term(v: Any) -> bool:
    mod = type(v).__module__
    return hasattr(v, "__dict__") and (
        mod.startswith("mjlab.managers") or mod.startswith("uniexo.envs") or mod.startswith("mjlab.envs.mdp")
    )


def env_tensors(env: "ManagerBasedRlEnv") -> dict[str, torch.Tensor]:
    """Every tensor the env's managers and terms keep, by attribute path (live references)."""
    out: dict[str, torch.Tensor] = {}
    seen: set[int] = set()
    for name in MANAGERS:
        manager = getattr(env, name, None)
        if manager is not None:
            _walk(manager, name, out, seen, depth=3)
    out["episode_length_buf"] = env.episode_length_buf
    return out


def env_state_dict(env: "ManagerBasedRlEnv") -> dict[str, Any]:
    """A copy of the env's mutable state (see the module docstring) plus the RNG states it draws from."""
    state: dict[str, Any] = {
        "sim": {f: v.clone() for f, v in sim_tensors(env).items()},
        "tensors": {k: v.clone() for k, v in env_tensors(env).items()},
        "common_step_counter": int(env.common_step_counter),
        "rng": rng_state(),
    }
    return state


def load_env_state_dict(env: "ManagerBasedRlEnv", state: dict[str, Any]) -> None:
    """Write a saved state back in place (the tensors others hold references to stay the same objects)."""
    sim = sim_tensors(env)
    for f, v in state["sim"].items():
        sim[f].copy_(v)
    live = env_tensors(env)
    missing = sorted(set(state["tensors"]) ^ set(live))
    if missing:
        raise ValueError(f"env state does not match this env: differing buffers {missing[:5]}")
    for k, v in state["tensors"].items():
        live[k].copy_(v)
    env.common_step_counter = state["common_step_counter"]
    command = env.command_manager.get_term("motion") if "motion" in getattr(env.command_manager, "_terms", {}) else None
    if command is not None and hasattr(command, "version"):
        command.version += 1  # invalidates TrackingState's per-version cache
    env.sim.forward()  # derived quantities (deferred where the refresh is installed) ...
    # ... now: MuJoCo Warp's connect constraints (the exo's cuffs) read the com velocities of the previous forward
    # pass, so a restored state steps exactly only after one (tests/envs/test_exo_env.py, snapshot test)
    ensure_fresh(env.sim)
    set_rng_state(state["rng"])


def sim_tensors(env: "ManagerBasedRlEnv") -> dict[str, torch.Tensor]:
    """Live torch views of the MuJoCo Warp fields in SIM_FIELDS (vector types get a trailing axis)."""
    data = env.sim.wp_data
    return {f: wp.to_torch(getattr(data, f)) for f in SIM_FIELDS if getattr(data, f, None) is not None}


def rng_state() -> dict[str, Any]:
    return {
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
        "numpy": _numpy_state_as_data(np.random.get_state()),
        "python": random.getstate(),
    }


def _numpy_state_as_data(state: tuple) -> dict[str, Any]:
    """numpy's legacy RNG state as tensors and numbers (a checkpoint loads with `weights_only=True`)."""
    name, keys, pos, has_gauss, cached = state
    return {
        "name": name,
        "keys": torch.from_numpy(keys.astype("int64")),
        "pos": int(pos),
        "has_gauss": int(has_gauss),
        "cached": float(cached),
    }


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    if state["cuda"] and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    s = state["numpy"]
    if isinstance(s, dict):
        s = (s["name"], s["keys"].numpy().astype(np.uint32), s["pos"], s["has_gauss"], s["cached"])
    np.random.set_state(s)
    random.setstate(state["python"])
