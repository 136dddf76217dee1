"""ARIEL's 7-D action to safe joint targets for a WidowX, the LeRobot way, shared by ``widowx`` and ``widowx_sim``.

The action (the simulator's action space, ``dataset_schema.ROBOT_ACTION_NAMES``): tool-centre-point
x/y/z and roll/pitch/yaw deltas in [-1, 1] (world frame, scaled by ``WidowXLimits.xyz_action_scale`` and
``rot_action_scale``), and a gripper command (> threshold opens, < -threshold closes, else holds).

It reaches the joints through one ``RobotProcessorPipeline`` of LeRobot's end-effector steps
(``robots/so_follower/robot_kinematic_processor.py``) on LeRobot's placo kinematics:

    ArielActionToEEDelta        ours: the sim's world-frame rotation delta as the body-frame rotation vector
                                that EEReferenceAndDelta applies (R_new = R_delta R = R (R^T R_delta R)),
                                and the sim's carrying limit: with the gripper closed (or closing) the xyz
                                step is at most ``WidowXLimits.carry_xyz_step`` long, and its x, y
                                stay in ``carry_xy_low/high`` (the sim's carrying box)
    EEReferenceAndDelta         LeRobot: target pose = current pose (FK of the measured joints) + delta
    EEBoundsAndSafety           LeRobot: the target position clipped to the workspace box
    GripperCommandToFinger      ours: the sim's latched open/close command, not LeRobot's velocity
                                integration (GripperVelocityToJoint), which would drift with a held key
    InverseKinematicsEEToJoints LeRobot: IK from the measured joints (WidowXKinematics: iterated, see there)
    JointSafety                 ours: joint limits less a margin, a maximum step per command from the
                                measured joints (the whole step scaled, so the tool keeps its direction),
                                the fingers' range; nothing non-finite leaves it
    WorkspaceGuard              ours: the forward kinematics of the commanded joints inside the workspace
                                box (the IK may not reach a clipped target), else a shorter step

Before the pipeline, ``parse_action`` refuses anything that is not 7 finite numbers (wrong shape,
missing keys, NaN, inf): the robot then holds still and logs one line. Finite values are clipped to
[-1, 1], so 1e6 is a full-scale step, then bounded again by every step above.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pybullet as p
from lerobot.processor import RobotActionProcessorStep, RobotProcessorPipeline
from lerobot.processor.converters import robot_action_observation_to_transition, transition_to_robot_action
from lerobot.robots.so_follower.robot_kinematic_processor import (
    EEBoundsAndSafety,
    EEReferenceAndDelta,
    InverseKinematicsEEToJoints,
)
from lerobot.utils.rotation import Rotation

from ...dataset_schema import ARM_JOINTS, ROBOT_ACTION_NAMES
from ...sim.robot import DOWN_ORIENTATION, keep_in_carry_box
from .config_control import WidowXLimits
from .kinematics import WidowXKinematics, rotation_error_deg

GRIPPER = "gripper"
NEUTRAL_TOLERANCE_MM, NEUTRAL_TOLERANCE_DEG = 1.0, 1.0  # how close the IK must put the tool at neutral
PATH_FRACTIONS = (0.25, 0.5, 0.75, 1.0)  # of a joint step, where WorkspaceGuard checks the tool


class ActionRefused(ValueError):  # noqa: N818 - a refusal, not a failure of the robot
    """An action the robot will not execute (it holds still instead); the message says why."""


def _joints(values: dict) -> np.ndarray:
    """The arm's joint values (degrees, ARM_JOINTS order) of a pipeline action or observation dict."""
    return np.array([values[f"{j}.pos"] for j in ARM_JOINTS], dtype=float)


def _set_joints(action: dict, joints_deg: np.ndarray) -> None:
    for j, v in zip(ARM_JOINTS, joints_deg, strict=True):
        action[f"{j}.pos"] = float(v)


