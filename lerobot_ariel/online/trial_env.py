"""Online trials on a real robot: any LeRobot ``Robot`` plus a ``RewardSource`` as a ``practice.TrialEnv``.

No simulator knows the object poses on a real robot, so rewards come from a success classifier or
from a person's label at the end of each trial (the paper's real-robot rewards), and the person is
prompted for each external reset. Observations are mapped to the env's format (``agent_pos``,
``environment_state``, ``pixels``), so the policy sees what it was trained on.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..dataset_schema import FORWARD
from ..practice import TrialEnv, TrialEnvError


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
