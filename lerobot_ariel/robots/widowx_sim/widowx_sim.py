"""``widowx_sim``: the PyBullet WidowX 250 pick-and-place scene behind LeRobot's ``Robot`` interface.

The same observation and action features as the real ``widowx`` (``dataset_schema.ROBOT_STATE_NAMES``,
``ROBOT_ACTION_NAMES``, one "top" camera), and the same action processing: ``send_action`` runs ARIEL's
7-D action through ``control.ArmController`` (LeRobot's end-effector processor steps on placo kinematics,
then the joint limits and step bound) from the measured joints, and commands the simulated motors with the
resulting joint targets. An action the controller refuses (NaN, inf, a wrong shape, missing keys) leaves
the motor targets as they were: the arm holds still and one warning line is logged (rate-limited).

The simulator itself is ``envs.widowx_env.WidowXPickPlaceEnv`` (headless, ``p.DIRECT``), reachable as
``robot.env``: it renders the camera, lays out the scene and tells success. Its own ``step`` (PyBullet's
IK) is not used here; tests/test_widowx_sim_robot.py checks that both paths move the tool alike.

In sim nobody can reset the scene by hand, so ``reset_after_success_s`` stands in for the person between
lerobot-record episodes (a new layout once the task has held for that long), and ``reset_when_unreachable``
for the one who picks a fallen object up.

Connected sims are listed process-wide (``WidowXSim.connected()``), so the ``ariel_scripted``
teleoperator and the online loop can find the scene that lerobot-record or lerobot-rollout built.
"""

from __future__ import annotations

import logging
import time
from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding
from lerobot.robots.robot import Robot
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

from ...dataset_schema import CAMERA, ROBOT_ACTION_NAMES, ROBOT_STATE_NAMES
from ...envs.widowx_env import WidowXPickPlaceEnv
from ...errors import ArielError
from ..control import ActionRefused, ArmController, parse_action
from .config_widowx_sim import WidowXSimConfig

logger = logging.getLogger(__name__)

REFUSAL_LOG_INTERVAL_S = 5.0  # at most one warning line per this many seconds about refused actions
HOLD_ACTION = {name: 0.0 for name in ROBOT_ACTION_NAMES}  # what a refused action executes: no move, gripper held


class WidowXSimNotFoundError(ArielError):
    """No connected widowx_sim (or more than one) matches a lookup."""


