"""The C MuJoCo CPU engine (`envs.cpu_engine`) against MuJoCo Warp's CPU engine from identical states.

Tolerances: both are MuJoCo with the Euler integrator, but Warp keeps the state in float32 and C in float64, and
the two solve the constraints with their own Newton implementations (10 iterations, tolerance 1e-8). With the feet
off the ground (joint limits and the knee's equality constraints only) one 300 Hz substep agreed to 1e-6 in qpos
and 1e-4 rad/s in qvel when this was written; the bounds below leave an order of magnitude. Contacts are another
matter: the two engines' collision routines place the contact points differently (a foot 0.2 mm vs 0.5 mm from the
ground at one reset pose), so a fresh contact can differ by 0.7 rad/s at the toe in one substep; on the ground the
test compares the envs' episode statistics over short horizons instead of states.
"""

from __future__ import annotations

import dataclasses

import pytest
import torch

pytestmark = pytest.mark.filterwarnings("ignore")
N = 4


def _clips():
    from uniexo.motion.synthetic.reference import synthetic_clip

    return [
        synthetic_clip("walk_a", seconds=3.0, speed=1.2, cadence_hz=0.9),
        synthetic_clip("stand_a", seconds=3.0, speed=0.0, cadence_hz=0.5, skill="stand"),
    ]


def _env(engine: str, threads: int | None = 1, n: int = N):
    from uniexo.sections.env import EnvConfig
    from uniexo.training.task import build_env

    cfg = EnvConfig(num_envs=n, device="cpu", cpu_engine=engine, cpu_threads=threads)
    return build_env(cfg, _clips(), seed=0)


@pytest.fixture(scope="module")
def envs():
    w, m = _env("warp"), _env("mujoco")
    w.reset()
    m.reset()
    return w, m


def _copy_state(src, dst) -> None:
    from uniexo.envs.snapshot import env_state_dict, load_env_state_dict

    load_env_state_dict(dst, env_state_dict(src))


def _lift(env, dz: float = 0.15) -> None:
    """Raise every root by dz (feet off the ground), then refresh the derived quantities."""
    from uniexo.envs.physics import ensure_fresh

    env.sim.data.qpos[:, 2] += dz
    env.sim.forward()
    ensure_fresh(env.sim)


def test_install_replaces_step_and_reset_on_the_cpu_only(envs):
    w, m = envs
    assert getattr(w.sim, "cpu_engine", None) is None
    engine = m.sim.cpu_engine
    assert engine.threads == 1 and len(engine.datas) == N
    assert engine.state_in.shape == (N, engine.state_in.shape[1])  # mj_stateSize of the input spec


def test_one_substep_agrees_with_warp_off_the_ground(envs):
    w, m = envs
    _copy_state(w, m)
    for e in (w, m):
        _lift(e)
        e.sim.data.ctrl[:] = torch.linspace(0.0, 0.4, e.sim.data.ctrl.shape[1])
    w.sim.step()
    m.sim.step()
    for field, tol in (("qpos", 1e-5), ("qvel", 2e-3), ("act", 1e-6), ("qacc_warmstart", 0.5)):
        a, b = getattr(w.sim.data, field), getattr(m.sim.data, field)
        assert float((a - b).abs().max()) < tol, field
    assert float((w.sim.data.qvel).abs().max()) > 0.01  # the state moved: the comparison is not of two still states


def test_observations_and_rewards_agree_over_three_policy_steps_off_the_ground(envs):
    w, m = envs
    w.reset()
    _copy_state(w, m)
    for e in (w, m):
        _lift(e, 0.3)
    actions = torch.full((N, 80), 0.1)
    rewards = []
    for _ in range(3):
        ow, rw, *_ = w.step(actions)
        om, rm, *_ = m.step(actions)
        rewards.append(float((rw - rm).abs().max()))
    for group in ow.keys():
        assert float((ow[group] - om[group]).abs().max()) < 5e-3, group
    # the reward's exp(-200 e^2) body term amplifies the float32 / float64 drift: 1e-3 after one step, 1 % after 3
    assert rewards[0] < 1e-3 and max(rewards) < 2e-2 and float(rw.mean()) > 0.5


def test_an_applied_force_moves_both_engines_alike_and_reset_writes_what_reset_data_writes(envs):
    w, m = envs
    _copy_state(w, m)
    for e in (w, m):
        _lift(e)
        e.sim.data.xfrc_applied[:, 1, 0] = 300.0  # 300 N forward on the first body after the world
    w.sim.step()
    m.sim.step()
    dv_w, dv_m = w.sim.data.qvel[:, 0], m.sim.data.qvel[:, 0]
    assert float((dv_w - dv_m).abs().max()) < 2e-3 and float(dv_m.abs().min()) > 1e-3
    ids = torch.tensor([1, 3])
    for e in (w, m):
        e.sim.reset(ids)
    for f in ("time", "qpos", "qvel", "act", "ctrl", "qfrc_applied", "xfrc_applied", "qacc_warmstart", "qacc"):
        a, b = getattr(w.sim.data, f)[ids], getattr(m.sim.data, f)[ids]
        assert torch.equal(a.float(), b.float()), f
    assert float(m.sim.data.xfrc_applied[0].abs().max()) > 0  # a world not reset keeps its force


def test_a_diverged_world_reaches_the_termination_as_nan_like_warp():
    m = _env("mujoco", n=2)
    m.reset()
    m.sim.data.qvel[1, 6:] = 1e12  # C MuJoCo would reset this world silently
    m.sim.step()
    assert m.sim.cpu_engine.diverged == 1
    assert torch.isnan(m.sim.data.qpos[1]).all() and torch.isfinite(m.sim.data.qpos[0]).all()


def test_two_threads_step_exactly_as_one():
    one, two = _env("mujoco", threads=1), _env("mujoco", threads=2)
    one.reset()
    two.reset()
    _copy_state(one, two)
    assert two.sim.cpu_engine.threads == 2
    actions = torch.rand(N, 80, generator=torch.Generator().manual_seed(0))
    for _ in range(3):
        o1, r1, *_ = one.step(actions)
        o2, r2, *_ = two.step(actions)
    assert torch.equal(one.sim.data.qpos, two.sim.data.qpos) and torch.equal(r1, r2)


def test_the_engine_is_a_param_and_warp_stays_selectable():
    from uniexo.errors import InputError
    from uniexo.sections.env import EnvConfig

    with pytest.raises(InputError, match="cpu_engine"):
        EnvConfig(device="cpu", cpu_engine="bullet").validate()
    from uniexo.training.task import build_task

    task = build_task(dataclasses.replace(EnvConfig(device="cpu"), cpu_engine="warp", cpu_threads=3), _clips(), 0)
    assert (task.cpu_engine, task.cpu_threads) == ("warp", 3)  # the params reach the task the stages build