def parse_action(action: Any) -> np.ndarray:
    """A 7-vector in [-1, 1] from a ``{name: value}`` dict (ROBOT_ACTION_NAMES) or an array of 7 numbers."""
    if isinstance(action, dict):
        missing = [k for k in ROBOT_ACTION_NAMES if k not in action]
        if missing:
            raise ActionRefused(f"action lacks {missing} (needs {list(ROBOT_ACTION_NAMES)})")
        values = [action[k] for k in ROBOT_ACTION_NAMES]
    else:
        values = action
    try:
        raw = np.asarray(values)
    except (TypeError, ValueError):
        raise ActionRefused(f"action is not numeric: {str(values)[:80]}") from None
    if raw.dtype.kind not in "iuf":  # strings ("0.5"), None, objects, booleans: not an action
        raise ActionRefused(f"action is not numeric: {str(values)[:80]}")
    a = raw.astype(np.float64).reshape(-1) if raw.ndim <= 1 else None
    if a is None or a.shape != (len(ROBOT_ACTION_NAMES),):
        raise ActionRefused(f"action has shape {np.shape(values)}, not ({len(ROBOT_ACTION_NAMES)},)")
    if not np.all(np.isfinite(a)):
        raise ActionRefused(f"action is not finite: {np.array2string(a, precision=3)}")
    return np.clip(a, -1.0, 1.0)


@dataclass
class ArielActionToEEDelta(RobotActionProcessorStep):
    kinematics: WidowXKinematics
    limits: WidowXLimits
    gripper: GripperCommandToFinger  # its latched state: a closed gripper's step is limited as in the sim

    def action(self, action: dict) -> dict:
        a = np.asarray([action.pop(k) for k in ROBOT_ACTION_NAMES], dtype=float)
        lim = self.limits
        closing = a[6] < -lim.gripper_threshold or (a[6] <= lim.gripper_threshold and not self.gripper.is_open)
        if closing and lim.carry_xyz_step is not None:
            length = float(np.linalg.norm(a[:3])) * lim.xyz_action_scale
            if length > lim.carry_xyz_step:
                a[:3] *= lim.carry_xyz_step / length
        tool = self.kinematics.forward_kinematics(_joints(self.transition.get("observation")))
        if closing and lim.carry_xy_low is not None:
            pos = tool[:3, 3] + np.asarray(lim.base_position, dtype=float)
            target = keep_in_carry_box(pos, pos + a[:3] * lim.xyz_action_scale, lim.carry_xy_low, lim.carry_xy_high)
            a[:3] = (target - pos) / lim.xyz_action_scale
        rot = tool[:3, :3]
        quat = p.getQuaternionFromEuler(a[3:6] * lim.rot_action_scale)  # the sim's delta (sim/robot.py)
        w_world = Rotation.from_matrix(np.asarray(p.getMatrixFromQuaternion(quat)).reshape(3, 3)).as_rotvec()
        w_body = rot.T @ w_world
        action.update(enabled=True, target_x=a[0], target_y=a[1], target_z=a[2],
                      target_wx=w_body[0], target_wy=w_body[1], target_wz=w_body[2], gripper_vel=a[6])  # fmt: skip
        return action

    def transform_features(self, features):
        return features


@dataclass
class GripperCommandToFinger(RobotActionProcessorStep):
    limits: WidowXLimits
    is_open: bool = True

    def action(self, action: dict) -> dict:
        cmd = float(action.pop("ee.gripper_vel"))
        if cmd > self.limits.gripper_threshold:
            self.is_open = True
        elif cmd < -self.limits.gripper_threshold:
            self.is_open = False
        action["ee.gripper_pos"] = self.limits.finger_open if self.is_open else self.limits.finger_closed
        return action

    def reset(self) -> None:
        self.is_open = True

    def transform_features(self, features):
        return features


