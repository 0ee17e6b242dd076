"""The unified policy of Eq. 6: paper sizes, the latent carried per env and reset to zeros on partial
resets, sampled vs mean latent, rsl_rl PPO storage replaying trajectories from the saved latent, and the
ONNX export (latent as input and output) equal to the torch model."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torch import nn

SIZES = {"proprio": 6, "reference": 5, "scan": 3}
GROUPS = {"actor": ["proprio", "reference", "scan"], "critic": ["proprio", "reference", "scan"]}


def _obs(n=4, seed=0, sizes=SIZES):
    g = torch.Generator().manual_seed(seed)
    return TensorDict({k: torch.randn(n, s, generator=g) for k, s in sizes.items()}, batch_size=[n])


def _tiny(**kw):
    from uniexo.policies.unified import UnifiedModel

    torch.manual_seed(0)
    args = dict(latent_dim=3, encoder_hidden_dims=(8,), hidden_dims=(8, 8), init_std=0.3)
    return UnifiedModel(_obs(), GROUPS, "actor", 2, **{**args, **kw})


def test_paper_sizes():
    from uniexo.policies.unified import UnifiedModel

    sizes = {"proprio": 471, "reference": 886, "scan": 117}
    m = UnifiedModel(_obs(2, sizes=sizes), {"actor": list(sizes)}, "actor", 80)
    enc = [x for x in m.encoder if isinstance(x, nn.Linear)]
    dec = [x for x in m.decoder if isinstance(x, nn.Linear)]
    assert enc[0].in_features == 886 + 32 and [x.out_features for x in enc] == [1024, 512, 64]
    assert dec[0].in_features == 471 + 117 + 32 and [x.out_features for x in dec] == [
        2048,
        1536,
        1024,
        1024,
        512,
        512,
        80,
    ]
    for net, n in ((m.encoder, 2), (m.decoder, 6)):
        assert sum(isinstance(x, nn.LayerNorm) for x in net) == n and sum(isinstance(x, nn.SiLU) for x in net) == n
    assert m.is_recurrent and m.sample_latent and "obs_normalizer._mean" in m.state_dict()
    assert m.obs_groups == ["reference", "proprio", "scan"]


def test_latent_is_carried_and_zero_reset_only_for_done_envs():
    m = _tiny().eval()
    assert m.get_hidden_state() is None
    o1, o2 = _obs(seed=1), _obs(seed=2)
    a1 = m(o1)
    z1 = m.get_hidden_state().clone()
    enc, dec = m.split_inputs(o1)
    _, mu, _, _ = m.latent_step(enc, dec, torch.zeros(4, 3), sample=False)
    assert z1.shape == (1, 4, 3) and torch.equal(z1[0], mu) and z1.abs().sum() > 0  # deterministic: z = mu

    a2 = m(o2)  # carries z1
    enc2, dec2 = m.split_inputs(o2)
    assert torch.equal(a2, m.latent_step(enc2, dec2, z1[0], sample=False)[0])
    assert not torch.allclose(a2, m.latent_step(enc2, dec2, torch.zeros(4, 3), sample=False)[0])

    z2 = m.get_hidden_state().clone()
    m.reset(torch.tensor([1, 0, 0, 1]))
    z = m.get_hidden_state()
    assert torch.equal(z[0, [0, 3]], torch.zeros(2, 3)) and torch.equal(z[0, [1, 2]], z2[0, [1, 2]])
    a3 = m(o1)
    fresh = _tiny().eval()
    fresh.load_state_dict(m.state_dict())
    assert torch.equal(a3[[0, 3]], fresh(o1)[[0, 3]])  # done envs start again from zeros
    assert not torch.allclose(a3[[1, 2]], fresh(o1)[[1, 2]])

    m.reset()  # a full reset: zeros again
    assert m.get_hidden_state() is None and torch.equal(m(o1), a1)
    with pytest.raises(ValueError, match="call reset"):
        m(_obs(3))


def test_sampled_latent_when_stochastic_and_mean_otherwise():
    o = _obs()
    m = _tiny()
    m(o)
    z_mean = m.get_hidden_state().clone()
    m.reset()
    m(o, stochastic_output=True)
    assert not torch.allclose(m.get_hidden_state(), z_mean)
    m.reset()
    torch.manual_seed(1)
    first = m(o)
    m.reset()
    torch.manual_seed(2)
    assert torch.equal(m(o), first)  # deterministic output: no sampling anywhere

    never = _tiny(sample_latent=False)
    never(o, stochastic_output=True)
    assert torch.equal(never.get_hidden_state(), z_mean)


def test_unroll_equals_stepping_with_resets():
    m = _tiny().eval()
    steps = [_obs(seed=s) for s in range(5)]
    dones = torch.tensor([[0, 0, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 0], [0, 1, 0, 0]])
    stepped = []
    for t, o in enumerate(steps):
        stepped.append(m(o))
        m.reset(dones[t])
    seq = TensorDict({k: torch.stack([o[k] for o in steps]) for k in SIZES}, batch_size=[5, 4])
    r = m.unroll(seq, dones)
    assert torch.allclose(r.actions, torch.stack(stepped), atol=1e-6)
    assert torch.equal(r.z_prev[2, 0], torch.zeros(3)) and torch.equal(r.z_prev[0], torch.zeros(4, 3))
    assert torch.equal(r.z_prev[1:], r.z[:-1].masked_fill(dones[:-1, :, None].bool(), 0.0))


def test_rsl_rl_ppo_storage_replays_trajectories_from_the_saved_latent():
    from rsl_rl.algorithms import PPO
    from rsl_rl.models import MLPModel
    from rsl_rl.storage import RolloutStorage

    from tests.rl.fake_env import FakeVecEnv

    env = FakeVecEnv(num_envs=4, num_actions=2, horizon=3)
    obs = env.get_observations()
    actor = _tiny(sample_latent=False, obs_normalization=False)  # rsl_rl's normaliser moves during the rollout
    critic = MLPModel(obs, GROUPS, "critic", 1, hidden_dims=(8,))
    storage = RolloutStorage("rl", 4, 7, obs, [2])
    alg = PPO(actor, critic, storage, num_learning_epochs=1, num_mini_batches=1, learning_rate=1e-3)
    with torch.inference_mode():
        for rollout in range(2):  # the second starts mid-episode (7 steps, horizon 3): a nonzero saved latent
            storage.clear()
            for _ in range(7):
                actions = alg.act(obs)
                obs, rew, dones, extras = env.step(actions)
                alg.process_env_step(obs, rew, dones, extras)
        alg.compute_returns(obs)
    saved = storage.saved_hidden_state_a[0]
    assert saved.shape == (7, 1, 4, 3) and saved[0].abs().min() > 0
    assert torch.equal(saved[2], torch.zeros(1, 4, 3))  # every env was done after step 1 (horizon 3)

    batch = next(storage.recurrent_mini_batch_generator(1, 1))
    assert batch.masks.shape[1] > 4  # trajectories split at the dones
    actor(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[0], stochastic_output=True)
    replayed = actor.get_output_log_prob(batch.actions)
    assert torch.allclose(replayed, batch.old_actions_log_prob.squeeze(-1), atol=1e-5)
    h0 = torch.zeros_like(batch.hidden_states[0])
    actor(batch.observations, masks=batch.masks, hidden_state=h0, stochastic_output=True)
    assert not torch.allclose(actor.get_output_log_prob(batch.actions), replayed, atol=1e-3)  # the latent matters

    before = [p.clone() for p in actor.encoder.parameters()]
    losses = alg.update()
    assert all(torch.isfinite(torch.tensor(v)) for v in losses.values())
    assert any(not torch.equal(a, b) for a, b in zip(before, actor.encoder.parameters(), strict=True))


def test_frozen_normaliser_keeps_its_statistics_through_rsl_rl_updates():
    m = _tiny(freeze_obs_normalization=True)
    learning = _tiny()
    before = {k: v.clone() for k, v in m.obs_normalizer.state_dict().items()}
    for model in (m, learning):
        model.update_normalization(_obs(16, seed=3))
    assert all(torch.equal(v, m.obs_normalizer.state_dict()[k]) for k, v in before.items())
    assert not torch.equal(learning.obs_normalizer._mean, before["_mean"])
    assert m.state_dict().keys() == learning.state_dict().keys()  # the same checkpoint format


def test_onnx_export_equals_torch(tmp_path):
    ort = pytest.importorskip("onnxruntime")
    from uniexo.policies.unified import export_onnx

    m = _tiny()
    m.update_normalization(_obs(64, seed=5))  # a non-trivial normaliser travels in the export
    m.eval()
    path = export_onnx(m, tmp_path / "unified.onnx")
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["reference", "proprio", "scan", "z_prev"]
    assert [o.name for o in sess.get_outputs()] == ["actions", "z"]
    o = _obs(6, seed=9)
    z_prev = torch.randn(6, 3)
    m.reset(hidden_state=z_prev.unsqueeze(0))
    actions = m(o)
    feed = {k: o[k].numpy() for k in ("reference", "proprio", "scan")} | {"z_prev": z_prev.numpy()}
    onnx_actions, onnx_z = sess.run(None, feed)
    assert abs(onnx_actions - actions.detach().numpy()).max() <= 1e-5
    assert abs(onnx_z - m.get_hidden_state()[0].detach().numpy()).max() <= 1e-5


def test_bf16_autocast_keeps_float32_outputs():
    m = _tiny()
    with torch.autocast("cpu", dtype=torch.bfloat16):
        a = m(_obs())
    assert a.dtype == torch.float32 and m.get_hidden_state().dtype == torch.float32


@pytest.mark.parametrize(
    "groups, kw, match",
    [
        ({"actor": ["proprio", "reference"]}, {}, r"missing \['scan'\]"),
        ({"actor": ["proprio", "reference", "scan"]}, {"decoder_groups": ("proprio",)}, r"unused \['scan'\]"),
        ({"actor": ["proprio", "reference", "scan"]}, {"encoder_groups": ("reference", "proprio")}, "overlap"),
    ],
)
def test_group_errors_name_the_groups(groups, kw, match):
    from uniexo.policies.unified import UnifiedModel

    with pytest.raises(ValueError, match=match):
        UnifiedModel(_obs(), groups, "actor", 2, latent_dim=3, encoder_hidden_dims=(8,), hidden_dims=(8,), **kw)
