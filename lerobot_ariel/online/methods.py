"""What each online method changes in Algorithm 1, behind one small interface (``OnlineMethod``).

The loop (``finetune.py``) asks a method five things: the task-vector chooser of each direction (line 2),
the policy that runs a direction's trials, whose transitions the main policy learns from, what to train
besides it after each update, and whether the direction switches on success only. Everything else is the
loop's.

- ``ArielMethod`` (``--method=ariel``): CEM over z, one Gaussian mixture per direction fitted on the prior
  data's task vectors (``cem.py``); the found z's are saved under the target's task strings.
- ``FixedTaskMethod`` (``--method=fixed_task``): Multi-task RL, the oracle, AWAC from scratch: each direction
  fine-tunes its own task string's one-hot, never searched.
- ``R3LMethod`` (``--method=r3l``, in ``r3l.py``): the forward one-hot fixed, a perturbation agent rewarded by
  novelty runs every other trial.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..dataset_schema import DIRECTIONS, FORWARD
from .cem import FixedTaskEmbedding, TaskEmbeddingCEM
from .config import FinetuneError

if TYPE_CHECKING:
    from .finetune import Finetuner


class OnlineMethod:
    """ARIEL's answers; a baseline overrides the ones it changes."""

    name = "ariel"
    alternates = False  # True: the direction switches after every trial, whatever its outcome
    learns_from: str | None = None  # the direction whose online transitions the policy trains on (None: both)
    saves_found_z = True  # the deployed z's are written into the saved policy under the target's task strings

    def choosers(self, ft: Finetuner, saved_cem: dict) -> dict:
        """Each direction's task-vector chooser (``sample``, ``record``, ``deployed``, ``state_dict``)."""
        raise NotImplementedError

    def controller(self, policy, direction: str):
        """The policy that runs ``direction``'s trials."""
        return policy

    def after_update(self, ft: Finetuner) -> dict:
        """Training of the method's own networks after each update of the policy; their figures."""
        return {}

    def state_dict(self) -> dict:
        """What a checkpoint keeps beside the policy and its optimiser."""
        return {}

    def load_state_dict(self, blob: dict, ckpt) -> None:  # noqa: B027 - nothing of its own by default
        """Restores ``state_dict`` from a checkpoint's training state."""


class ArielMethod(OnlineMethod):
    def choosers(self, ft: Finetuner, saved_cem: dict) -> dict:
        cem = {d: TaskEmbeddingCEM(d, ft.z_dim, ft.cfg.cem, seed=ft.cfg.seed + i) for i, d in enumerate(DIRECTIONS)}
        if set(saved_cem) != set(cem):  # a resumed run loads its saved mixtures instead
            self._fit_prior(ft, cem)
        return cem

    @staticmethod
    def _fit_prior(ft: Finetuner, cem: dict) -> None:
        """Algorithm 1, line 2: q_f, q_b fitted on the prior data's task vectors (or the policy's tasks)."""
        eye = np.eye(ft.z_dim)
        if ft.prior is not None:
            idx = np.asarray(ft.prior_columns)[ft.prior.task_index.astype(int)]
        else:
            idx = np.arange(ft.z_dim)  # no prior data given: every prior task once
        directions = list(ft.policy.config.task_directions) or [None] * ft.z_dim
        for d, q in cem.items():
            sel = idx
            if ft.cfg.cem_init == "direction":
                if directions[0] is None:
                    raise FinetuneError("cem_init=direction needs the policy's task_directions (an ariel dataset)")
                sel = idx[np.asarray([directions[i] == d for i in idx])]
            q.fit_prior(eye[sel])
        if ft.cfg.demos.given:
            from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

            meta = LeRobotDatasetMetadata(ft.cfg.demos.repo_id or "local/demos", root=ft.cfg.demos.root)
            demo_tasks = list(meta.tasks.index)
            known = [t for t in demo_tasks if t in ft.tasks]
            if not known:
                raise FinetuneError(
                    f"the demos' tasks {demo_tasks} are not among the policy's tasks: train the offline policy on "
                    "the prior data plus the demos first, so the demos have a task vector"
                )
            # demos may hold the reset task too: q_f starts at the forward task's vector
            start = ft.descriptions[FORWARD] if ft.descriptions[FORWARD] in known else known[0]
            cem[FORWARD].fit_point(eye[ft.tasks.index(start)])


class FixedTaskMethod(OnlineMethod):
    name = "fixed_task"
    saves_found_z = False  # a fixed task index is its own one-hot: nothing to write

    def choosers(self, ft: Finetuner, saved_cem: dict) -> dict:
        """Each direction's own task string's one-hot, which must be one of the policy's tasks (reserved offline
        with --policy.extra_tasks for Multi-task RL; the target's data for the oracle)."""
        return {d: FixedTaskEmbedding(d, self._one_hot(ft, d)) for d in DIRECTIONS}

    def _one_hot(self, ft: Finetuner, d: str) -> np.ndarray:
        desc = ft.descriptions[d]
        if desc not in ft.tasks:
            raise FinetuneError(
                f"--method={self.name} fine-tunes the policy's task index for {desc!r}, which it does not have: "
                f"train the offline policy with --policy.extra_tasks='[\"{desc}\", ...]' (an index left unused "
                "offline, the Multi-task RL baseline) or on data of that task"
            )
        return np.eye(ft.z_dim, dtype=np.float32)[ft.tasks.index(desc)]


def make_method(name: str, ft: Finetuner) -> OnlineMethod:
    if name == "r3l":
        from .r3l import R3LMethod

        return R3LMethod(ft)
    return FixedTaskMethod() if name == "fixed_task" else ArielMethod()


__all__ = ["ArielMethod", "FixedTaskMethod", "OnlineMethod", "make_method"]
