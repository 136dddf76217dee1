"""The worlds trials run in, all behind one interface (``TrialEnv``): reset-free trials in two directions.

- ``SimTrialEnv``: the PyBullet WidowX scene (collection, ``ariel-demo``, evaluation, fine-tuning in sim).
- ``RobotTrialEnv``: a LeRobot ``Robot`` (``widowx`` or ``widowx_sim``). No simulator knows the object
  poses on a real robot, so rewards come from a person's label at the end of each trial (the paper's
  reward query) or a success classifier (``RewardSource``), and the person is asked for each external
  reset. Observations are mapped to the env's format (``agent_pos``, ``pixels``), so the policy sees what
  it was trained on; actions go out as ``ROBOT_ACTION_NAMES`` dicts and the robot bounds every one of them.
- ``SimulatedPerson``: a sim world that answers only as a person would (end-of-trial labels).

How trials follow each other (the reset-free rule) and how a controller is evaluated is ``practice.py``.
"""


from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np

from . import graceful_stop
from .dataset_schema import BACKWARD, CAMERA, DIRECTIONS, FORWARD, ROBOT_ACTION_NAMES, ROBOT_STATE_NAMES
from .envs.widowx_env import WidowXPickPlaceEnv
from .errors import ArielError
from .tasks import TaskRegistry, load_registry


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


def robot_obs_to_env(obs: dict[str, Any]) -> dict[str, Any]:
    """A ``widowx``/``widowx_sim`` observation in the gym env's format (what the policy was trained on)."""
    missing = [k for k in (*ROBOT_STATE_NAMES, CAMERA) if k not in obs]
    if missing:
        raise TrialEnvError(f"the robot's observation lacks {missing[:4]}: is it a widowx or widowx_sim robot?")
    state = np.asarray([obs[k] for k in ROBOT_STATE_NAMES], dtype=np.float32)
    return {"agent_pos": state, "pixels": {CAMERA: np.asarray(obs[CAMERA])}}


def env_action_to_robot(action: np.ndarray) -> dict[str, float]:
    return {k: float(v) for k, v in zip(ROBOT_ACTION_NAMES, np.asarray(action).reshape(-1), strict=False)}


class RewardSource:
    """Rewards on a robot (subclass one or both hooks)."""

    def step_reward(self, observation: dict[str, Any], task: str) -> float:
        """Reward after one step (0 when the source only labels whole trials)."""
        return 0.0

    def trial_success(self, rewards: list[float], task: str) -> bool:
        return any(r > 0 for r in rewards)


def _ask_person(question: str) -> str:
    return input(question)  # looked up when asked, not when the module was imported


class HumanSuccessLabel(RewardSource):
    """A person answers 'did it succeed?' at the end of each trial (the paper's real-robot rewards)."""

    def __init__(self, ask: Callable[[str], str] | None = None):
        self.ask = ask or _ask_person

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


class SimSuccess(RewardSource):
    """``widowx_sim``'s own success test of the current task, every step (as the gym env rewards)."""

    def __init__(self, robot):
        self.robot = robot

    def step_reward(self, observation: dict[str, Any], task: str) -> float:
        return float(self.robot.success())


def lerobot_reward_classifier(path: str, device: str = "cpu") -> Callable[[dict[str, Any], str], float]:
    """``predict(observation, task)``: the success probability of a LeRobot reward classifier checkpoint
    (``lerobot-train --reward_model.type=reward_classifier``) on the env-format observation's camera image,
    normalised by the checkpoint's saved preprocessor (``policy_preprocessor.json``) when it has one. Every
    image input of the classifier gets the robot's one camera."""
    import logging
    from pathlib import Path

    import torch
    from lerobot.processor import PolicyProcessorPipeline
    from lerobot.rewards.classifier.modeling_classifier import Classifier

    model = Classifier.from_pretrained(path).to(device).eval()
    keys = [k for k in model.config.input_features if k.startswith("observation.image")]
    pre = None
    if (Path(path) / "policy_preprocessor.json").exists():
        pre = PolicyProcessorPipeline.from_pretrained(path, config_filename="policy_preprocessor.json")
    else:
        logging.getLogger(__name__).warning(f"{path} has no policy_preprocessor.json: images go in unnormalised")

    def predict(observation: dict[str, Any], task: str) -> float:
        img = torch.from_numpy(np.asarray(observation["pixels"][CAMERA])).permute(2, 0, 1).float() / 255.0
        batch = {k: img[None].to(device) for k in keys}
        if pre is not None:
            batch = pre(batch)
        with torch.no_grad():
            out = model.predict([batch[k] for k in keys]).probabilities
        return float(out.reshape(-1)[0])

    return predict


