"""The simulated WidowX 250 6-DOF: end-effector delta control through PyBullet inverse kinematics."""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources

import numpy as np
import pybullet as p

from ..dataset_schema import ARM_JOINTS, FINGER_JOINTS
from .bullet import Bullet

TCP_LINK = "ee_gripper_link"
# Gripper pointing straight down, fingers opening along the world x axis, arm facing +y.
DOWN_ORIENTATION = tuple(p.getQuaternionFromEuler((0.0, np.pi / 2, np.pi / 2)))



def keep_in_carry_box(pos: np.ndarray, target: np.ndarray, low, high) -> np.ndarray:
    """``target`` with its x, y clipped to the box [low, high] widened to take in ``pos``: a tool outside the box
    (it grasped an object lying there) may move in or stay, never farther out."""
    out = np.array(target, dtype=np.float64)
    out[:2] = np.clip(out[:2], np.minimum(low, pos[:2]), np.maximum(high, pos[:2]))
    return out


def carry_box_is_valid(low, high) -> bool:
    """Both None (no box), or two (x, y) pairs with low below high on each axis."""
    if low is None or high is None:
        return low is None and high is None
    return len(low) == len(high) == 2 and all(lo < hi for lo, hi in zip(low, high, strict=True))


def urdf_path() -> str:
    return str(resources.files("lerobot_ariel") / "assets" / "wx250s.urdf")


@dataclass(frozen=True)
class RobotSettings:
    base_position: tuple[float, float, float] = (0.6, 0.0, -0.37)
    neutral_tcp: tuple[float, float, float] = (0.6, 0.22, -0.22)
    # Per-step limits of the end-effector delta for an action of magnitude 1.
    xyz_action_scale: float = 0.07
    rot_action_scale: float = 0.2
    # While the gripper is closed the tool moves at most this far per action (metres, the length of the xyz
    # step; None: no limit). A full-scale move with an object in the fingers throws it out of the arm's reach
    # (RESULTS, unscheduled resets). Off by default: at 0.04 the forward success of the held-out sweep fell
    # (RESULTS, "Issue 24, sixth session").
    carry_xyz_step: float | None = None
    # While the gripper is closed the tool's x, y stay in this box (world frame; None: the workspace only), so
    # an object carried and let go lands where the arm can still reach it; the scene's spawn area,
    # (0.43, 0.12)-(0.77, 0.38), lies 6-8 cm inside the reach check's bounds. Off by default: on the held-out
    # sweep it did not lower the resets, which are objects leaving a closed gripper during fast moves, not
    # objects carried to the edge (RESULTS, "Issue 24, seventh session").
    carry_xy_low: tuple[float, float] | None = None
    carry_xy_high: tuple[float, float] | None = None
    # Box the tool centre point is clipped to (world frame).
    workspace_low: tuple[float, float, float] = (0.38, 0.06, -0.362)
    workspace_high: tuple[float, float, float] = (0.82, 0.42, -0.08)
    finger_open: float = 0.037
    finger_closed: float = 0.015
    finger_force: float = 30.0
    finger_position_gain: float = 0.3
    arm_forces: tuple[float, ...] = (60.0, 80.0, 60.0, 20.0, 20.0, 10.0)
    arm_position_gain: float = 0.3
    # A new arm target is reached over this many physics substeps (of an action's 10), the joint targets moved
    # linearly from the last one (None: set at once), as the real arm's servos move on a time-based profile.
    # Set at once, the position control rushes the tool to about 2.5 times its mean speed within each action
    # and brakes it at about 12 g, which squeezes an object held 1-2 cm off-centre out of the fingers. With 8,
    # the held-out sweep's default needed 7 unscheduled resets in 1,800 trials instead of 30 (RESULTS, "Issue
    # 24, ninth session").
    joint_ramp_substeps: int | None = 8
    ik_iterations: int = 100
    ik_damping: float = 1e-3
    # Extra substeps run when the gripper opens or closes, so a grasp completes within one action.
    gripper_toggle_substeps: int = 15
    gripper_threshold: float = 0.5

    def __post_init__(self):
        from ..errors import ArielError

        if self.joint_ramp_substeps is not None and not (
            isinstance(self.joint_ramp_substeps, int) and self.joint_ramp_substeps >= 1
        ):
            raise ArielError(
                f"RobotSettings.joint_ramp_substeps must be a whole number of substeps >= 1 or None, "
                f"got {self.joint_ramp_substeps!r}"
            )
        if not carry_box_is_valid(self.carry_xy_low, self.carry_xy_high):
            raise ArielError(
                "RobotSettings.carry_xy_low/carry_xy_high must both be None or (x, y) pairs with low < high, "
                f"got {self.carry_xy_low} / {self.carry_xy_high}"
            )


