"""AWAC's loss terms as ARIEL uses them (paper appendix, Eq. 1-2; original code's conventions).

Pure functions on tensors, so that each term can be checked by hand:
- Bellman target: r + gamma * mean(Q1'(s', a'), Q2'(s', a')) with a' ~ pi(.|s') (the original code's
  mean of the two target critics; ``reduce="min"`` for upstream rlkit's min), no terminal masking by
  default (the original turns done into 0; ``mask_terminals=True`` applies (1 - done)).
- Advantage at the policy mean: A = min(Q1, Q2)(s, a_data) - min(Q1, Q2)(s, mu(s)).
- Weights: softmax(min(A, clip_score) / beta) over the whole batch; policy loss
  mean(-log pi(a_data|s) * N * w).
- Policy: diagonal Gaussian with mean tanh(linear) and a state-independent
  log_std = -6 + 6 * sigmoid(theta) (theta = 0 at init: std ~ 0.05).

Critic ensembles (RLPD, arXiv:2302.02948; not in the paper): the same terms over a stack of N critics,
(N, B) tensors. The target reduces a random subset of the target critics (``target_subset``), the critic
loss sums every critic's error, and the advantage reduces the ensemble by its min (the paper's two) or mean.

Cal-QL (arXiv:2303.05479; not in the paper): a conservative penalty that pushes Q down on actions the data
did not take and up on the data's, with the out-of-distribution actions' values floored by the data's
Monte-Carlo return, so the learned Q never drops below what the data's behaviour already earns.
"""

from __future__ import annotations

import math

import torch


def log_std_from_param(theta: torch.Tensor) -> torch.Tensor:
    return -6.0 + 6.0 * torch.sigmoid(theta)


