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


# ---- critic ensembles (RLPD) and Cal-QL: each term against values worked out by hand ---------------------
def test_ensemble_reductions_and_the_random_target_subset():
    from lerobot_ariel.policies.ariel.awac_losses import reduce_critics, target_subset

    q = torch.tensor([[2.0, 4.0], [4.0, 0.0], [0.0, 2.0]])  # 3 critics, 2 samples
    torch.testing.assert_close(reduce_critics(q, "mean"), torch.tensor([2.0, 2.0]))
    torch.testing.assert_close(reduce_critics(q, "min"), torch.tensor([0.0, 0.0]))
    with pytest.raises(ValueError, match="reduce must be"):
        reduce_critics(q, "max")
    assert target_subset(10, 0).tolist() == list(range(10)) and target_subset(2, 2).tolist() == [0, 1]
    g = torch.Generator().manual_seed(0)
    draws = [tuple(target_subset(10, 2, g).tolist()) for _ in range(50)]
    assert all(len(set(d)) == 2 and all(0 <= i < 10 for i in d) for d in draws)
    assert len(set(draws)) > 10  # a new subset per update, not one fixed pair


def test_ensemble_target_critic_loss_and_advantage():
    from lerobot_ariel.policies.ariel.awac_losses import ensemble_advantage, ensemble_critic_loss, ensemble_target

    r = torch.tensor([0.0, 1.0])
    q_next = torch.tensor([[2.0, 4.0], [4.0, 0.0], [0.0, 2.0]])
    # mean (2, 2): 0 + 0.9 * 2 = 1.8 ; 1 + 0.9 * 2 = 2.8 ; min (0, 0): 0 ; 1
    torch.testing.assert_close(ensemble_target(r, q_next, 0.9), torch.tensor([1.8, 2.8]))
    torch.testing.assert_close(ensemble_target(r, q_next, 0.9, reduce="min"), torch.tensor([0.0, 1.0]))
    # two critics: the same as the paper's bellman_target
    torch.testing.assert_close(ensemble_target(r, q_next[:2], 0.9666), bellman_target(r, q_next[0], q_next[1], 0.9666))
    q = torch.tensor([[1.0, 3.0], [3.0, 0.0], [2.0, 2.0]])
    target = torch.tensor([1.0, 2.0])
    # squared errors: critic 1 (0, 1), critic 2 (4, 4), critic 3 (1, 0): per sample 5 and 5
    assert ensemble_critic_loss(q, target).item() == pytest.approx(5.0)
    assert ensemble_critic_loss(q, target, mask=torch.tensor([True, False])).item() == pytest.approx(5.0)
    assert ensemble_critic_loss(q[:2], target).item() == pytest.approx(critic_loss(q[0], q[1], target).item())
    v = torch.tensor([[0.0, 1.0], [1.0, 1.0], [3.0, -1.0]])
    # min: (1 - 0, 0 - (-1)) = (1, 1) ; mean: (2 - 4/3, 5/3 - 1/3) = (2/3, 4/3)
    torch.testing.assert_close(ensemble_advantage(q, v, "min"), torch.tensor([1.0, 1.0]))
    torch.testing.assert_close(ensemble_advantage(q, v, "mean"), torch.tensor([2 / 3, 4 / 3]))


def test_returns_to_go_stop_at_the_episode_end_and_the_horizon():
    from lerobot_ariel.replay import returns_to_go

    # two episodes, frames 0-2 and 3-4: 0 + 0.5 * 1 = 0.5 at horizon 2, 0 + 0.5 + 0.25 = 0.75 beyond
    reward, has_next = [0.0, 1.0, 1.0, 0.0, 1.0], [True, True, False, True, False]
    np_close = pytest.approx
    assert returns_to_go(reward, has_next, 0.5, 2).tolist() == np_close([0.5, 1.5, 1.0, 0.5, 1.0])
    assert returns_to_go(reward, has_next, 0.5, 10).tolist() == np_close([0.75, 1.5, 1.0, 0.5, 1.0])
    assert returns_to_go(reward, has_next, 0.5, 1).tolist() == np_close(reward)


def test_calql_penalty_floors_the_policy_actions_by_the_monte_carlo_return():
    from lerobot_ariel.policies.ariel.awac_losses import calql_penalty

    q_data = torch.tensor([[1.0]])  # 1 critic, 1 state
    q_random, q_policy = torch.tensor([[[0.0]]]), torch.tensor([[[2.0]]])  # one uniform, one actor action
    log_prob = torch.tensor([[0.5]])
    # 1-D actions: log q(uniform) = log 0.5. Floored: max(2, 3) = 3 ->
    # log(exp(0 - log 0.5) + exp(3 - 0.5)) - 1 = log(2 + e^2.5) - 1 = 1.65195
    out = calql_penalty(q_data, q_random, q_policy, log_prob, torch.tensor([3.0]), action_dim=1)
    assert out.shape == (1,) and out.item() == pytest.approx(math.log(2 + math.exp(2.5)) - 1, rel=1e-5)
    # plain CQL(H), no floor: log(2 + e^1.5) - 1 = 0.86904
    out = calql_penalty(q_data, q_random, q_policy, log_prob, None, action_dim=1)
    assert out.item() == pytest.approx(math.log(2 + math.exp(1.5)) - 1, rel=1e-5)
    # a floor below Q changes nothing
    out = calql_penalty(q_data, q_random, q_policy, log_prob, torch.tensor([-5.0]), action_dim=1)
    assert out.item() == pytest.approx(math.log(2 + math.exp(1.5)) - 1, rel=1e-5)
    # temperature 2: 2 * log(exp(0 / 2 + log 2) + exp(3 / 2 - 0.5)) - 1 = 2 * log(2 + e) - 1
    out = calql_penalty(q_data, q_random, q_policy, log_prob, torch.tensor([3.0]), action_dim=1, temperature=2.0)
    assert out.item() == pytest.approx(2 * math.log(2 + math.e) - 1, rel=1e-5)
    # per critic, mean over states: two critics, two states, 7-D actions (log q = 7 log 0.5)
    q_data = torch.tensor([[1.0, 2.0], [0.0, 0.0]])
    q_random = torch.zeros(2, 2, 1)
    q_policy = torch.zeros(2, 2, 1)
    out = calql_penalty(q_data, q_random, q_policy, torch.zeros(2, 1), None, action_dim=7)
    lse = math.log(2 ** 7 + 1)
    torch.testing.assert_close(out, torch.tensor([lse - 1.5, lse]))


def test_td_advantage_is_the_change_in_value_along_the_transition():
    from lerobot_ariel.policies.ariel.awac_losses import td_advantage

    r, v, v_next = torch.tensor([0.0, 1.0, 0.0]), torch.tensor([2.0, 3.0, 5.0]), torch.tensor([3.0, 2.0, 9.0])
    fallback = torch.tensor([-7.0, -8.0, -9.0])
    # 0 + 0.9 * 3 - 2 = 0.7 ; 1 + 0.9 * 2 - 3 = -0.2 ; the third has no s': the Q advantage -9
    out = td_advantage(r, v, v_next, 0.9, torch.tensor([True, True, False]), fallback)
    torch.testing.assert_close(out, torch.tensor([0.7, -0.2, -9.0]))