@dataclass
class WidowX250:
    sim: Bullet
    settings: RobotSettings = field(default_factory=RobotSettings)

    def __post_init__(self):
        c = self.sim.client
        self.body = c.loadURDF(
            urdf_path(),
            basePosition=self.settings.base_position,
            useFixedBase=True,
            flags=p.URDF_ENABLE_CACHED_GRAPHICS_SHAPES,
        )
        names = {c.getJointInfo(self.body, j)[1].decode(): j for j in range(c.getNumJoints(self.body))}
        links = {c.getJointInfo(self.body, j)[12].decode(): j for j in range(c.getNumJoints(self.body))}
        self.arm = [names[n] for n in ARM_JOINTS]
        self.fingers = [names[n] for n in FINGER_JOINTS]
        self.tcp = links[TCP_LINK]
        self._prop = names["gripper"]
        movable = [j for j in range(c.getNumJoints(self.body)) if c.getJointInfo(self.body, j)[2] != p.JOINT_FIXED]
        self._ik_slots = [movable.index(j) for j in self.arm]
        self._num_movable = len(movable)
        self.lower = np.asarray([c.getJointInfo(self.body, j)[8] for j in self.arm])
        self.upper = np.asarray([c.getJointInfo(self.body, j)[9] for j in self.arm])
        for link in [-1, *range(c.getNumJoints(self.body))]:
            c.changeDynamics(self.body, link, lateralFriction=1.0)
        for j in self.fingers:
            c.changeDynamics(self.body, j, lateralFriction=2.0, spinningFriction=0.01, frictionAnchor=True)
        # The two fingers are geared like the real gripper, so a grasp centres the object instead of
        # letting it slide between two independently driven fingers.
        gear = c.createConstraint(
            self.body, self.fingers[0], self.body, self.fingers[1], p.JOINT_GEAR, [0, 1, 0], [0, 0, 0], [0, 0, 0]
        )
        c.changeConstraint(gear, gearRatio=1, maxForce=10, erp=0.2)
        c.changeDynamics(self.body, -1, activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING)
        self._commanded: np.ndarray | None = None  # the arm's last joint target
        self._ramp: tuple[np.ndarray, np.ndarray, int] | None = None  # (from, to, substeps done)
        self.neutral_joints = self._solve_neutral()
        self.gripper_open = True
        self.reset_arm()

    # --- kinematics -------------------------------------------------------------------------
    def _solve_neutral(self) -> np.ndarray:
        c = self.sim.client
        x, y, z = self.settings.neutral_tcp
        bx, by, _ = self.settings.base_position
        guess = np.array([np.arctan2(y - by, x - bx), 0.0, 0.0, 0.0, 0.5, 0.0])
        for j, q in zip(self.arm, guess, strict=True):
            c.resetJointState(self.body, j, q)
        q = guess
        for _ in range(5):  # IK from the previous solution converges to the exact pose
            q = self.inverse_kinematics(self.settings.neutral_tcp, DOWN_ORIENTATION)
            for j, qi in zip(self.arm, q, strict=True):
                c.resetJointState(self.body, j, qi)
        return q

    def inverse_kinematics(self, pos, orn) -> np.ndarray:
        sol = self.sim.client.calculateInverseKinematics(
            self.body,
            self.tcp,
            targetPosition=list(pos),
            targetOrientation=list(orn),
            # Damped least squares without the null-space terms: it converges to the exact pose
            # (the null-space variant stops millimetres short) and is several times faster.
            jointDamping=[self.settings.ik_damping] * self._num_movable,
            maxNumIterations=self.settings.ik_iterations,
            residualThreshold=1e-5,
        )
        return np.clip([sol[s] for s in self._ik_slots], self.lower, self.upper)

    def set_joints(self, q) -> None:
        """Teleport the arm to joint positions ``q`` (6,) and hold them."""
        c = self.sim.client
        for j, qi in zip(self.arm, q, strict=True):
            c.resetJointState(self.body, j, float(qi))
        self._commanded = None  # a teleported arm holds its pose at once: nothing to ramp from
        self._command_arm(q)

    # --- state ------------------------------------------------------------------------------
    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        state = self.sim.client.getLinkState(self.body, self.tcp, computeForwardKinematics=True)
        return np.asarray(state[4]), np.asarray(state[5])

    def joint_positions(self) -> np.ndarray:
        return np.asarray([s[0] for s in self.sim.client.getJointStates(self.body, self.arm)])

    def finger_positions(self) -> np.ndarray:
        return np.asarray([s[0] for s in self.sim.client.getJointStates(self.body, self.fingers)])

    def state(self) -> np.ndarray:
        pos, orn = self.tcp_pose()
        return np.concatenate(
            [self.joint_positions(), pos, orn, self.finger_positions(), [1.0 if self.gripper_open else 0.0]]
        ).astype(np.float32)

    # --- control ----------------------------------------------------------------------------
    def _command_arm(self, q) -> None:
        """Make ``q`` the arm's joint target: at once, or over ``joint_ramp_substeps`` substeps of ``simulate``."""
        q = np.asarray(q, dtype=np.float64)
        if self.settings.joint_ramp_substeps is None or self._commanded is None:
            self._ramp = None
            self._send_arm(q)
        else:
            self._ramp = (self._commanded, q, 0)
        self._commanded = q

    def simulate(self, substeps: int) -> None:
        """Run the physics ``substeps`` times, moving a ramped joint target one step before each."""
        for _ in range(substeps):
            if self._ramp is not None:
                start, goal, done = self._ramp
                done += 1
                n = self.settings.joint_ramp_substeps
                self._send_arm(start + (goal - start) * (done / n))
                self._ramp = None if done >= n else (start, goal, done)
            self.sim.step(1)

    def _send_arm(self, q) -> None:
        self.sim.client.setJointMotorControlArray(
            self.body,
            self.arm,
            p.POSITION_CONTROL,
            targetPositions=list(map(float, q)),
            forces=list(self.settings.arm_forces),
            positionGains=[self.settings.arm_position_gain] * len(self.arm),
        )

    def _command_gripper(self) -> None:
        s = self.settings
        target = s.finger_open if self.gripper_open else s.finger_closed
        self.sim.client.setJointMotorControlArray(
            self.body,
            self.fingers,
            p.POSITION_CONTROL,
            targetPositions=[target, -target],
            forces=[s.finger_force, s.finger_force],
            positionGains=[s.finger_position_gain, s.finger_position_gain],
        )

    def reset_arm(self) -> None:
        """Arm to neutral, gripper open; nothing else in the scene moves."""
        c = self.sim.client
        self.gripper_open = True
        self.set_joints(self.neutral_joints)
        for j, q in zip(self.fingers, (self.settings.finger_open, -self.settings.finger_open), strict=True):
            c.resetJointState(self.body, j, q)
        c.resetJointState(self.body, self._prop, 0.0)
        self._command_gripper()

    def apply_action(self, action: np.ndarray) -> int:
        """Set motor targets for a 7-D action in [-1, 1]; returns how many substeps to simulate."""
        s = self.settings
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        want_open = self.gripper_open
        if a[6] > s.gripper_threshold:
            want_open = True
        elif a[6] < -s.gripper_threshold:
            want_open = False
        step = a[:3] * s.xyz_action_scale
        # the action that closes the gripper is limited too: the fingers close during its substeps
        if not want_open and s.carry_xyz_step is not None:
            length = float(np.linalg.norm(step))
            if length > s.carry_xyz_step:
                step *= s.carry_xyz_step / length
        pos, orn = self.tcp_pose()
        target = np.clip(pos + step, s.workspace_low, s.workspace_high)
        if not want_open and s.carry_xy_low is not None:
            target = keep_in_carry_box(pos, target, s.carry_xy_low, s.carry_xy_high)
        delta = p.getQuaternionFromEuler((a[3:6] * s.rot_action_scale).tolist())
        _, target_orn = p.multiplyTransforms((0, 0, 0), delta, (0, 0, 0), orn.tolist())
        self._command_arm(self.inverse_kinematics(target, target_orn))
        substeps = self.sim.physics.substeps_per_action
        if want_open != self.gripper_open:
            self.gripper_open = want_open
            self._command_gripper()
            substeps += s.gripper_toggle_substeps
        return substeps