@dataclass
class JointSafety(RobotActionProcessorStep):
    limits: WidowXLimits
    low: np.ndarray = field(init=False)
    high: np.ndarray = field(init=False)

    def __post_init__(self):
        m = self.limits.joint_margin_deg
        self.low = np.array([self.limits.joint_limits_deg[j][0] + m for j in ARM_JOINTS])
        self.high = np.array([self.limits.joint_limits_deg[j][1] - m for j in ARM_JOINTS])

    def bound(self, target_deg: np.ndarray, measured_deg: np.ndarray) -> np.ndarray:
        """``target_deg`` within the joint limits, at most one step from the measured joints (non-finite: hold).

        The step is taken from where the joints really are, also outside the limits (the sleep pose, an arm
        moved by hand): such a joint is led back in by bounded steps, never jumped to the limit. Each joint's
        command lies between its measured value and its target clipped into the limits. The step is scaled
        as a whole, not clipped per joint, so the tool keeps its direction of motion."""
        measured = np.asarray(measured_deg, dtype=float)
        target = np.clip(np.where(np.isfinite(target_deg), target_deg, measured), self.low, self.high)
        delta = target - measured
        largest = float(np.max(np.abs(delta)))
        if largest > self.limits.max_joint_step_deg:
            delta *= self.limits.max_joint_step_deg / largest
        return measured + delta

    def within(self, joints_deg: np.ndarray) -> bool:
        """Whether every joint is inside its limit less the margin."""
        return bool(np.all((joints_deg >= self.low - 1e-9) & (joints_deg <= self.high + 1e-9)))

    def action(self, action: dict) -> dict:
        _set_joints(action, self.bound(_joints(action), _joints(self.transition.get("observation"))))
        finger = float(action[f"{GRIPPER}.pos"])
        if not np.isfinite(finger):
            finger = self.limits.finger_open
        action[f"{GRIPPER}.pos"] = float(np.clip(finger, self.limits.finger_closed, self.limits.finger_open))
        return action

    def transform_features(self, features):
        return features


@dataclass
class WorkspaceGuard(RobotActionProcessorStep):
    """The tool centre point of the commanded joints stays in the workspace box, whatever the IK returned.

    EEBoundsAndSafety clips only the IK's target; where the IK cannot reach it (a wrist at its limit), the
    joints it returns can put the tool outside. Here the forward kinematics of the commanded joints is
    checked, and the step from the measured joints is shortened (bisection) until it is inside; from a
    pose a little outside, only commands inside are taken (else the arm holds); from far outside (moved by
    hand), none that take the tool farther from the box."""

    kinematics: WidowXKinematics
    limits: WidowXLimits
    bisections: int = 10
    band_m: float = 0.02

    def __post_init__(self):
        base = np.asarray(self.limits.base_position, dtype=float)
        self.low = np.asarray(self.limits.workspace_low, dtype=float) - base
        self.high = np.asarray(self.limits.workspace_high, dtype=float) - base

    def outside_m(self, joints_deg: np.ndarray) -> float:
        """How far (m) the tool is outside the box for these joints, 0 inside."""
        pos = self.kinematics.forward_kinematics(np.asarray(joints_deg, dtype=float))[:3, 3]
        return float(np.linalg.norm(np.maximum(self.low - pos, 0) + np.maximum(pos - self.high, 0)))

    def path_outside_m(self, measured_deg: np.ndarray, target_deg: np.ndarray) -> float:
        """How far outside the box the tool gets on the way: the servos move in joint space, whose straight
        line is a curve for the tool, so points along the step are checked, not only its end."""
        delta = target_deg - measured_deg
        return max(self.outside_m(measured_deg + f * delta) for f in PATH_FRACTIONS)

    def guard(self, target_deg: np.ndarray, measured_deg: np.ndarray, quantise=None) -> np.ndarray:
        """The longest part of the step toward ``target_deg`` whose path keeps the tool in the box.

        ``quantise`` maps joints to what the motors will execute (the real arm's whole encoder ticks): the
        executed joints are checked, not the float ones, since rounding can move the tool by about a
        millimetre, and from the box's edge that would be outside, step after step."""
        q = quantise or (lambda joints: joints)
        outside = self.outside_m(measured_deg)
        # Near the box (servo lag, a push) the command must be inside it; only from far outside (the sleep
        # pose, moved by hand) may it stay outside, if no farther than now. Without the band, lag would
        # ratchet the allowance outward step by step.
        allowed = outside if outside > self.band_m else 0.0
        if self.path_outside_m(measured_deg, q(target_deg)) <= allowed:
            return q(target_deg)
        if outside > allowed:  # a little outside and the command does not go in: hold still
            return q(measured_deg)
        lo, hi = 0.0, 1.0
        delta = target_deg - measured_deg
        for _ in range(self.bisections):
            mid = (lo + hi) / 2
            if self.path_outside_m(measured_deg, q(measured_deg + mid * delta)) <= allowed:
                lo = mid
            else:
                hi = mid
        return q(measured_deg + lo * delta)

    def action(self, action: dict) -> dict:
        _set_joints(action, self.guard(_joints(action), _joints(self.transition.get("observation"))))
        return action

    def transform_features(self, features):
        return features


