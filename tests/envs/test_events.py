import torch

from uniexo.envs.events import push_wrench


def test_push_above_the_com_adds_the_offset_moment():
    w = push_wrench(
        torch.tensor([[1.0, 0.0, 0.0]]), 240.0, torch.tensor([[0.0, 0.0, 0.9]]), torch.tensor([[0.0, 0.0, 0.8]])
    )
    # 60 N s over 0.25 s = 240 N at 0.1 m above the com: torque r x F = (0, 24, 0)
    assert torch.allclose(w, torch.tensor([[240.0, 0.0, 0.0, 0.0, 24.0, 0.0]]), atol=1e-5)