def gaussian_log_prob(action: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """Sum over action dimensions of the diagonal Gaussian's log density (not tanh-squashed)."""
    var = torch.exp(2 * log_std)
    per_dim = -((action - mean) ** 2) / (2 * var) - log_std - 0.5 * math.log(2 * math.pi)
    return per_dim.sum(-1)


def bellman_target(
    reward: torch.Tensor,
    q1_next: torch.Tensor,
    q2_next: torch.Tensor,
    gamma: float,
    done: torch.Tensor | None = None,
    reduce: str = "mean",
    mask_terminals: bool = False,
    value_range: tuple[float, float] | None = None,
) -> torch.Tensor:
    """The two target critics' target; ``value_range`` (lo, hi): clamped into the values a discounted return
    can take."""
    return ensemble_target(reward, torch.stack([q1_next, q2_next]), gamma, done, reduce, mask_terminals, value_range)


def critic_loss(
    q1: torch.Tensor, q2: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None = None
) -> torch.Tensor:
    """Sum of the two critics' mean squared Bellman errors (over the transitions where ``mask`` is True)."""
    return ensemble_critic_loss(torch.stack([q1, q2]), target, mask)


def advantage(
    q1_data: torch.Tensor, q2_data: torch.Tensor, q1_mean: torch.Tensor, q2_mean: torch.Tensor
) -> torch.Tensor:
    """min(Q1, Q2) at the data action minus min(Q1, Q2) at the policy mean."""
    return ensemble_advantage(torch.stack([q1_data, q2_data]), torch.stack([q1_mean, q2_mean]), "min")


def awac_weights(adv: torch.Tensor, beta: float, clip_score: float | None) -> torch.Tensor:
    """softmax over the flattened batch of the upper-clipped score divided by beta."""
    score = adv if clip_score is None else torch.clamp(adv, max=clip_score)
    return torch.softmax(score.reshape(-1) / beta, dim=0).reshape(adv.shape).detach()


def policy_loss(log_prob: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """mean(-log pi(a|s) * N * w): the batch-softmax weights rescaled to mean 1."""
    n = log_prob.numel()
    return torch.mean(-log_prob * n * weights)


# ---- critic ensembles --------------------------------------------------------------------------------
def reduce_critics(q: torch.Tensor, reduce: str) -> torch.Tensor:
    """(N, B) -> (B): the critics' mean or min."""
    if reduce == "mean":
        return q.mean(0)
    if reduce == "min":
        return q.min(0).values
    raise ValueError(f"reduce must be 'mean' or 'min', got {reduce!r}")


def target_subset(num_critics: int, size: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """Indices of the target critics one update's target uses: ``size`` of ``num_critics`` drawn without
    replacement (RLPD's random subset of 2 of 10), or all of them when ``size`` is 0 or not smaller."""
    if size <= 0 or size >= num_critics:
        return torch.arange(num_critics)
    return torch.randperm(num_critics, generator=generator)[:size]


def ensemble_target(
    reward: torch.Tensor,
    q_next: torch.Tensor,
    gamma: float,
    done: torch.Tensor | None = None,
    reduce: str = "mean",
    mask_terminals: bool = False,
    value_range: tuple[float, float] | None = None,
) -> torch.Tensor:
    """r + gamma * reduce(q_next) for a stack ``q_next`` (K, B) of the chosen target critics' values at (s', a')."""
    q_next = reduce_critics(q_next, reduce)
    if mask_terminals:
        if done is None:
            raise ValueError("mask_terminals=True needs done flags")
        q_next = q_next * (1.0 - done.float())
    target = reward + gamma * q_next
    if value_range is not None:
        target = target.clamp(value_range[0], value_range[1])
    return target.detach()


def ensemble_critic_loss(q: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """Sum over the N critics (N, B) of each one's mean squared Bellman error (where ``mask`` is True)."""
    err = ((q - target[None]) ** 2).sum(0)
    if mask is None:
        return err.mean()
    mask = mask.float()
    return (err * mask).sum() / mask.sum().clamp(min=1.0)


def ensemble_advantage(q_data: torch.Tensor, q_mean: torch.Tensor, reduce: str = "min") -> torch.Tensor:
    """The ensemble's value (its min or mean over critics) of the data action minus that of the policy mean."""
    return reduce_critics(q_data, reduce) - reduce_critics(q_mean, reduce)


def td_advantage(reward: torch.Tensor, v: torch.Tensor, v_next: torch.Tensor, gamma: float, valid: torch.Tensor,
                 fallback: torch.Tensor) -> torch.Tensor:  # fmt: skip
    """The one-step advantage r + gamma V(s') - V(s) (AWR's and GAE's at lambda 0) where the transition has an s'
    (``valid``), ``fallback`` (the Q advantage) where it does not."""
    return torch.where(valid.bool(), reward + gamma * v_next - v, fallback)


# ---- Cal-QL --------------------------------------------------------------------------------------------
def calql_penalty(
    q_data: torch.Tensor,
    q_random: torch.Tensor,
    q_policy: torch.Tensor,
    log_prob_policy: torch.Tensor,
    mc_return: torch.Tensor | None,
    action_dim: int,
    temperature: float = 1.0,
) -> torch.Tensor:
    """Cal-QL's penalty per critic, (N,): mean over the batch of
    T * logsumexp_j(Q(s, a_j) / T - log q(a_j)) - Q(s, a_data), where a_j are ``q_random`` (N, B, R) values of
    uniform actions in [-1, 1]^A (density 0.5^A) and ``q_policy`` (N, B, P) values of actions sampled from the
    actor with their ``log_prob_policy`` (B, P); the policy actions' values are first floored by the data's
    Monte-Carlo return ``mc_return`` (B,) (Cal-QL's calibration; None: plain CQL(H))."""
    if mc_return is not None:
        q_policy = torch.maximum(q_policy, mc_return[None, :, None])
    log_uniform = action_dim * math.log(0.5)
    scores = torch.cat([q_random / temperature - log_uniform, q_policy / temperature - log_prob_policy[None]], -1)
    pushed_down = temperature * torch.logsumexp(scores, dim=-1)  # (N, B)
    return (pushed_down - q_data).mean(-1)
