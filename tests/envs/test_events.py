import pytest
import torch

from uniexo.envs.events import push_wrench


def test_push_above_the_com_adds_the_offset_moment():
    w = push_wrench(
        torch.tensor([[1.0, 0.0, 0.0]]), 240.0, torch.tensor([[0.0, 0.0, 0.9]]), torch.tensor([[0.0, 0.0, 0.8]])
    )
    # 60 N s over 0.25 s = 240 N at 0.1 m above the com: torque r x F = (0, 24, 0)
    assert torch.allclose(w, torch.tensor([[240.0, 0.0, 0.0, 0.0, 24.0, 0.0]]), atol=1e-5)


@pytest.fixture(scope="module")
def pushed_env():
    """2 envs with the push on, its period shortened to 10 policy steps (a 3-step push) so episodes are short."""
    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, make_imitation_env
    from uniexo.motion.synthetic.reference import synthetic_clip

    clips = [
        synthetic_clip("walk_a", 2.0, speed=1.0, skill="walk"),
        synthetic_clip("run_b", 1.5, speed=2.0, skill="run"),
    ]
    task = ImitationTaskConfig(
        num_envs=2, device="cpu", seed=3, push_impulse_ns=6.0, push_period_s=0.1, push_duration_s=0.03
    )
    e = make_imitation_env(task, clips)
    yield e
    e.close()


def _pushed_steps(env, resets: int, steps: int) -> list[list[bool]]:
    """Per episode, whether each of its first policy steps ran under a pelvis force: the force a step's physics
    uses is the one in `xfrc_applied` when `env.step` is called (mjlab writes it in the previous step's events)."""
    push = env.event_manager.get_term_cfg("push").func
    episodes: list[list[bool]] = []
    for _ in range(resets):
        env.reset()
        current = [[], []]
        for _ in range(steps):
            before = env.episode_length_buf.clone()
            on = env.sim.data.xfrc_applied[:, push.body, 0:3].norm(dim=-1) > 0
            for i in range(2):
                if before[i] == 0 and current[i]:  # auto-reset: a new episode began
                    episodes.append(current[i])
                    current[i] = []
                current[i].append(bool(on[i]))
            env.step(torch.zeros(2, 80))
        episodes += current
    return episodes


def test_the_first_period_of_every_episode_gets_one_push_at_a_varying_phase(pushed_env):
    """Paper "Robustness": a push every 2 s at a random gait phase, so the first period of every episode has
    exactly one (the term used to draw only when the step count reached a multiple of the period, which the
    first period never does: its first push was missing and later batches reused the previous batch's)."""
    push = pushed_env.event_manager.get_term_cfg("push").func
    assert (push.period, push.duration) == (10, 3)
    torch.manual_seed(0)
    episodes = _pushed_steps(pushed_env, resets=8, steps=push.period)
    full = [e for e in episodes if len(e) == push.period]
    assert len(full) >= 12
    starts = []
    for e in full:
        on = [k for k, pushed in enumerate(e) if pushed]
        assert len(on) == push.duration and on == list(range(on[0], on[0] + push.duration)), e  # one whole push
        assert 1 <= on[0] <= push.period - push.duration
        starts.append(on[0])
    assert len(set(starts)) >= 3  # the phase is drawn per episode, not carried over


def test_a_reset_clears_a_push_left_by_the_previous_episode(pushed_env):
    push = pushed_env.event_manager.get_term_cfg("push").func
    pushed_env.sim.data.xfrc_applied[:, push.body, 0] = 100.0
    pushed_env.reset()
    assert pushed_env.sim.data.xfrc_applied[:, push.body].abs().max() == 0.0