@dataclass
class JointCommand:
    """Joint targets (radians, ARM_JOINTS order), the fingers' target opening (m) and the gripper state."""

    joints: np.ndarray
    finger: float
    gripper_open: bool


class ArmController:
    """ARIEL actions to bounded joint commands for one arm; ``reset()`` between episodes."""

    def __init__(self, limits: WidowXLimits | None = None, kinematics: WidowXKinematics | None = None):
        self.limits = limits or WidowXLimits()
        self.kinematics = kinematics or WidowXKinematics(self.limits.ik_iterations, restarts=self.limits.ik_restarts)
        self.base = np.asarray(self.limits.base_position, dtype=float)
        self.gripper = GripperCommandToFinger(self.limits)
        self.safety = JointSafety(self.limits)
        self.workspace = WorkspaceGuard(self.kinematics, self.limits)
        s = self.limits.xyz_action_scale
        self.pipeline = RobotProcessorPipeline[tuple[dict, dict], dict](
            steps=[
                ArielActionToEEDelta(self.kinematics, self.limits, self.gripper),
                EEReferenceAndDelta(
                    self.kinematics, {"x": s, "y": s, "z": s}, list(ARM_JOINTS), use_latched_reference=False
                ),  # fmt: skip
                # The workspace clip; the jump check is left to JointSafety's per-joint bound (a 1 m jump
                # limit never fires inside a workspace this size, so LeRobot's warning never prints)
                EEBoundsAndSafety(
                    {
                        "min": np.asarray(self.limits.workspace_low) - self.base,
                        "max": np.asarray(self.limits.workspace_high) - self.base,
                    },
                    max_ee_step_m=1.0,
                    raise_on_jump=False,
                ),  # fmt: skip
                self.gripper,
                InverseKinematicsEEToJoints(self.kinematics, [*ARM_JOINTS, GRIPPER], orientation_weight=1.0),
                self.safety,
                self.workspace,  # after the joint bounds: shortening keeps them
            ],
            to_transition=robot_action_observation_to_transition,
            to_output=transition_to_robot_action,
        )

    def reset(self) -> None:
        self.pipeline.reset()

    @property
    def gripper_open(self) -> bool:
        return self.gripper.is_open

    def _joint_obs(self, joints_rad: np.ndarray) -> dict:
        obs = {f"{j}.pos": float(v) for j, v in zip(ARM_JOINTS, np.degrees(joints_rad), strict=True)}
        obs[f"{GRIPPER}.pos"] = self.limits.finger_open if self.gripper.is_open else self.limits.finger_closed
        return obs

    def command(self, action: Any, joints_rad: np.ndarray) -> JointCommand:
        """The bounded joint command for ``action`` from the measured joints; raises ActionRefused."""
        a = parse_action(action)
        measured = np.asarray(joints_rad, dtype=float)
        if measured.shape != (len(ARM_JOINTS),) or not np.all(np.isfinite(measured)):
            raise ActionRefused(f"the measured joints are not {len(ARM_JOINTS)} finite values: {measured}")
        out = self.pipeline((dict(zip(ROBOT_ACTION_NAMES, a.tolist(), strict=True)), self._joint_obs(measured)))
        joints = np.radians([out[f"{j}.pos"] for j in ARM_JOINTS])
        return JointCommand(joints, float(out[f"{GRIPPER}.pos"]), self.gripper.is_open)

    # ---- the pose between trials -------------------------------------------------------------
    def tcp_pose(self, joints_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool centre point position (world frame) and quaternion (xyzw) for the given joints."""
        t = self.kinematics.forward_kinematics(np.degrees(joints_rad))
        return t[:3, 3] + self.base, Rotation.from_matrix(t[:3, :3]).as_quat()

    def executed_action(self, measured_rad: np.ndarray, goal_rad: np.ndarray, gripper: float) -> np.ndarray:
        """The 7-D action (the inverse of ArielActionToEEDelta) that moves the tool from the measured joints to
        the joints actually commanded, after every bound shortened the step: what a dataset should log."""
        before = self.kinematics.forward_kinematics(np.degrees(measured_rad))
        after = self.kinematics.forward_kinematics(np.degrees(goal_rad))
        xyz = (after[:3, 3] - before[:3, 3]) / self.limits.xyz_action_scale
        turn = after[:3, :3] @ before[:3, :3].T  # the world-frame rotation the step made
        quat = Rotation.from_matrix(turn).as_quat()
        scale = self.limits.rot_action_scale
        rot = np.asarray(p.getEulerFromQuaternion(quat)) / scale if scale else np.zeros(3)
        return np.clip(np.concatenate([xyz, rot, [gripper]]), -1.0, 1.0)

    def action_toward(self, target_rad: np.ndarray, measured_rad: np.ndarray) -> np.ndarray:
        """The 7-D action (gripper open) that moves the tool straight toward its pose at ``target_rad``: what
        takes the arm to neutral through the pipeline, so in the workspace box and by bounded steps, where a
        straight line in joint space could swing the tool out of the box."""
        target = self.kinematics.forward_kinematics(np.degrees(target_rad))
        now = self.kinematics.forward_kinematics(np.degrees(measured_rad))
        xyz = (target[:3, 3] - now[:3, 3]) / self.limits.xyz_action_scale
        quat = Rotation.from_matrix(target[:3, :3] @ now[:3, :3].T).as_quat()
        scale = self.limits.rot_action_scale
        rot = np.asarray(p.getEulerFromQuaternion(quat)) / scale if scale else np.zeros(3)
        return np.clip(np.concatenate([xyz, rot, [1.0]]), -1.0, 1.0)

    def neutral_joints(self, seed_rad: np.ndarray | None = None) -> np.ndarray:
        """Joints (rad) that put the tool at ``neutral_tcp`` pointing down; ArielError if the IK cannot."""
        target = np.eye(4)
        target[:3, :3] = np.asarray(p.getMatrixFromQuaternion(DOWN_ORIENTATION)).reshape(3, 3)
        target[:3, 3] = np.asarray(self.limits.neutral_tcp) - self.base
        if seed_rad is None:
            x, y = target[0, 3], target[1, 3]
            seed_rad = np.array([np.arctan2(y, x), 0.0, 0.0, 0.0, 0.5, 0.0])
        kin = WidowXKinematics.inverse_kinematics
        q = kin(self.kinematics, np.degrees(seed_rad), target)
        for _ in range(10):  # from far away placo needs more than one call's iterations
            q = kin(self.kinematics, q, target)
        reached = self.kinematics.forward_kinematics(q)
        miss_mm = float(np.linalg.norm(reached[:3, 3] - target[:3, 3])) * 1e3
        miss_deg = rotation_error_deg(reached[:3, :3], target[:3, :3])
        if miss_mm > NEUTRAL_TOLERANCE_MM or miss_deg > NEUTRAL_TOLERANCE_DEG or not self.safety.within(q):
            from ...errors import ArielError

            raise ArielError(
                f"no joint pose puts the tool at --robot.limits.neutral_tcp={list(self.limits.neutral_tcp)} "
                f"pointing down within the joint limits (the IK is {miss_mm:.1f} mm, {miss_deg:.1f} deg off): "
                "choose a neutral_tcp inside the workspace box, nearer the base"
            )
        return np.radians(q)

    def step_toward(self, target_rad: np.ndarray, measured_rad: np.ndarray) -> np.ndarray:
        """One bounded step (rad) from the measured joints toward ``target_rad``."""
        return np.radians(self.safety.bound(np.degrees(target_rad), np.degrees(measured_rad)))
