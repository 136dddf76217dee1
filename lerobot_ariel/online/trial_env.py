"""Where online trials run: one interface for the simulator and for a real robot.

Algorithm 1 needs reset-free trials: run M steps in the current direction, reward from the current
direction's task, reset only the arm between trials, and now and then an external reset by a person
(the intervention that ARIEL minimises). ``SimTrialEnv`` gives exactly that on the PyBullet WidowX;
``RobotTrialEnv`` turns any LeRobot ``Robot`` plus a ``RewardSource`` (a success classifier, or a
person's label at the end of each trial) into the same interface.

Observations are in the env's format (``agent_pos``, ``environment_state``, ``pixels``), so LeRobot's
``preprocess_observation`` turns them into policy inputs as for ``lerobot-eval``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np

from ..envs.widowx_env import WidowXPickPlaceEnv
from ..tasks import TaskRegistry, default_registry

FORWARD, BACKWARD = "forward", "backward"


class TrialEnvError(RuntimeError):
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
        if direction not in (FORWARD, BACKWARD):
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
    """The PyBullet WidowX scene: ``forward_task`` and its paired reverse share one scene."""

    def __init__(
        self,
        forward_task: str,
        obs_type: str = "state",
        image_size: int = 48,
        seed: int = 0,
        registry: TaskRegistry | None = None,
    ):
        registry = registry or default_registry()
        task = registry.get(forward_task)
        if task.direction != FORWARD:
            raise TrialEnvError(
                f"{forward_task!r} is a backward task; give the forward task (here {task.reverse!r}): "
                "fine-tuning learns it and its reverse together"
            )
        self.forward_task, self.backward_task = task.name, task.reverse
        self.env = WidowXPickPlaceEnv(
            task=self.forward_task, obs_type=obs_type, image_size=image_size, render_mode=None, registry=registry
        )
        self._seed = seed
        self.env.reset(seed=seed)  # the first layout (the fine-tuning loop counts interventions itself)

    def task_description(self, direction: str | None = None) -> str:
        name = self.forward_task if (direction or self.direction) == FORWARD else self.backward_task
        return self.env.registry.get(name).description

    def set_direction(self, direction: str) -> None:
        super().set_direction(direction)
        self.env.set_task(self.task)

    def external_reset(self, seed: int | None = None) -> dict[str, Any]:
        if seed is not None:
            self.env.np_random, _ = _seeded(seed)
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


def _seeded(seed: int):
    from gymnasium.utils import seeding

    return seeding.np_random(seed)


# ---- real robots ---------------------------------------------------------------------------------
class RewardSource:
    """Rewards on a real robot, where no simulator knows the object poses (subclass one or both hooks)."""

    def step_reward(self, observation: dict[str, Any], task: str) -> float:
        """Reward after one step (0 when the source only labels whole trials)."""
        return 0.0

    def trial_success(self, rewards: list[float], task: str) -> bool:
        return any(r > 0 for r in rewards)


class HumanSuccessLabel(RewardSource):
    """A person answers 'did it succeed?' at the end of each trial (the paper's real-robot rewards)."""

    def __init__(self, ask: Callable[[str], str] = input):
        self.ask = ask

    def trial_success(self, rewards: list[float], task: str) -> bool:
        while True:
            answer = self.ask(f"trial done: did the robot {task!r}? [y/n] ").strip().lower()
            if answer in ("y", "yes", "1"):
                return True
            if answer in ("n", "no", "0"):
                return False


class ClassifierReward(RewardSource):
    """A success classifier (e.g. LeRobot's reward classifier) called on each observation."""

    def __init__(self, predict: Callable[[dict[str, Any], str], float], threshold: float = 0.5):
        self.predict = predict
        self.threshold = threshold

    def step_reward(self, observation: dict[str, Any], task: str) -> float:
        return float(self.predict(observation, task) >= self.threshold)


class RobotTrialEnv(TrialEnv):
    """A LeRobot ``Robot`` as a trial env: the person resets the scene when asked.

    ``to_env_obs`` maps the robot's observation dict to the env format the policy was trained on, and
    ``to_robot_action`` a 7-D policy action to the robot's action dict; ``neutral_action`` is the
    robot's action dict that moves the arm to neutral with the gripper open.
    """

    def __init__(
        self,
        robot,
        forward_task: str,
        backward_task: str,
        descriptions: dict[str, str],
        reward: RewardSource,
        to_env_obs: Callable[[dict[str, Any]], dict[str, Any]],
        to_robot_action: Callable[[np.ndarray], dict[str, Any]],
        neutral_action: dict[str, Any],
        prompt: Callable[[str], str] = input,
    ):
        self.robot = robot
        self.forward_task, self.backward_task = forward_task, backward_task
        self.descriptions = descriptions
        self.reward = reward
        self.to_env_obs = to_env_obs
        self.to_robot_action = to_robot_action
        self.neutral_action = neutral_action
        self.prompt = prompt

    def _observe(self) -> dict[str, Any]:
        if not getattr(self.robot, "is_connected", True):
            raise TrialEnvError(f"robot {getattr(self.robot, 'id', self.robot)!r} is not connected: connect it first")
        return self.to_env_obs(self.robot.get_observation())

    def task_description(self, direction: str | None = None) -> str:
        name = self.forward_task if (direction or self.direction) == FORWARD else self.backward_task
        return self.descriptions.get(name, name)

    def external_reset(self, seed: int | None = None) -> dict[str, Any]:
        self.arm_reset()
        self.prompt(f"external reset: set the scene up for {self.task_description()!r}, then press Enter ")
        return self._observe()

    def arm_reset(self) -> dict[str, Any]:
        self.robot.send_action(self.neutral_action)
        return self._observe()

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float]:
        self.robot.send_action(self.to_robot_action(np.asarray(action, dtype=np.float32)))
        obs = self._observe()
        return obs, self.reward.step_reward(obs, self.task_description())

    def end_trial(self, rewards: list[float]) -> bool:
        return self.reward.trial_success(rewards, self.task_description())