class WidowXSim(Robot):
    """The simulated WidowX 250 (see the module docstring).

    LeRobot's interface: ``observation_features``, ``action_features``, ``connect()``, ``get_observation()``,
    ``send_action()``, ``disconnect()`` (``cameras`` is empty: the sim renders "top" itself).

    Extras for the online loop and tests, valid while connected:
    ``env`` (the WidowXPickPlaceEnv), ``controller`` (the ArmController), ``task``, ``set_task(name)``,
    ``success(direction=None)``, ``needs_external_reset()``, ``external_reset(seed=None)``,
    ``move_to_neutral()``, the class method ``WidowXSim.connected(robot_id=None)``, and counters since
    ``connect()``: ``actions_sent``, ``actions_refused``, ``auto_resets`` (layouts the two reset rules made)
    and ``tcp_travel_m`` (the tool centre point's path length over the actions; the disconnect log line
    reports them all).
    """

    config_class = WidowXSimConfig
    name = "widowx_sim"

    _registry: ClassVar[list[WidowXSim]] = []  # connected sims of this process, in connection order

    def __init__(self, config: WidowXSimConfig):
        super().__init__(config)
        self.config = config
        self.cameras: dict = {}  # no LeRobot cameras: lerobot-record only counts them (image-writer threads)
        self.controller = ArmController(config.limits)
        self.env: WidowXPickPlaceEnv | None = None
        self.auto_resets = 0
        self.parked = False
        self.fault: str | None = None  # never set in sim: the simulator's "bus" cannot fail
        # What the robot did since connect(), for tests and logs (the disconnect line reports them)
        self.actions_sent = 0
        self.actions_refused = 0
        self.tcp_travel_m = 0.0  # path length of the tool centre point over the actions (teleports excluded)
        self._success_s = 0.0  # simulated time the current task has been successful without a break
        self._refused = 0  # refused actions not yet reported
        self._refusal_logged_at = -np.inf

    def __str__(self) -> str:
        return f"{self.name}" if self.id is None else f"{self.name} {self.id}"

    # ---- features -----------------------------------------------------------------------------
    @property
    def observation_features(self) -> dict:
        size = self.config.image_size
        return {**{name: float for name in ROBOT_STATE_NAMES}, CAMERA: (size, size, 3)}

    @property
    def action_features(self) -> dict:
        return {name: float for name in ROBOT_ACTION_NAMES}

    # ---- connection -----------------------------------------------------------------------------
    @property
    def is_connected(self) -> bool:
        return self.env is not None

    def connect(self, calibrate: bool = True) -> None:
        """Build the headless scene for ``config.task`` and lay it out with ``config.seed``."""
        if self.is_connected:
            raise DeviceAlreadyConnectedError(f"{self} is already connected")
        self.env = WidowXPickPlaceEnv(
            task=self.config.task,
            obs_type="pixels_agent_pos",
            image_size=self.config.image_size,
            registry=self.config.registry,
        )
        self.actions_sent = self.actions_refused = self.auto_resets = 0
        self.tcp_travel_m = 0.0
        self.external_reset(seed=self.config.seed)
        WidowXSim._registry.append(self)
        logger.info(
            f"{self} connected: task {self.env.task}, {self.config.image_size}px camera, seed {self.config.seed}"
        )

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        """Nothing to calibrate in sim."""

    def configure(self) -> None:
        """Nothing to configure in sim."""

    def disconnect(self) -> None:
        if not self.is_connected:
            raise DeviceNotConnectedError(f"{self} is not connected")
        env, self.env = self.env, None
        if self in WidowXSim._registry:
            WidowXSim._registry.remove(self)
        env.close()
        self._flush_refusals()
        logger.info(
            f"{self} disconnected after {self.actions_sent} actions ({self.actions_refused} refused, "
            f"{self.auto_resets} new layouts); the tool travelled {self.tcp_travel_m:.3f} m"
        )

    @classmethod
    def connected(cls, robot_id: str | None = None) -> WidowXSim:
        """The connected sim of this process with ``robot_id`` (``--robot.id``), or the only one if None."""
        sims = [s for s in cls._registry if robot_id is None or s.id == robot_id]
        if len(sims) == 1:
            return sims[0]
        ids = [s.id for s in cls._registry]
        if not sims:
            which = "no widowx_sim" if robot_id is None else f"no widowx_sim with id {robot_id!r}"
            raise WidowXSimNotFoundError(
                f"{which} is connected in this process (connected ids: {ids}); connect --robot.type=widowx_sim first"
            )
        raise WidowXSimNotFoundError(
            f"{len(sims)} widowx_sim robots are connected (ids {ids}): name one with its --robot.id"
        )

    def _env(self) -> WidowXPickPlaceEnv:
        if self.env is None:
            raise DeviceNotConnectedError(f"{self} is not connected")
        return self.env

    # ---- observation and action -------------------------------------------------------------------
    def get_observation(self) -> dict[str, Any]:
        """The 16 state values (radians, metres, world frame; ROBOT_STATE_NAMES) and the "top" image (uint8)."""
        obs = self._env()._observation()
        state = obs["agent_pos"]
        out: dict[str, Any] = {name: float(v) for name, v in zip(ROBOT_STATE_NAMES, state, strict=True)}
        out[CAMERA] = obs["pixels"][CAMERA]
        return out

    def send_action(self, action: dict[str, Any]) -> dict[str, float]:
        """One control step (1/FPS of simulated time); returns the action executed.

        The executed action is the tool motion of the joint targets actually commanded, after the workspace
        box, the joint limits and the joint step bound shortened the step (as ``widowx`` returns it, so what
        lerobot-record logs is what the arm did), or ``HOLD_ACTION`` for a refused one."""
        env = self._env()
        arm, sim = env.scene.robot, env.scene.sim
        substeps = sim.physics.substeps_per_action
        tcp_before, _ = arm.tcp_pose()
        self.actions_sent += 1
        try:
            given = parse_action(action)
            # The controller's latched gripper state follows the measured one: the arm may have been reset
            # behind its back (env.reset_arm()), which opens the gripper.
            self.controller.gripper.is_open = bool(arm.gripper_open)
            measured = arm.joint_positions()
            cmd = self.controller.command(action, measured)
        except ActionRefused as e:
            self._refuse(e, action)
            executed = dict(HOLD_ACTION)
        else:
            step = self.controller.executed_action(measured, cmd.joints, float(given[-1]))
            executed = dict(zip(ROBOT_ACTION_NAMES, step.tolist(), strict=True))
            arm._command_arm(cmd.joints)
            if cmd.gripper_open != arm.gripper_open:  # as WidowX250.apply_action: a grasp completes in one step
                arm.gripper_open = cmd.gripper_open
                arm._command_gripper()
                substeps += arm.settings.gripper_toggle_substeps
        arm.simulate(substeps)
        self.tcp_travel_m += float(np.linalg.norm(arm.tcp_pose()[0] - tcp_before))
        self._apply_reset_rules(substeps * sim.physics.timestep)
        return executed

    def _refuse(self, error: ActionRefused, action: Any) -> None:
        self.actions_refused += 1
        self._refused += 1
        now = time.monotonic()
        if now - self._refusal_logged_at >= REFUSAL_LOG_INTERVAL_S:
            more = f" (and {self._refused - 1} more since the last report)" if self._refused > 1 else ""
            hint = ""
            if isinstance(action, dict) and action and all(str(k).endswith(".pos") for k in action):
                hint = (
                    "; these are joint positions, as lerobot-rollout's return to the initial position sends "
                    "(this robot takes ARIEL's end-effector deltas: pass --return_to_initial_position=false)"
                )
            logger.warning(f"{self}: action refused, holding still: {error}{more}{hint}")
            self._refused, self._refusal_logged_at = 0, now

    def _flush_refusals(self) -> None:
        if self._refused:
            logger.warning(f"{self}: {self._refused} more actions were refused")
            self._refused = 0

    def _apply_reset_rules(self, elapsed_s: float) -> None:
        """The stand-ins for the person who resets the scene (``reset_after_success_s``, ``reset_when_unreachable``)."""
        cfg, env = self.config, self._env()
        if cfg.reset_when_unreachable and (reason := env.needs_external_reset()):
            logger.info(f"{self}: {reason}: new layout")
            self._auto_reset()
            return
        if cfg.reset_after_success_s <= 0:
            return
        if not env.scene.success():
            self._success_s = 0.0
            return
        self._success_s += elapsed_s
        if self._success_s >= cfg.reset_after_success_s - 1e-9:
            logger.info(f"{self}: {env.task} done for {self._success_s:.2f} s: new layout")
            self._auto_reset()

    def _auto_reset(self) -> None:
        self.external_reset()
        self.auto_resets += 1

    # ---- the scene, for the online loop and tests ------------------------------------------------
    @property
    def task(self) -> str:
        """The current task's name."""
        return self._env().task

    def set_task(self, name: str) -> None:
        """Switch the task (e.g. to its reverse) without touching the scene (TaskError: the scene lacks its objects)."""
        self._env().set_task(name)
        self._success_s = 0.0

    def success(self, direction: str | None = None) -> bool:
        """Whether the current task (or ``direction``, "forward"/"backward", of its pair) is achieved now."""
        return bool(self._env().scene.success(direction))

    def needs_external_reset(self) -> str | None:
        """Why the scene cannot go on without a new layout (the object is out of reach), or None."""
        return self._env().needs_external_reset()

    def external_reset(self, seed: int | None = None) -> None:
        """A new layout for the current task, the arm at neutral with the gripper open (the sim teleports).

        ``seed`` restarts the layout stream; None continues it. Counted in ``env.external_resets``."""
        env = self._env()
        if seed is not None:
            env.np_random, _ = seeding.np_random(seed)
        env.external_reset()
        self.controller.reset()
        self._success_s = 0.0

    def move_to_neutral(self) -> None:
        """Arm to neutral, gripper open, objects untouched: the sim teleports, as the gym env between trials."""
        self._env().reset_arm()
        self.controller.reset()
        self._success_s = 0.0
        self.parked = False

    # ---- failing safe, as ``widowx`` (a simulated arm cannot fall, so these only keep the interface) ------
    def park(self) -> None:
        """The parking pose of the sim is neutral: nothing falls when its motors stop."""
        self.move_to_neutral()
        self.parked = True

    def park_and_release(self) -> bool:
        self.park()
        return True

    def emergency_stop(self, why: str = "emergency stop") -> None:
        logger.warning(f"{self}: {why}: emergency stop")
