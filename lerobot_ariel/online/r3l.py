"""R3L (Zhu et al. 2020) as a configuration of the one online loop (``--method=r3l``): the paper's baseline for
reset-free learning without prior skills for the reset.

The forward controller is the offline multi-task policy on a task index it never saw offline (the target's
forward task string, reserved with ``--policy.extra_tasks`` at training time), trained on the task reward.
Every other trial is a perturbation controller's: a second AWAC agent of the same architecture, trained
from scratch, rewarded by random network distillation (RND): the error of a predictor network regressing a
fixed random network's output at s'. States it has visited often become predictable, so the perturbation
controller is paid for moving the scene somewhere new, which is R3L's replacement for a learned reset.
Both RND networks are shaped like the policy's encoder with a 5-D output (the paper's appendix).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import nn

from ..dataset_schema import BACKWARD, FORWARD, TASK_EMBEDDING
from .buffer import to_policy_batch
from .config import FinetuneError
from .methods import FixedTaskMethod

if TYPE_CHECKING:
    from .finetune import Finetuner

RND_OUT = 5


class RNDNovelty(nn.Module):
    """Novelty of s' = || predictor(s') - target(s') ||^2, scaled by its running statistics."""

    def __init__(self, policy, lr: float = 1e-4):
        super().__init__()
        self.target = _input_net(policy)
        self.predictor = _input_net(policy)
        self.target.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.predictor.parameters(), lr=lr)
        self.register_buffer("err_mean", torch.zeros(()))
        self.register_buffer("err_var", torch.ones(()))
        self.register_buffer("count", torch.zeros(()))

    def errors(self, image, flat) -> torch.Tensor:
        with torch.no_grad():
            goal = self.target(image, flat)
        return (self.predictor(image, flat) - goal).pow(2).mean(-1)

    def reward(self, image, flat) -> torch.Tensor:
        """The error over its running mean + 2 std, clipped to [0, 1] (the policy's reward_range, within which its
        clipped Bellman targets hold): a typical visited state earns about 1/3, a novel one up to 1."""
        with torch.no_grad():
            err = self.errors(image, flat)
            self._track(err)
            return (err / (self.err_mean + 2 * self.err_var.sqrt()).clamp_min(1e-8)).clamp(0.0, 1.0)

    def update(self, image, flat) -> float:
        loss = self.errors(image, flat).mean()
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        return float(loss.detach())

    def _track(self, err: torch.Tensor) -> None:
        # gymnasium's running-moments update (the one its RunningMeanStd uses), not that class itself: the
        # moments stay buffers of this module, so the perturbation agent's checkpoint saves and restores them
        from gymnasium.wrappers.utils import update_mean_var_count_from_moments

        mean, var, count = update_mean_var_count_from_moments(
            float(self.err_mean), float(self.err_var), float(self.count),
            float(err.mean()), float(err.var(unbiased=False)), len(err),
        )  # fmt: skip
        self.err_mean.fill_(mean)
        self.err_var.fill_(var)
        self.count.fill_(count)


def _input_net(policy) -> nn.Module:
    """A network of the policy's own encoder and trunk (its inputs: state, image, task vector), 5 outputs."""
    flat_dim = sum(policy.config.input_features[k].shape[0] for k in policy.state_keys) + policy.config.num_tasks
    return policy._observation_net(flat_dim, RND_OUT, 1.0)


class PerturbationController:
    """The second agent of R3L: a fresh ariel policy (same config), its optimiser and its RND reward."""

    def __init__(self, policy_cls, config, seed: int, device: str):
        with torch.random.fork_rng():
            torch.manual_seed(seed + 104729)
            self.policy = policy_cls(config).to(device)
            self.rnd = RNDNovelty(self.policy).to(device)
        self.optimizer = config.get_optimizer_preset().build(self.policy.get_optim_params())

    def train_step(self, batch: dict) -> dict:
        """One RND update and one AWAC update on ``batch`` (preprocessed), rewards replaced by novelty at s'."""
        policy = self.policy
        policy.train()
        next_image, next_flat = policy._inputs(batch, step=1)
        self.rnd.update(next_image, next_flat)
        batch = dict(batch)
        batch["next.reward"] = self.rnd.reward(next_image, next_flat)
        loss, info = policy.forward(batch)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        policy.update()
        return {"perturbation_novelty": float(batch["next.reward"].mean()), **info}

    def state_dict(self) -> dict:
        return {
            "perturbation_policy": self.policy.state_dict(),
            "perturbation_optimizer": self.optimizer.state_dict(),
            "rnd": self.rnd.state_dict(),
            "rnd_optimizer": self.rnd.optimizer.state_dict(),
        }

    def load_state_dict(self, blob: dict) -> None:
        self.policy.load_state_dict(blob["perturbation_policy"])
        self.optimizer.load_state_dict(blob["perturbation_optimizer"])
        self.rnd.load_state_dict(blob["rnd"])
        self.rnd.optimizer.load_state_dict(blob["rnd_optimizer"])


class R3LMethod(FixedTaskMethod):
    """R3L's differences from Algorithm 1: the forward task's one-hot is fine-tuned on its own trials, a perturbation
    agent runs every other trial (the backward one), and the two alternate whatever the outcome."""

    name = "r3l"
    alternates = True
    learns_from = FORWARD  # the forward agent learns from its own trials (their task reward)

    def __init__(self, ft: Finetuner):
        from ..policies.ariel.modeling_ariel import ARIELPolicy

        self.perturbation = PerturbationController(ARIELPolicy, ft.policy.config, ft.cfg.seed, ft.cfg.device)

    def _one_hot(self, ft: Finetuner, d: str) -> np.ndarray:
        # the perturbation agent's z: the backward task's one-hot if the policy has it, else zeros
        if d == BACKWARD and ft.descriptions[d] not in ft.tasks:
            return np.zeros(ft.z_dim, np.float32)
        return super()._one_hot(ft, d)

    def controller(self, policy, direction: str):
        return self.perturbation.policy if direction == BACKWARD else policy

    def after_update(self, ft: Finetuner) -> dict:
        """One update of the perturbation agent on every online transition, relabelled with its own z."""
        part = ft.buffer.sample(ft.cfg.batch_size, ft.rng)
        part[TASK_EMBEDDING] = np.broadcast_to(ft.cem[BACKWARD].deployed(), part[TASK_EMBEDDING].shape).copy()
        columns = ft.policy.config.next_observations == "columns"
        batch = ft.pre(to_policy_batch([part], ft.obs_keys, next_columns=columns))
        return {"perturbation_novelty": self.perturbation.train_step(batch)["perturbation_novelty"]}

    def state_dict(self) -> dict:
        return self.perturbation.state_dict()

    def load_state_dict(self, blob: dict, ckpt) -> None:
        if "perturbation_policy" not in blob:
            raise FinetuneError(f"{ckpt} was not written by an R3L run: resume with the run's own --method")
        self.perturbation.load_state_dict(blob)


def novelty_summary(values: list[float]) -> float:
    return float(np.mean(values)) if values else float("nan")
