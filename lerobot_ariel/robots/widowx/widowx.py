"""The real WidowX 250 6-DOF as a LeRobot ``Robot`` (``--robot.type=widowx``), laid out like LeRobot's own
Dynamixel arms (``robots/koch_follower``, ``robots/omx_follower``).

It takes ARIEL's 7-D end-effector action (``dataset_schema.ROBOT_ACTION_NAMES``), not joint targets:
stock ``lerobot-record`` and ``lerobot-rollout`` run identity processors (``make_default_processors``),
so nothing between a policy or teleoperator and ``send_action`` would turn an end-effector delta into
joints. The end-effector pipeline (``control.ArmController``: workspace clip, IK from the measured joints,
joint limits, bounded steps, gripper latch) therefore runs inside ``send_action``, the same one
``widowx_sim`` runs, so a policy trained in sim commands this arm the same way.

Motors (``motors.py``, from Interbotix's ``interbotix_xsarm_control/config/wx250s.yaml``): only the seven
masters are commanded; the shoulder and elbow shadows follow their masters through Secondary_ID.

Failing safe (what a person near the arm relies on):
- A bus read or write is retried (``--robot.bus_retries``). One that still fails holds the arm: the torque
  stays on, the servos keep their last goal, every later command is refused, and ``disconnect`` closes the
  port without touching the torque. ``ariel-park`` parks it once the cause is fixed.
- ``disconnect`` parks the arm (neutral, then the Interbotix sleep pose, by bounded steps) and only then
  switches the torque off. A Ctrl-C while it parks is the emergency stop: torque off where the arm is.
- One process per serial port (``ownership.port_lock``): a second one is refused in one line at connect.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cached_property

import cv2
import numpy as np
from lerobot.cameras import make_cameras_from_configs
from lerobot.lerobot_types import RobotAction, RobotObservation
from lerobot.motors import MotorCalibration
from lerobot.motors.dynamixel import DynamixelMotorsBus, OperatingMode
from lerobot.robots.robot import Robot
from lerobot.utils.decorators import check_if_already_connected, check_if_not_connected
from lerobot.utils.errors import DeviceNotConnectedError

from ...dataset_schema import ARM_JOINTS, FPS, ROBOT_ACTION_NAMES, ROBOT_STATE_NAMES
from ...errors import ArielError, one_line
from ...ownership import port_lock
from ..control import ActionRefused, ArmController, parse_action
from .config_widowx import WidowXConfig
from .motors import (
    DRIVE_MODES,
    FULL_TURN,
    GRIPPER,
    MASTERS,
    RESOLUTION,
    SHADOWS,
    VELOCITY_LIMIT,
    goal_bus_deg,
    joint_deg_to_tick,
    offset_deg,
    tick_to_joint_deg,
    ticks_toward,
    wx250s_motors,
)

logger = logging.getLogger(__name__)

REFUSAL_LOG_EVERY = 100  # a refused action logs one line: the first, then every 100th
NEUTRAL_APPROACH_STEPS = 400  # at most, of the tool's straight approach to neutral (~17 s at 24 Hz)
ZERO_POSE_PROMPT = (
    "Move {robot} to its zero pose (every joint at 0, Interbotix's 'home' pose: upper arm upright, forearm "
    "and gripper level and pointing straight ahead, wrist not rolled), the gripper half open, and press ENTER..."
)


class WidowXBusError(ArielError, ConnectionError):
    """The Dynamixel bus failed, retries included; the torque stays on and the arm holds its last goal."""


def _retry_by_default(bus: DynamixelMotorsBus, retries: int) -> None:
    """Every read and write of ``bus`` retried ``retries`` times unless told otherwise, also those LeRobot makes
    itself (calibration, set-up): one garbled status packet must not fail a connect or a trial."""
    for name in ("read", "write", "sync_read", "sync_write"):
        method = getattr(bus, name)

        def retrying(*args, _method=method, **kwargs):
            kwargs.setdefault("num_retry", retries)
            return _method(*args, **kwargs)

        setattr(bus, name, retrying)


def square_image(frame: np.ndarray, size: int) -> np.ndarray:
    """``frame`` centre-cropped to a square and resized to ``size`` x ``size`` (uint8, channels kept)."""
    h, w = frame.shape[:2]
    side = min(h, w)
    top, left = (h - side) // 2, (w - side) // 2
    crop = frame[top : top + side, left : left + side]
    return np.ascontiguousarray(cv2.resize(crop, (size, size), interpolation=cv2.INTER_AREA), dtype=np.uint8)


class WidowX(Robot):
    """Interbotix WidowX 250 6-DOF (wx250s) on a U2D2 at 1 Mbps, driven without ROS."""

    config_class = WidowXConfig
    name = "widowx"

    def __init__(self, config: WidowXConfig):
        super().__init__(config)
        self.config = config
        self.bus = DynamixelMotorsBus(port=config.port, motors=wx250s_motors(), calibration=self.calibration)
        _retry_by_default(self.bus, config.bus_retries)
        self.cameras = make_cameras_from_configs(config.cameras)
        self.controller = ArmController(config.limits)
        self.refusals = 0  # actions refused since construction (the arm held still for each)
        self.fault: str | None = None  # the bus failure that holds the arm (set once, cleared by connect)
        self.parked = False  # at the parking pose since the last move
        self.emergency_stopped = False
        self._owner = port_lock(config.port)

    # ---- features ---------------------------------------------------------------------------------
    @cached_property
    def observation_features(self) -> dict[str, type | tuple]:
        size = self.config.image_size
        return {**dict.fromkeys(ROBOT_STATE_NAMES, float), **{cam: (size, size, 3) for cam in self.cameras}}

    @cached_property
    def action_features(self) -> dict[str, type]:
        return dict.fromkeys(ROBOT_ACTION_NAMES, float)

    @property
    def is_connected(self) -> bool:
        return self.bus.is_connected and all(cam.is_connected for cam in self.cameras.values())

    # ---- connection -------------------------------------------------------------------------------
    @check_if_already_connected
    def connect(self, calibrate: bool = True) -> None:
        """Bus, calibration (asked for when missing or not what the motors hold), motor set-up, cameras.

        The port is taken for this process first (a second one is refused in one line). Whatever fails on
        the way (also Ctrl-C at a calibration prompt) closes what was opened before the error goes on; the
        torque goes back off only if it was off before (an arm that held its pose keeps holding it)."""
        self._owner.acquire()
        self.fault, self.parked, self.emergency_stopped = None, False, False
        torque_was_on = None
        try:
            self.bus.connect()
            torque_was_on = self._torque_is_on()
            if not self.is_calibrated and calibrate:
                logger.info("The motors' calibration differs from the calibration file, or there is no file")
                self.calibrate()
                torque_was_on = False  # calibrating leaves it off
            self.configure(holding=torque_was_on)
            for cam in self.cameras.values():
                cam.connect()
        except BaseException:
            if self.bus.is_connected and torque_was_on is False:
                self._torque_off()
            self._close()
            raise
        logger.info(f"{self} connected.")

    def disconnect(self) -> None:
        """Park, then torque off (``disable_torque_on_disconnect``), then close the bus and the cameras.

        After a bus failure (``fault``) the arm is not moved and the torque stays on: it holds its pose."""
        if not self.bus.is_connected and not any(cam.is_connected for cam in self.cameras.values()):
            raise DeviceNotConnectedError(f"{self} is not connected.")
        try:
            if self.bus.is_connected and self.config.disable_torque_on_disconnect and not self.emergency_stopped:
                self.park_and_release()
        finally:
            self._close()
        logger.info(f"{self} disconnected.")

    def park_and_release(self) -> bool:
        """Park the arm, then switch its torque off; True if it did. A fault (before or while parking) keeps
        the torque on, with one line saying so; a Ctrl-C while parking is the emergency stop."""
        if self.fault is None:
            try:
                self.park()
            except KeyboardInterrupt:
                self.emergency_stop("Ctrl-C while parking")
                raise
            except Exception as e:  # noqa: BLE001 - whatever stopped the parking, the arm is held, not dropped
                self.fault = self.fault or one_line(e)
        if self.fault is not None:
            logger.warning(
                f"{self}: not parked ({self.fault}); the arm holds its pose with torque on. Fix the cause, "
                f"then park it: ariel-park --robot.type=widowx --robot.port={self.config.port} --robot.id={self.id}"
            )
            return False
        self._torque_off()
        return True

    def emergency_stop(self, why: str = "emergency stop") -> None:
        """Torque off on every motor now, wherever the arm is (it falls): only when the user asks."""
        self.emergency_stopped = True
        logger.warning(f"{self}: {why}: emergency stop, torque off where the arm is")
        self._torque_off()

    def _close(self) -> None:
        """Close whatever is open, each part whatever the others do, the torque untouched; then free the port."""
        if self.bus.is_connected:
            try:
                self.bus.disconnect(disable_torque=False)
            except Exception as e:  # noqa: BLE001 - closing must go on to the cameras
                logger.warning(f"{self}: closing the bus failed: {one_line(e)}")
        for name, cam in self.cameras.items():
            if cam.is_connected:
                try:
                    cam.disconnect()
                except Exception as e:  # noqa: BLE001
                    logger.warning(f"{self}: closing camera {name!r} failed: {one_line(e)}")
        self._owner.release()

    def _torque_is_on(self) -> bool:
        """Whether any master holds torque (an arm left holding its pose by an earlier fault)."""
        values = self.bus.sync_read("Torque_Enable", list(MASTERS), num_retry=self.config.bus_retries)
        return any(int(v) for v in values.values())

    def _torque_off(self) -> None:
        """Torque off on every motor, shadows included, one by one so one failing motor does not keep the
        others on (best effort: failures are logged)."""
        try:
            self.bus.port_handler.clearPort()  # drop a half-received packet of the failure before
        except Exception:  # noqa: BLE001
            pass
        for motor in self.bus.motors:
            try:
                self.bus.disable_torque(motor, num_retry=5)
            except Exception as e:  # noqa: BLE001
                logger.warning(f"{self}: could not switch the torque of {motor!r} off: {one_line(e)}")

    @contextmanager
    def _bus_guard(self, doing: str) -> Iterator[None]:
        """A bus failure inside (after the calls' own retries) holds the arm: one line saying what failed.

        Nothing more is sent: the servos keep the torque on and their last goal, a bounded step from where
        they were. Every later command is refused the same way until the robot is connected again."""
        if self.fault is not None:
            raise WidowXBusError(f"{self}: refused while {doing}: {self.fault}")
        try:
            yield
        except Exception as e:
            self.fault = (
                f"the Dynamixel bus failed while {doing} ({self.config.bus_retries} retries): {one_line(e)}; "
                "the arm holds its last goal with torque on"
            )
            raise WidowXBusError(f"{self}: {self.fault}") from e

    # ---- calibration and set-up ----------------------------------------------------------------------
    @property
    def is_calibrated(self) -> bool:
        return self.bus.is_calibrated

    def calibrate(self) -> None:
        """Homing offsets at the zero pose and recorded ranges, as koch_follower does.

        The zero pose (not the middle of the range, as for the Koch arm) is the homing pose because the
        kinematics needs every joint at 0 there. The full-turn joints (waist, forearm roll, wrist rotate:
        0-4095 in wx250s.yaml) get the full turn, like koch_follower's shoulder_pan and wrist_roll; the
        shadows get their master's range, since they receive the master's goals."""
        self.bus.disable_torque()
        if self.calibration:
            user_input = input(
                f"Press ENTER to use provided calibration file associated with the id {self.id}, or type 'c' "
                "and press ENTER to run calibration: "
            )
            if user_input.strip().lower() != "c":
                logger.info(f"Writing calibration file associated with the id {self.id} to the motors")
                self._write_calibration(self.calibration)
                return
        logger.info(f"\nRunning calibration of {self}")
        for motor in self.bus.motors:
            self.bus.write("Drive_Mode", motor, DRIVE_MODES[motor])  # before homing: it flips the direction
            # extended position for the recording, as koch_follower: no wrap-around at 0/4095 meanwhile
            self.bus.write("Operating_Mode", motor, OperatingMode.EXTENDED_POSITION.value)

        input(ZERO_POSE_PROMPT.format(robot=self))
        homing_offsets = self.bus.set_half_turn_homings()

        recorded = [m for m in self.bus.motors if m not in FULL_TURN and m not in SHADOWS]
        print(
            f"Move {', '.join(recorded)} one after the other through their entire ranges of motion (the "
            "gripper fully closed and fully open).\nRecording positions. Press ENTER to stop..."
        )
        mins, maxes = self.bus.record_ranges_of_motion(recorded)
        for motor in FULL_TURN:
            mins[motor], maxes[motor] = 0, RESOLUTION - 1
        for shadow, master in SHADOWS.items():
            mins[shadow], maxes[shadow] = mins[master], maxes[master]

        self.calibration = {
            motor: MotorCalibration(
                id=m.id,
                drive_mode=DRIVE_MODES[motor],
                homing_offset=homing_offsets[motor],
                range_min=mins[motor],
                range_max=maxes[motor],
            )
            for motor, m in self.bus.motors.items()
        }
        self._write_calibration(self.calibration)
        self._save_calibration()
        closed, opened = (tick_to_joint_deg(t) for t in (mins[GRIPPER], maxes[GRIPPER]))
        print(
            f"Calibration saved to {self.calibration_fpath}. Gripper range {closed:.1f}..{opened:.1f} deg "
            "(used as closed..open unless --robot.gripper_closed_deg/--robot.gripper_open_deg say otherwise)"
        )

    def _write_calibration(self, calibration: dict[str, MotorCalibration]) -> None:
        """LeRobot's write_calibration and the drive modes, which it does not write but is_calibrated compares."""
        for motor, cal in calibration.items():
            self.bus.write("Drive_Mode", motor, cal.drive_mode)
        self.bus.write_calibration(calibration)

    def configure(self, holding: bool | None = None) -> None:
        """Operating modes, profiles, shadows (EEPROM: written with the torque off, which comes back on).

        Arm: position mode (3), as Interbotix's ``modes.yaml``, not koch_follower's extended position: the
        wx250s joints never turn more than the 0-4095 of one turn, and in position mode the servos hold the
        calibrated Min/Max_Position_Limit themselves, a limit below the software's. Velocity-based profile
        (Drive_Mode bit 2 left 0) capped at the yaml's Velocity_Limit (see ``WidowXConfig.profile_velocity``).
        Gripper: position mode too, with PWM_Limit as the grip force cap: the XL430-W250 has neither a
        current sensor nor current-based position mode (``MODEL_OPERATING_MODES`` in LeRobot's tables.py),
        and a position goal keeps the linear motor-angle-to-finger map of the sim's finger positions
        (Interbotix's own PWM-mode gripper has no position to map).

        The EEPROM part needs the torque off, so it runs only where the motors differ from it: an arm that
        already holds its pose (left so by a fault; ``holding``, read from the motors when not given) keeps
        holding it, and if its settings cannot be read or differ, the connect is refused with the torque on
        (switching it off would drop the arm). The goals are set to where the joints are before the torque
        comes on, so switching it on moves nothing."""
        if holding is None:
            holding = self._torque_is_on()
        if not self._eeprom_matches(holding):
            if holding:
                raise ArielError(
                    f"{self}: the arm holds its pose with torque on, and its motors' settings differ from what "
                    f"this robot needs; writing them needs the torque off, which would drop the arm. Support the "
                    f"arm, power-cycle it, then connect again"
                )
            self.bus.disable_torque(num_retry=self.config.bus_retries)
            self.bus.configure_motors()  # Return_Delay_Time 0
            for motor in self.bus.motors:
                self.bus.write("Drive_Mode", motor, DRIVE_MODES[motor])
                self.bus.write("Operating_Mode", motor, OperatingMode.POSITION.value)
                self.bus.write("Velocity_Limit", motor, VELOCITY_LIMIT)
            # A shadow executes the RAM writes (Goal_Position, Torque_Enable) sent to its Secondary_ID and
            # answers nothing; EEPROM writes to the master (drive mode, homing) never reach it
            for shadow, master in SHADOWS.items():
                self.bus.write("Secondary_ID", shadow, self.bus.motors[master].id)
            self.bus.write("PWM_Limit", GRIPPER, self.config.gripper_pwm_limit)
        for motor in self.bus.motors:  # RAM: written with the torque on or off alike
            self.bus.write("Profile_Velocity", motor, self.config.profile_velocity)
            self.bus.write("Profile_Acceleration", motor, self.config.profile_acceleration)
        if self.bus.calibration and all(m in self.bus.calibration for m in MASTERS):
            present = self.bus.sync_read("Present_Position", list(MASTERS), num_retry=self.config.bus_retries)
            self.bus.sync_write("Goal_Position", present, num_retry=self.config.bus_retries)
        self.bus.enable_torque(num_retry=self.config.bus_retries)

    def _eeprom_matches(self, holding: bool) -> bool:
        """Whether every motor already holds what configure() would write to its EEPROM. Unreadable: False
        for an arm at rest (configure it); for one that holds its pose, the bus's error (the torque stays on)."""
        try:
            for motor in self.bus.motors:
                want = {"Drive_Mode": DRIVE_MODES[motor], "Operating_Mode": OperatingMode.POSITION.value,
                        "Velocity_Limit": VELOCITY_LIMIT}  # fmt: skip
                if any(self.bus.read(r, motor, normalize=False) != v for r, v in want.items()):
                    return False
            shadows = all(self.bus.read("Secondary_ID", s, normalize=False) == self.bus.motors[m].id
                          for s, m in SHADOWS.items())  # fmt: skip
            return shadows and self.bus.read("PWM_Limit", GRIPPER, normalize=False) == self.config.gripper_pwm_limit
        except Exception as e:  # noqa: BLE001 - unreadable: configure an arm at rest
            if holding:
                raise ArielError(
                    f"the Dynamixel bus failed while reading the motors' settings of an arm that holds its pose "
                    f"({one_line(e)}); the torque stays on. Check the cable and the power, then connect again"
                ) from e
            return False

    def setup_motors(self) -> None:
        for motor in reversed(self.bus.motors):
            input(f"Connect the controller board to the '{motor}' motor only and press enter.")
            self.bus.setup_motor(motor)
            print(f"'{motor}' motor id set to {self.bus.motors[motor].id}")

    # ---- reading --------------------------------------------------------------------------------------
    def _require_calibration(self) -> None:
        """Angles need the calibration (connect(calibrate=False) without a file leaves none)."""
        missing = [m for m in self.bus.motors if m not in self.bus.calibration]
        if missing:
            raise ArielError(
                f"{self}: no calibration for {', '.join(missing)}: run lerobot-calibrate --robot.type=widowx "
                f"--robot.port={self.config.port} --robot.id={self.id}"
            )

    def _read_masters_deg(self) -> dict[str, float]:
        """Joint angles (degrees, 0 at the zero pose) of the masters, the gripper's motor angle included."""
        bus_deg = self.bus.sync_read("Present_Position", list(MASTERS), num_retry=self.config.bus_retries)
        return {m: v + offset_deg(self.bus.calibration[m]) for m, v in bus_deg.items()}

    @check_if_not_connected
    def get_observation(self) -> RobotObservation:
        self._require_calibration()
        with self._bus_guard("reading the joints"):
            pos = self._read_masters_deg()
        joints = np.radians([pos[j] for j in ARM_JOINTS])
        xyz, quat = self.controller.tcp_pose(joints)
        finger = self._finger_m(pos[GRIPPER])
        # The sim's state: the right finger's prismatic joint runs the other way (assets/wx250s.urdf)
        gripper_open = 1.0 if self.controller.gripper_open else 0.0
        values = [*joints, *xyz, *quat, finger, -finger, gripper_open]
        obs: RobotObservation = {name: float(v) for name, v in zip(ROBOT_STATE_NAMES, values, strict=True)}
        for name, cam in self.cameras.items():
            obs[name] = square_image(cam.read_latest(), self.config.image_size)
        return obs

    # ---- the gripper's linear map ----------------------------------------------------------------------
    def gripper_range_deg(self) -> tuple[float, float]:
        """The gripper motor's angle (degrees) at closed and at open fingers."""
        if self.config.gripper_closed_deg is not None:
            return self.config.gripper_closed_deg, self.config.gripper_open_deg
        cal = self.bus.calibration[GRIPPER]
        return tick_to_joint_deg(cal.range_min), tick_to_joint_deg(cal.range_max)

    def _finger_m(self, gripper_deg: float) -> float:
        closed, opened = self.gripper_range_deg()
        lim = self.config.limits
        frac = float(np.clip((gripper_deg - closed) / (opened - closed), 0.0, 1.0))
        return lim.finger_closed + frac * (lim.finger_open - lim.finger_closed)

    def _gripper_tick(self, finger_m: float) -> int:
        """The gripper goal for a finger opening, a whole tick within the closed..open range."""
        closed, opened = self.gripper_range_deg()
        lim = self.config.limits
        frac = float(np.clip((finger_m - lim.finger_closed) / (lim.finger_open - lim.finger_closed), 0.0, 1.0))
        lo, hi = sorted(joint_deg_to_tick(d) for d in (closed, opened))
        tick = round(joint_deg_to_tick(closed + frac * (opened - closed)))
        return int(min(max(tick, math.ceil(lo)), math.floor(hi)))

    # ---- commanding -------------------------------------------------------------------------------------
    @staticmethod
    def _ticks_toward(target_deg: np.ndarray, measured_deg: np.ndarray) -> np.ndarray:
        return ticks_toward(np.asarray(target_deg, dtype=float), np.asarray(measured_deg, dtype=float))

    def _arm_ticks(self, target_deg: np.ndarray, measured_deg: np.ndarray, keep_in_box: bool = True) -> np.ndarray:
        """Whole-tick arm goals toward ``target_deg``, rounded toward the measured ticks (so the joint limits
        and the step bound still hold), with the tool kept in the workspace box as the motors will execute
        them: the controller's WorkspaceGuard, the one rule widowx_sim obeys too, checks the quantised
        goals (rounding can move the tool by about a millimetre, outside from the box's edge)."""

        def quantise(joints_deg: np.ndarray) -> np.ndarray:
            return tick_to_joint_deg(self._ticks_toward(joints_deg, measured_deg).astype(float))

        goal = quantise(target_deg)
        if keep_in_box:
            goal = self.controller.workspace.guard(np.asarray(target_deg, dtype=float), measured_deg, quantise)
        return np.round(joint_deg_to_tick(goal)).astype(int)

    def _write_goals(self, ticks: dict[str, int]) -> None:
        goals = {m: goal_bus_deg(int(t), self.bus.calibration[m]) for m, t in ticks.items()}
        self.bus.sync_write("Goal_Position", goals, num_retry=self.config.bus_retries)
        self.parked = False

    def _hold_action(self) -> RobotAction:
        return dict.fromkeys(ROBOT_ACTION_NAMES, 0.0)  # no motion, the gripper latch as it is

    def _log_refusal(self, exc: ActionRefused) -> None:
        self.refusals += 1
        if self.refusals % REFUSAL_LOG_EVERY == 1:
            logger.warning(f"{self}: action refused, the arm holds still: {one_line(exc)} ({self.refusals} refused)")

    @check_if_not_connected
    def send_action(self, action: RobotAction) -> RobotAction:
        """One bounded step of the end-effector action from the measured joints.

        Returns the action executed: the tool motion of the goals actually sent, after the workspace box,
        the joint limits and the step bound shortened it, in the action's units (what lerobot-record logs).
        A refused action (not 7 finite numbers) writes nothing: the arm holds still, one warning line is
        logged (the first, then every 100th) and the hold action (all zeros) is returned."""
        self._require_calibration()
        try:
            given = parse_action(action)  # a malformed action is refused before the bus is touched
            with self._bus_guard("reading the joints"):
                pos = self._read_masters_deg()
            measured = np.array([pos[j] for j in ARM_JOINTS])
            cmd = self.controller.command(action, np.radians(measured))
        except ActionRefused as e:
            self._log_refusal(e)
            return self._hold_action()
        arm = self._arm_ticks(np.degrees(cmd.joints), measured)
        ticks = {**dict(zip(ARM_JOINTS, arm, strict=True)), GRIPPER: self._gripper_tick(cmd.finger)}
        with self._bus_guard("sending the goal positions"):
            self._write_goals(ticks)
        goal = np.radians(tick_to_joint_deg(arm.astype(float)))
        executed = self.controller.executed_action(np.radians(measured), goal, float(given[-1]))
        return dict(zip(ROBOT_ACTION_NAMES, executed.tolist(), strict=True))

    @check_if_not_connected
    def move_to_neutral(self) -> None:
        """Neutral pose (``limits.neutral_tcp``, tool down, its IK checked) with the gripper open, in bounded
        steps. From inside the workspace box the tool moves straight to neutral through the controller (so it
        stays in the box: a straight joint-space line can swing it out), then the joints settle; from outside,
        a joint-space line (this is how the arm gets in)."""
        self._require_calibration()
        target = np.degrees(self.controller.neutral_joints())
        self.controller.reset()  # the gripper latch opens, as the sim's reset does
        with self._bus_guard("moving to neutral"):
            measured = self._read_arm_deg()
            for _ in range(NEUTRAL_APPROACH_STEPS):
                if self.controller.workspace.outside_m(measured) > 0 or self._arrived(target, measured, 0.5):
                    break
                action = self.controller.action_toward(np.radians(target), np.radians(measured))
                if np.abs(action[:6]).max() < 0.01:
                    break
                cmd = self.controller.command(action, np.radians(measured))
                ticks = self._arm_ticks(np.degrees(cmd.joints), measured)
                self._write_goals({**dict(zip(ARM_JOINTS, ticks, strict=True)), GRIPPER: self._open_tick()})
                time.sleep(1.0 / FPS)
                measured = self._read_arm_deg()
        self._move_joints(target, "neutral", keep_in_box=True)

    def _open_tick(self) -> int:
        return self._gripper_tick(self.config.limits.finger_open)

    @check_if_not_connected
    def park(self) -> None:
        """The parking pose (``park_joints_deg``, Interbotix's sleep pose: the arm folded onto its rest),
        via neutral, in bounded steps. From there the torque can go off without the arm falling."""
        self._require_calibration()
        target = np.asarray(self.config.park_joints_deg, dtype=float)
        if not self._arrived(target, self._guarded_read("reading the joints")):
            self.move_to_neutral()
            self._move_joints(target, "the parking pose", keep_in_box=False)
        self.parked = True

    def _guarded_read(self, doing: str) -> np.ndarray:
        with self._bus_guard(doing):
            return self._read_arm_deg()

    def _move_joints(self, target: np.ndarray, name: str, keep_in_box: bool) -> None:
        """Steps of at most ``limits.max_joint_step_deg`` from the measured joints at the control rate, then
        ``settle_timeout_s`` for every joint to come within ``settle_tolerance_deg``, the gripper open. A
        joint that does not arrive raises one line naming it; the torque stays on (the arm holds where it
        is). ``keep_in_box``: a step from inside the workspace box stays inside it."""
        open_tick = self._open_tick()
        period = 1.0 / FPS
        with self._bus_guard(f"moving to {name}"):
            measured = goal = self._read_arm_deg()
            n_steps = math.ceil(float(np.max(np.abs(target - measured))) / self.config.limits.max_joint_step_deg)
            deadline = time.monotonic() + n_steps * period + self.config.settle_timeout_s
            while not self._arrived(target, measured) and time.monotonic() < deadline:
                step = np.degrees(self.controller.step_toward(np.radians(target), np.radians(measured)))
                inside = keep_in_box and self.controller.workspace.outside_m(measured) == 0.0
                ticks = self._arm_ticks(step, measured, keep_in_box=inside)
                self._write_goals({**dict(zip(ARM_JOINTS, ticks, strict=True)), GRIPPER: open_tick})
                goal = tick_to_joint_deg(ticks.astype(float))
                time.sleep(period)
                measured = self._read_arm_deg()
        if not self._arrived(target, measured):
            raise ArielError(self._not_arrived_message(target, measured, goal, name))

    def _read_arm_deg(self) -> np.ndarray:
        pos = self._read_masters_deg()
        return np.array([pos[j] for j in ARM_JOINTS])

    def _arrived(self, target_deg: np.ndarray, measured_deg: np.ndarray, fraction: float = 1.0) -> bool:
        return bool(np.all(np.abs(target_deg - measured_deg) <= fraction * self.config.settle_tolerance_deg))

    def _not_arrived_message(self, target_deg: np.ndarray, measured_deg: np.ndarray, goal_deg: np.ndarray,
                             name: str = "neutral") -> str:
        """The joints short of neutral, those that did not follow their last goal (stuck, blocked) first."""
        tol = self.config.settle_tolerance_deg
        late = []
        for j, t, m, g in zip(ARM_JOINTS, target_deg, measured_deg, goal_deg, strict=True):
            if abs(t - m) > tol:
                stuck = abs(g - m) > tol
                note = f", its goal {g:.1f}: it does not follow" if stuck else ""
                late.append((not stuck, f"{j} at {m:.1f} deg ({name.removeprefix('the ')} {t:.1f}{note})"))
        return (
            f"{self}: the arm did not reach {name} within {self.config.settle_timeout_s} s of settling "
            f"(tolerance {tol} deg): {', '.join(text for _, text in sorted(late))}; torque stays on"
        )