class SimulatedPerson(TrialEnv):
    """A simulated world that gives only what a person at a real arm gives (``--reward.source=person_in_sim``).

    No reward during a trial; at its end one success label, the simulator's success test of the scene as it
    is then (the question the person answers); and no scene check between trials, so an external reset
    happens only when the loop asks for one (every ``--external_reset_every`` trials), as on the arm, where
    nobody watches the scene for the loop. The real-robot loop then runs unattended in sim, identical to
    the arm's except for who answers. ``world`` is a ``SimTrialEnv`` or a ``widowx_sim`` ``RobotTrialEnv``;
    ``success_now()`` is its success test of the current direction's task."""

    def __init__(self, world: TrialEnv, success_now: Callable[[], bool]):
        self.world, self.success_now = world, success_now
        self.forward_task, self.backward_task = world.forward_task, world.backward_task
        self.labels = 0  # questions answered, as a person would be asked them

    def task_description(self, direction: str | None = None) -> str:
        return self.world.task_description(direction)

    def set_direction(self, direction: str) -> None:
        super().set_direction(direction)
        self.world.set_direction(direction)

    def external_reset(self, seed: int | None = None) -> dict[str, Any]:
        return self.world.external_reset(seed)

    def arm_reset(self) -> dict[str, Any]:
        return self.world.arm_reset()

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float]:
        obs, _ = self.world.step(action)
        return obs, 0.0

    def needs_external_reset(self) -> str | None:
        return None

    def end_trial(self, rewards: list[float]) -> bool:
        self.labels += 1
        return bool(self.success_now())

    def close(self) -> None:
        self.world.close()


class RobotTrialEnv(TrialEnv):
    """A connected ``widowx``/``widowx_sim`` robot as a trial env.

    ``arm_reset`` is the robot's bounded-speed move to neutral with a settle check; ``external_reset``
    lays out a new scene on ``widowx_sim`` and on a real arm asks the person (``prompt``) to set the scene
    up. ``descriptions`` maps task names to the task strings the policy knows."""

    def __init__(
        self,
        robot,
        forward_task: str,
        backward_task: str,
        descriptions: dict[str, str],
        reward: RewardSource,
        prompt: Callable[[str], str] | None = None,
    ):
        self.robot = robot
        self.forward_task, self.backward_task = forward_task, backward_task
        self.descriptions = descriptions
        self.reward = reward
        self.prompt = prompt or _ask_person
        self.in_sim = callable(getattr(robot, "external_reset", None))

    def _observe(self) -> dict[str, Any]:
        if not self.robot.is_connected:
            raise TrialEnvError(f"robot {self.robot} is not connected: connect it first")
        return robot_obs_to_env(self.robot.get_observation())

    def task_description(self, direction: str | None = None) -> str:
        name = self.forward_task if (direction or self.direction) == FORWARD else self.backward_task
        return self.descriptions.get(name, name)

    def set_direction(self, direction: str) -> None:
        super().set_direction(direction)
        if self.in_sim:
            self.robot.set_task(self.task)

    # A Ctrl-C or SIGTERM (graceful_stop) is acted on after each bounded move, never inside one; a person's
    # prompt is interrupted at once (nothing moves then)
    def external_reset(self, seed: int | None = None) -> dict[str, Any]:
        if self.in_sim:
            self.robot.external_reset(seed=seed)
        else:
            self.robot.move_to_neutral()
            graceful_stop.check()
            with graceful_stop.interruptible():
                self.prompt(f"external reset: set the scene up for {self.task_description()!r}, then press Enter ")
        return self._observe()

    def arm_reset(self) -> dict[str, Any]:
        self.robot.move_to_neutral()
        graceful_stop.check()
        return self._observe()

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float]:
        self.robot.send_action(env_action_to_robot(action))
        obs = self._observe()
        graceful_stop.check()
        return obs, self.reward.step_reward(obs, self.task_description())

    def needs_external_reset(self) -> str | None:
        check = getattr(self.robot, "needs_external_reset", None)
        return check() if callable(check) else None

    def end_trial(self, rewards: list[float]) -> bool:
        with graceful_stop.interruptible():
            return self.reward.trial_success(rewards, self.task_description())

    def close(self) -> None:
        """Disconnect the robot: it parks, then its torque goes off; after an emergency stop, torque off now."""
        if not self.robot.is_connected:
            return
        stop = graceful_stop.active()
        if stop is not None and stop.emergency and hasattr(self.robot, "emergency_stop"):
            self.robot.emergency_stop("a second Ctrl-C")
        self.robot.disconnect()
