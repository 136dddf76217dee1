"""``ariel_scripted``: the scripted pick-and-place policy (``scripted.py``) as a LeRobot teleoperator.

It drives a connected ``widowx_sim`` from the simulator's privileged state, so sim demonstrations can be
recorded with ``lerobot-record`` without any device (and headless, in tests)::

    lerobot-record --robot.type=widowx_sim --robot.task=duck_in_bowl --teleop.type=ariel_scripted \\
        --dataset.repo_id=local/sim_demos --dataset.single_task=duck_in_bowl ...

lerobot-record connects the teleoperator before the robot, so the sim is looked up on the first
``get_action()`` (``WidowXSim.connected(robot_id)``) if it was not there at ``connect()``. The plan (the
policy's phase machine and drop point) restarts whenever the sim lays out a new scene (its env's
``external_resets`` counter moves), switches task, or is a different sim.

With ``--teleop.labels_path=FILE`` it also labels the episode, as a person would with a button: whether the task was
done in the scene as last seen before the episode's end, written at disconnect (one episode per lerobot-record
call; see the config). lerobot-record disconnects the robot first, so the success is read at every action.
"""

from __future__ import annotations

import logging
from typing import Any

from lerobot.teleoperators.teleoperator import Teleoperator
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

from ...dataset_schema import ROBOT_ACTION_NAMES
from ...robots.widowx_sim import WidowXSim, WidowXSimNotFoundError
from ...scripted import ScriptedPickPlacePolicy, ScriptedSettings
from ..labels import LabelFile
from .config_ariel_scripted import ArielScriptedConfig, ArielScriptedConfigError

logger = logging.getLogger(__name__)


class ArielScripted(Teleoperator):
    """The scripted policy acting on a connected ``widowx_sim``.

    ``get_action()`` returns the 7-D action under ROBOT_ACTION_NAMES. Attributes: ``sim`` (the WidowXSim it
    drives, None until found), ``policy`` (the ScriptedPickPlacePolicy), ``plans`` (how many times the plan
    restarted).
    """

    config_class = ArielScriptedConfig
    name = "ariel_scripted"

    def __init__(self, config: ArielScriptedConfig):
        super().__init__(config)
        self.config = config
        self.sim: WidowXSim | None = None
        self.policy: ScriptedPickPlacePolicy | None = None
        self.plans = 0
        self._connected = False
        self._scene_key: tuple | None = None  # (env, external resets, task) the current plan was made for
        self.labels = (
            LabelFile(self.name, config.labels_path, _labels_in(config.labels_path)) if config.labels_path else None
        )
        self._success: bool | None = None  # the task done in the scene as last seen (None: no action yet)

    @property
    def action_features(self) -> dict:
        return {name: float for name in ROBOT_ACTION_NAMES}

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self, calibrate: bool = True) -> None:
        if self._connected:
            raise DeviceAlreadyConnectedError(f"{self} is already connected")
        self._connected = True
        try:
            self._bind()
        except WidowXSimNotFoundError:  # lerobot-record connects the robot after the teleoperator
            logger.info(f"{self}: no widowx_sim connected yet; looking for it at the first action")

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        """Nothing to calibrate."""

    def configure(self) -> None:
        """Nothing to configure."""

    def send_feedback(self, feedback: dict[str, Any]) -> None:
        """No feedback."""

    def disconnect(self) -> None:
        if not self._connected:
            raise DeviceNotConnectedError(f"{self} is not connected")
        self._connected = False
        if self.labels is not None and self._success is not None:
            self.labels.open()
            self.labels.add(self._success)
        self.sim = self.policy = None
        self._scene_key = None
        self._success = None

    def _bind(self) -> WidowXSim:
        """The sim to drive, found again if the one we had has disconnected."""
        if self.sim is None or not self.sim.is_connected:
            self.sim = WidowXSim.connected(self.config.robot_id)
            self.policy = None
            if self.labels is not None and self.sim.config.reset_after_success_s > 0:
                raise ArielScriptedConfigError(
                    "--teleop.labels_path labels the scene an episode ends on: give --robot.reset_after_success_s=0, "
                    "so a success is not replaced by a new layout before the end"
                )
        if self.policy is None or self.policy.env is not self.sim.env:
            settings = ScriptedSettings(noise=self.config.noise, align_yaw=self.config.align_yaw)
            self.policy = ScriptedPickPlacePolicy(self.sim.env, settings, seed=self.config.seed)
            self._scene_key = None
        return self.sim

    def get_action(self) -> dict[str, float]:
        if not self._connected:
            raise DeviceNotConnectedError(f"{self} is not connected")
        sim = self._bind()
        env = sim.env
        key = (id(env), env.external_resets, env.task)
        if key != self._scene_key:  # a new layout or task: plan again from the current state
            self.policy.reset()
            self._scene_key = key
            self.plans += 1
        action = self.policy()
        self._success = sim.success()
        return {name: float(v) for name, v in zip(ROBOT_ACTION_NAMES, action, strict=True)}


def _labels_in(path) -> int:
    """How many episodes ``path`` labels already (its next episode's index): one label per recorded episode."""
    try:
        lines = [ln for ln in open(path).read().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    except FileNotFoundError:
        return 0
    return len(lines)
