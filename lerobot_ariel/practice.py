"""Reset-free practice: the one place that says how trials follow each other, and how a controller is evaluated.

ARIEL practises a forward task and its reverse (backward) task in one scene. Before each trial
(``ResetFreeRule.start_trial``) a person resets the scene every ``external_reset_every`` trials, or
when the scene needs one (an object out of reach); otherwise only the arm goes back to neutral. The
direction switches only when a trial succeeds (``ResetFreeRule.next_direction``). Scripted collection
(``collect.py``), ``ariel-demo`` and fine-tuning (``online/finetune.py``) all go through this rule,
on any ``TrialEnv`` (``trial_envs.py``: the simulator, a LeRobot ``Robot``).

``rollout`` runs one trial and returns it as dataset features (``dataset_schema.feature_value`` is the
env-observation-to-feature mapping); ``evaluate`` is the episodic evaluation every caller uses.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .dataset_schema import DIRECTIONS, DONE, REWARD, feature_value, next_key, other_direction
from .trial_envs import TrialEnv

SCHEDULED, UNSCHEDULED = "scheduled", "unscheduled"  # why a trial started with an external reset

Action = Callable[[dict[str, Any]], np.ndarray]  # observation -> 7-D action


@dataclass(frozen=True)
class ResetFreeRule:
    """External reset every ``external_reset_every`` trials (trial 0 included) or when the scene needs one,
    else the arm only; the direction switches on success."""

    external_reset_every: int

    def __post_init__(self):
        if self.external_reset_every < 1:
            raise ValueError(f"external_reset_every must be at least 1, got {self.external_reset_every}")

    def is_scheduled(self, trial: int) -> bool:
        return trial % self.external_reset_every == 0

    def reset_reason(self, world: TrialEnv, trial: int) -> tuple[str | None, str | None]:
        """(why trial ``trial`` starts with an external reset, or None; what the scene needed, or None).

        A scheduled reset does not ask the scene: a person resets it anyway."""
        if self.is_scheduled(trial):
            return SCHEDULED, None
        cause = world.needs_external_reset()
        return (UNSCHEDULED if cause else None), cause

    def start_trial(
        self, world: TrialEnv, trial: int, direction: str, seed: int | None = None, reason: str | None = None
    ) -> tuple[dict[str, Any], str | None, str | None]:
        """Set ``world`` up for trial number ``trial`` in ``direction``: (observation, why it was reset or None,
        what the scene needed or None).

        ``reason`` forces an external reset (a caller's own cause); ``seed`` seeds it if one happens."""
        cause = None
        if not reason:
            reason, cause = self.reset_reason(world, trial)
        world.set_direction(direction)
        obs = world.external_reset(seed=seed) if reason else world.arm_reset()
        return obs, reason, cause

    @staticmethod
    def next_direction(direction: str, success: bool) -> str:
        return other_direction(direction) if success else direction


def is_retry(previous: dict[str, Any] | None, row: dict[str, Any]) -> bool:
    """Whether the trial of history row ``row`` retried in the scene the trial before it (``previous``) failed in:
    no success and no person's reset between them. With the mean action such a retry repeats the motion that just
    failed unless the scene moved (RESULTS.md, "Issue 24, twelfth session")."""
    return previous is not None and not previous["success"] and not row["external_reset"]


def failures_in_a_row(history: list[dict[str, Any]]) -> int:
    """Failed trials at the end of ``history`` since the scene last changed by a success or an external reset
    (that trial included). With ARIEL's rule (the direction switches only on a success) they retry one direction."""
    n = 0
    for i in range(len(history) - 1, -1, -1):
        if history[i]["success"]:
            break
        n += 1
        if not is_retry(history[i - 1] if i else None, history[i]):
            break
    return n


def first_tries_and_retries(history: list[dict[str, Any]], start: int = 0) -> dict[str, dict[str, dict[str, int]]]:
    """Training trials of history rows from trial ``start`` on, per direction, split by what they start from: a
    first try (the trial before it succeeded, or a person reset the scene) or a retry (:func:`is_retry`), each as
    ``{"trials": n, "successes": k}``.

    Retries that rarely succeed and fill most trials mean the loop is stuck until the next reset, and the controller
    that is evaluated gets few trials of its own (RESULTS.md, "Issue 24, twelfth session")."""
    out = {}
    for d in DIRECTIONS:
        cell = {"first": [0, 0], "retry": [0, 0]}  # [trials, successes]
        for prev, row in zip([None, *history], history, strict=False):
            if row["trial"] < start or row["direction"] != d:
                continue
            kind = "retry" if is_retry(prev, row) else "first"
            cell[kind][0] += 1
            cell[kind][1] += int(row["success"])
        out[d] = {k: {"trials": n, "successes": w} for k, (n, w) in cell.items()}
    return out


def rollout(
    world: TrialEnv, act: Action, obs: dict[str, Any], steps: int, keys: list[str], next_keys: tuple[str, ...] = ()
) -> tuple[dict[str, np.ndarray], dict[str, Any], bool]:
    """One trial of ``steps`` actions: (its frames as dataset features, the last observation, success).

    ``keys`` are the observation features recorded before each action; ``next_keys`` those also recorded
    after it (as ``observation.next_*``)."""
    rows: dict[str, list] = {k: [] for k in [*keys, *map(next_key, next_keys), "action"]}
    rewards: list[float] = []
    for _ in range(steps):
        action = np.asarray(act(obs), np.float32)
        for k in keys:
            rows[k].append(feature_value(obs, k))
        rows["action"].append(action)
        obs, reward = world.step(action)
        for k in next_keys:
            rows[next_key(k)].append(feature_value(obs, k))
        rewards.append(reward)
    frames = {k: np.stack(v) for k, v in rows.items()}
    frames[REWARD] = np.asarray(rewards, np.float32)[:, None]
    frames[DONE] = (np.arange(steps) == steps - 1)[:, None]
    success = world.end_trial(rewards)
    if success and not np.any(frames[REWARD] > 0):  # a label for the whole trial (the reward query): its last step
        frames[REWARD][-1] = 1.0
    return frames, obs, success


def evaluation_layouts(seed: int) -> int:
    """The first layout seed of a run's episodic evaluations: each run seed has its own layouts (seed 0 keeps
    10,000, +1, ...), so results over seeds average over layouts too, not only over training noise."""
    return 10_000 + 1_000 * int(seed)


def evaluate(
    world: TrialEnv,
    controller: Callable[[str], Action],
    episodes: int,
    steps: int,
    directions: tuple[str, ...] = DIRECTIONS,
    first_seed: int = 10_000,
) -> dict[str, float]:
    """Episodic success per direction: a fresh layout (seeds ``first_seed``, +1, ...) before every episode.

    ``controller(direction)`` gives the action function of one episode (e.g. with a z drawn for it)."""
    result = {}
    for d in directions:
        world.set_direction(d)
        wins = 0
        for e in range(episodes):
            obs = world.external_reset(seed=first_seed + e)
            wins += int(rollout(world, controller(d), obs, steps, [])[2])
        result[f"{d}_success"] = wins / max(1, episodes)
    return result
