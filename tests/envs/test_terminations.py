import torch

from uniexo.envs import terminations as T


def test_mean_deviation_over_seven_bodies():
    err = torch.zeros(2, 7, 3)
    err[0, 1:, 0] = 0.35  # six of seven bodies 0.35 m off: mean 0.30
    err[1, 1:, 0] = 0.36
    dev = T.mean_body_deviation(err)
    assert torch.allclose(dev, torch.tensor([0.30, 6 * 0.36 / 7]))
    assert T.exceeds(dev, 0.3).tolist() == [False, True]


def test_nan_counts_as_failure():
    assert T.exceeds(torch.tensor([float("nan"), 0.1]), 0.3).tolist() == [True, False]
