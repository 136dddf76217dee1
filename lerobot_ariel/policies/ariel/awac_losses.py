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
    """``value_range`` (lo, hi): clamp the target into the values a discounted return can take."""
    if reduce == "mean":
        q_next = 0.5 * (q1_next + q2_next)
    elif reduce == "min":
        q_next = torch.minimum(q1_next, q2_next)
    else:
        raise ValueError(f"reduce must be 'mean' or 'min', got {reduce!r}")
    if mask_terminals:
        if done is None:
            raise ValueError("mask_terminals=True needs done flags")
        q_next = q_next * (1.0 - done.float())
    target = reward + gamma * q_next
    if value_range is not None:
        target = target.clamp(value_range[0], value_range[1])
    return target.detach()


def critic_loss(
    q1: torch.Tensor, q2: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None = None
) -> torch.Tensor:
    """Sum of the two critics' mean squared Bellman errors (over the transitions where ``mask`` is True)."""
    err = (q1 - target) ** 2 + (q2 - target) ** 2
    if mask is None:
        return err.mean()
    mask = mask.float()
    return (err * mask).sum() / mask.sum().clamp(min=1.0)


def advantage(
    q1_data: torch.Tensor, q2_data: torch.Tensor, q1_mean: torch.Tensor, q2_mean: torch.Tensor
) -> torch.Tensor:
    """min(Q1, Q2) at the data action minus min(Q1, Q2) at the policy mean."""
    return torch.minimum(q1_data, q2_data) - torch.minimum(q1_mean, q2_mean)


def awac_weights(adv: torch.Tensor, beta: float, clip_score: float | None) -> torch.Tensor:
    """softmax over the flattened batch of the upper-clipped score divided by beta."""
    score = adv if clip_score is None else torch.clamp(adv, max=clip_score)
    return torch.softmax(score.reshape(-1) / beta, dim=0).reshape(adv.shape).detach()


def policy_loss(log_prob: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """mean(-log pi(a|s) * N * w): the batch-softmax weights rescaled to mean 1."""
    n = log_prob.numel()
    return torch.mean(-log_prob * n * weights)
