"""The actors beside the trained one (neither is in the paper; both are off by default).

``--actor_ema``: the Polyak average of the trained actor acts, is evaluated and is deployed; the
trained actor keeps learning behind it. Single AWAC iterates swing a task's success by tens of
points within a few hundred updates (``benchmarks/RESULTS.md``, update stability), their average
about half as much. ``--actor_anchor``: the actor loss gains that weight times the negative
log-likelihood of the offline actor's mean action, a trust region toward the offline phase.
"""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Callable

import torch
from torch import nn

from .config import FinetuneError


class ActorVariants:
    def __init__(self, policy, ema: float, anchor_weight: float, offline_actor: Callable[[], nn.Module], device: str):
        self.policy = policy
        self.ema = ema
        self.anchor_weight = anchor_weight
        self.anchor = None
        if anchor_weight:  # always the offline actor, even on resume
            self.anchor = offline_actor().to(device).eval().requires_grad_(False)
        self.average = copy.deepcopy(policy.actor).eval().requires_grad_(False) if ema else None

    @contextlib.contextmanager
    def acting(self):
        """The policy with the acting actor in place: the average with --actor_ema, else the trained one."""
        if self.average is None:
            yield self.policy
            return
        trained, self.policy.actor = self.policy.actor, self.average
        try:
            yield self.policy
        finally:
            self.policy.actor = trained

    def after_update(self) -> None:
        if self.average is None:
            return
        with torch.no_grad():
            for avg, p in zip(self.average.parameters(), self.policy.actor.parameters(), strict=True):
                avg.lerp_(p, self.ema)

    def training_state(self) -> dict:
        """What a checkpoint needs beyond its pretrained_model (which holds the acting actor)."""
        return {"trained_actor": self.policy.actor.state_dict()} if self.average is not None else {}

    def load_training_state(self, blob: dict, ckpt) -> None:
        if self.average is not None:  # the networks just loaded hold the averaged actor
            if "trained_actor" not in blob:
                raise FinetuneError(f"{ckpt} was written without --actor_ema: resume with the run's own settings")
            self.policy.actor.load_state_dict(blob["trained_actor"])
        elif "trained_actor" in blob:
            raise FinetuneError(f"{ckpt} was written with --actor_ema: resume with the run's own settings")
