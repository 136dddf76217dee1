"""Reset-free practice: the one place that says how trials follow each other, and how a controller is evaluated.

ARIEL practises a forward task and its reverse (backward) task in one scene. Before each trial
(``ResetFreeRule.start_trial``) a person resets the scene every ``external_reset_every`` trials, or
when the scene needs one (an object out of reach); otherwise only the arm goes back to neutral. The
direction switches only when a trial succeeds (``ResetFreeRule.next_direction``). Scripted collection
(``collect.py``), ``ariel-demo`` and fine-tuning (``online/finetune.py``) all go through this rule,
on any ``TrialEnv``: the simulator here, a real robot in ``online/trial_env.py``.

``rollout`` runs one trial and returns it as dataset features (``dataset_schema.feature_value`` is the
env-observation-to-feature mapping); ``evaluate`` is the episodic evaluation every caller uses.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .dataset_schema import BACKWARD, DIRECTIONS, DONE, FORWARD, REWARD, feature_value, next_key, other_direction
from .envs.widowx_env import WidowXPickPlaceEnv
from .errors import ArielError
from .tasks import TaskRegistry, load_registry

SCHEDULED, UNSCHEDULED = "scheduled", "unscheduled"  # why a trial started with an external reset

Action = Callable[[dict[str, Any]], np.ndarray]  # observation -> 7-D action


class TrialEnvError(ArielError):
    """The world cannot run trials (a disconnected robot, a bad task)."""


class TrialEnv(ABC):
    """Reset-free trials in two directions with sparse 0/1 rewards."""

    forward_task: str
    backward_task: str
    direction: str = FORWARD

    @property
    def task(self) -> str:
        return self.forward_task if self.direction == FORWARD else self.backward_task

    @abstractmethod
    def task_description(self, direction: str | None = None) -> str: ...

    def set_direction(self, direction: str) -> None:
        if direction not in DIRECTIONS:
            raise ValueError(f"direction must be {FORWARD!r} or {BACKWARD!r}, got {direction!r}")
        self.direction = direction

    @abstractmethod
    def external_reset(self, seed: int | None = None) -> dict[str, Any]:
        """The scene set up by a person for the current direction; returns the observation."""

    @abstractmethod
    def arm_reset(self) -> dict[str, Any]:
        """Arm to neutral, gripper open, objects untouched; returns the observation."""

    @abstractmethod
    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float]:
        """Apply one action; the observation after it and the current direction's reward."""

    def needs_external_reset(self) -> str | None:
        """Why the scene cannot go on without a person (an object out of reach), or None."""
        return None

    def end_trial(self, rewards: list[float]) -> bool:
        """Whether the trial succeeded (any step rewarded); a human-labelled source may override."""
        return any(r > 0 for r in rewards)

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the world's resources (simulators, connections); nothing by default."""


class SimTrialEnv(TrialEnv):
    """The PyBullet WidowX scene: ``forward_task`` and its paired reverse share one scene (``self.env``)."""

    def __init__(
        self,
        forward_task: str,
        obs_type: str = "state",
        image_size: int = 48,
        seed: int | None = 0,
        registry: TaskRegistry | str | None = None,  # or a user's registry file (tasks.load_registry)
        **env_kwargs,
    ):
        registry = registry if isinstance(registry, TaskRegistry) else load_registry(registry)
        task = registry.get(forward_task)
        if task.direction != FORWARD:
            raise TrialEnvError(
                f"{forward_task!r} is a backward task; give the forward task (here {task.reverse!r}): "
                "the forward task and its reverse are practised together"
            )
        self.forward_task, self.backward_task = task.name, task.reverse
        self.env = WidowXPickPlaceEnv(
            task=self.forward_task, obs_type=obs_type, image_size=image_size, registry=registry, **env_kwargs
        )
        if seed is not None:
            self.env.reset(seed=seed)  # a first layout (the practice loop counts interventions itself)

    def task_description(self, direction: str | None = None) -> str:
        name = self.forward_task if (direction or self.direction) == FORWARD else self.backward_task
        return self.env.registry.get(name).description

    def set_direction(self, direction: str) -> None:
        super().set_direction(direction)
        self.env.set_task(self.task)

    def external_reset(self, seed: int | None = None) -> dict[str, Any]:
        if seed is not None:
            from gymnasium.utils import seeding

            self.env.np_random, _ = seeding.np_random(seed)
        self.env.external_reset()
        return self.env._observation()

    def arm_reset(self) -> dict[str, Any]:
        self.env.reset_arm()
        return self.env._observation()

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float]:
        obs, reward, _, _, _ = self.env.step(action)
        return obs, float(reward)

    def needs_external_reset(self) -> str | None:
        return self.env.needs_external_reset()

    def close(self) -> None:
        self.env.close()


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
