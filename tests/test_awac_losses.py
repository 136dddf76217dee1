"""Each AWAC loss term against values worked out by hand from the paper's equations."""

import math

import pytest
import torch

from lerobot_ariel.policies.ariel.awac_losses import (
    advantage,
    awac_weights,
    bellman_target,
    critic_loss,
    gaussian_log_prob,
    log_std_from_param,
    policy_loss,
)


def test_bellman_target_is_the_mean_of_the_target_critics_without_masking():
    r = torch.tensor([0.0, 1.0])
    q1n, q2n = torch.tensor([2.0, 4.0]), torch.tensor([4.0, 0.0])
    done = torch.tensor([False, True])
    # 0 + 0.9666 * (2 + 4) / 2 = 2.8998 ; 1 + 0.9666 * (4 + 0) / 2 = 2.9332 (done ignored, as in the original)
    torch.testing.assert_close(bellman_target(r, q1n, q2n, 0.9666, done), torch.tensor([2.8998, 2.9332]))
    # rlkit's min, and terminal masking, as options
    torch.testing.assert_close(bellman_target(r, q1n, q2n, 0.9666, done, reduce="min"), torch.tensor([1.9332, 1.0]))
    torch.testing.assert_close(
        bellman_target(r, q1n, q2n, 0.9666, done, mask_terminals=True), torch.tensor([2.8998, 1.0])
    )
    with pytest.raises(ValueError, match="reduce must be"):
        bellman_target(r, q1n, q2n, 0.9, reduce="max")


def test_bellman_target_clamped_to_the_return_range():
    from lerobot_ariel.policies.ariel import ARIELConfig

    r = torch.tensor([0.0, 1.0, 1.0])
    q1n, q2n = torch.tensor([-5.0, 10.0, 100.0]), torch.tensor([-5.0, 10.0, 100.0])
    hi = 1.0 / (1.0 - 0.9666)  # 29.94: the largest discounted sum of 0/1 rewards
    assert ARIELConfig().value_range() == pytest.approx((0.0, hi))
    assert ARIELConfig(clip_target=False).value_range() is None
    # -4.833 -> 0 ; 1 + 9.666 = 10.666 stays ; 1 + 96.66 -> 29.94
    torch.testing.assert_close(
        bellman_target(r, q1n, q2n, 0.9666, value_range=(0.0, hi)), torch.tensor([0.0, 10.666, hi])
    )


def test_critic_loss_sums_both_critics():
    target = torch.tensor([1.0, 2.0])
    # critic 1 errors (0, 1) -> 0.5 ; critic 2 errors (2, -2) -> 4
    assert critic_loss(torch.tensor([1.0, 3.0]), torch.tensor([3.0, 0.0]), target).item() == pytest.approx(4.5)


def test_advantage_at_the_policy_mean_uses_the_min_of_both_critics():
    adv = advantage(
        torch.tensor([1.0, 5.0]), torch.tensor([2.0, 3.0]), torch.tensor([0.5, 4.0]), torch.tensor([1.5, 1.0])
    )
    # min(1, 2) - min(0.5, 1.5) = 0.5 ; min(5, 3) - min(4, 1) = 2
    torch.testing.assert_close(adv, torch.tensor([0.5, 2.0]))


def test_weights_are_a_batch_softmax_of_the_upper_clipped_score():
    adv = torch.tensor([0.01, -0.01, 2.0, 0.0])
    w = awac_weights(adv, beta=0.01, clip_score=0.5)
    # scores clipped to (0.01, -0.01, 0.5, 0): exp(1), exp(-1), exp(50), exp(0) normalised
    e = torch.tensor([math.e, 1 / math.e, math.exp(50), 1.0], dtype=torch.float64)
    torch.testing.assert_close(w.double(), e / e.sum())
    # no lower clip: a very negative advantage gets (almost) zero weight, not a clipped one
    w2 = awac_weights(torch.tensor([0.0, -5.0]), beta=1.0, clip_score=0.5)
    torch.testing.assert_close(w2, torch.softmax(torch.tensor([0.0, -5.0]), 0))
    # over the flattened batch, whatever its shape
    assert awac_weights(torch.zeros(2, 3), 0.1, 0.5).sum().item() == pytest.approx(1.0)


def test_policy_loss_rescales_weights_to_the_batch_size():
    log_prob = torch.tensor([-1.0, -3.0])
    w = torch.tensor([0.25, 0.75])
    # mean(-logp * N * w) = mean(1 * 2 * 0.25, 3 * 2 * 0.75) = (0.5 + 4.5) / 2 = 2.5
    assert policy_loss(log_prob, w).item() == pytest.approx(2.5)


def test_gaussian_policy_parametrisation():
    # theta = 0: log_std = -6 + 3 = -3 (std ~ 0.0498), the original's initial exploration noise
    assert log_std_from_param(torch.zeros(1)).item() == pytest.approx(-3.0)
    mean, log_std = torch.tensor([[0.0, 0.5]]), torch.tensor([0.0, math.log(2.0)])
    a = torch.tensor([[1.0, 0.5]])
    # dim 1: N(1; 0, 1) -> -0.5 - 0.5 log 2pi ; dim 2: N(0.5; 0.5, 2) -> -log 2 - 0.5 log 2pi
    expected = -0.5 - math.log(2.0) - math.log(2 * math.pi)
    assert gaussian_log_prob(a, mean, log_std).item() == pytest.approx(expected)
