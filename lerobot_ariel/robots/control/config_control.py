"""The limits every command to a WidowX obeys, sim or real: ``--robot.limits.*`` on both robot types.

Defaults: the simulator's workspace and action scales (``sim/robot.py::RobotSettings``), so a policy
trained in sim commands the arm with the same step sizes; joint limits are Interbotix's published wx250s
limits (``interbotix_xsarm_descriptions/urdf/wx250s.urdf.xacro``, the same as ``assets/wx250s.urdf``)
less a margin; the joint-step bound follows the servos' ``Velocity_Limit: 131`` (131 x 0.229 rpm =
180 deg/s, ``interbotix_xsarm_control/config/wx250s.yaml``): 6 deg per command at 24 Hz is 144 deg/s.

Checked against that hardware table (``validate``): a negative margin, a joint range wider than the
published one, or (``check_real_arm``, the real arm only) a step faster than the servos can follow at the
control rate is refused in one line. ``widowx_sim`` keeps its larger step (its gym env's).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ...dataset_schema import ARM_JOINTS, FPS
from ...sim.robot import RobotSettings, carry_box_is_valid

_SIM = RobotSettings()

# Interbotix wx250s joint limits in degrees (waist, forearm_roll and wrist_rotate turn +-180)
WX250S_JOINT_LIMITS_DEG = {
    "waist": (-180.0, 180.0),
    "shoulder": (-108.0, 114.0),
    "elbow": (-123.0, 92.0),
    "forearm_roll": (-180.0, 180.0),
    "wrist_angle": (-100.0, 123.0),
    "wrist_rotate": (-180.0, 180.0),
}

# The servos' top speed (wx250s.yaml's Velocity_Limit 131, in units of 0.229 rpm): 180 deg/s; a bigger step per
# command than this at the control rate is one they cannot follow, so the arm would lag its goals
SERVO_SPEED_DEG_S = round(131 * 0.229 * 360 / 60)  # 179.99
SERVO_MAX_STEP_DEG = SERVO_SPEED_DEG_S / FPS  # 7.5 deg per command at 24 Hz
MAX_STEP_DEG = 30.0  # any robot, the sim's included


def _pair(values) -> list[float] | None:
    return None if values is None else list(values)


@dataclass
class WidowXLimits:
    # Box the tool centre point is kept in, world frame (metres; the sim's frame, base at base_position)
    workspace_low: list[float] = field(default_factory=lambda: list(_SIM.workspace_low))
    workspace_high: list[float] = field(default_factory=lambda: list(_SIM.workspace_high))
    # Where the arm's base sits in that frame: the real arm reports its pose in the sim's frame, so a
    # policy trained in sim sees the numbers it was trained on
    base_position: list[float] = field(default_factory=lambda: list(_SIM.base_position))
    joint_limits_deg: dict[str, list[float]] = field(
        default_factory=lambda: {k: list(v) for k, v in WX250S_JOINT_LIMITS_DEG.items()}
    )
    joint_margin_deg: float = 3.0  # kept clear of every joint limit
    max_joint_step_deg: float = 6.0  # per command, any joint, relative to the measured position
    # Fingers' opening (metres per finger), the sim's closed and open positions
    finger_closed: float = _SIM.finger_closed
    finger_open: float = _SIM.finger_open
    # An action of magnitude 1 moves the tool centre point this far / turns it this much (rad) per step
    xyz_action_scale: float = _SIM.xyz_action_scale
    rot_action_scale: float = _SIM.rot_action_scale
    # While the gripper is closed the tool moves at most this far per command (metres; null: no limit): the
    # sim's carrying limit, which keeps a held object in the fingers (sim/robot.py RobotSettings)
    carry_xyz_step: float | None = _SIM.carry_xyz_step
    # While the gripper is closed the tool's x, y stay in this box (world frame; null for both: the workspace
    # only), or move toward it from outside: the sim's carrying box, so a dropped object stays in reach
    carry_xy_low: list[float] | None = field(default_factory=lambda: _pair(_SIM.carry_xy_low))
    carry_xy_high: list[float] | None = field(default_factory=lambda: _pair(_SIM.carry_xy_high))
    gripper_threshold: float = _SIM.gripper_threshold  # gripper.vel > t opens, < -t closes, else holds
    # The arm's neutral tool pose between trials (world frame), reached at max_joint_step_deg per command
    neutral_tcp: list[float] = field(default_factory=lambda: list(_SIM.neutral_tcp))
    ik_iterations: int = 100  # a full-scale step takes ~40 from the measured joints; ~4 ms for 100
    ik_restarts: int = 4  # from perturbed starts, only when a descent stalls (near a wrist singularity)

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        from ...errors import ArielError

        if len(self.workspace_low) != 3 or len(self.workspace_high) != 3 or len(self.base_position) != 3:
            raise ArielError("--robot.limits.workspace_low/workspace_high/base_position need 3 values each (x, y, z)")
        if any(lo >= hi for lo, hi in zip(self.workspace_low, self.workspace_high, strict=True)):
            raise ArielError(
                f"--robot.limits.workspace_low {self.workspace_low} must be below workspace_high {self.workspace_high}"
            )
        if set(self.joint_limits_deg) != set(ARM_JOINTS):
            raise ArielError(f"--robot.limits.joint_limits_deg needs exactly the joints {list(ARM_JOINTS)}")
        if not self.joint_margin_deg >= 0:
            raise ArielError(
                f"--robot.limits.joint_margin_deg must be >= 0 (it keeps the joints clear of their limits), "
                f"got {self.joint_margin_deg}"
            )
        for name, (lo, hi) in self.joint_limits_deg.items():
            hw_lo, hw_hi = WX250S_JOINT_LIMITS_DEG[name]
            if lo < hw_lo or hi > hw_hi:
                raise ArielError(
                    f"--robot.limits.joint_limits_deg: {name} {lo}..{hi} is wider than the wx250s' published "
                    f"{hw_lo}..{hw_hi} deg (Interbotix wx250s.urdf.xacro): keep it within"
                )
            if lo + self.joint_margin_deg >= hi - self.joint_margin_deg:
                raise ArielError(f"--robot.limits.joint_limits_deg: {name} range {lo}..{hi} is empty after the margin")
        if not 0 < self.max_joint_step_deg <= MAX_STEP_DEG:
            raise ArielError(f"--robot.limits.max_joint_step_deg must be in (0, {MAX_STEP_DEG:g}]")
        if not 0 <= self.finger_closed < self.finger_open <= 0.04:
            raise ArielError("--robot.limits.finger_closed/finger_open: need 0 <= closed < open <= 0.04 m")
        if self.carry_xyz_step is not None and not self.carry_xyz_step > 0:
            raise ArielError(
                f"--robot.limits.carry_xyz_step must be a positive distance in metres, "
                f"got {self.carry_xyz_step} (null for no limit)"
            )
        if not carry_box_is_valid(self.carry_xy_low, self.carry_xy_high):
            raise ArielError(
                f"--robot.limits.carry_xy_low/carry_xy_high must both be null or [x, y] with low < high, "
                f"got {self.carry_xy_low} / {self.carry_xy_high}"
            )
        if self.xyz_action_scale <= 0 or self.rot_action_scale < 0 or self.ik_iterations < 1 or self.ik_restarts < 0:
            raise ArielError(
                "--robot.limits: action scales must be positive, ik_iterations at least 1, ik_restarts >= 0"
            )

    def check_real_arm(self) -> None:
        """The real arm's servos follow at most SERVO_MAX_STEP_DEG per command at the control rate."""
        from ...errors import ArielError

        if self.max_joint_step_deg > SERVO_MAX_STEP_DEG:
            raise ArielError(
                f"--robot.limits.max_joint_step_deg={self.max_joint_step_deg:g} is more than the wx250s servos "
                f"follow at {FPS} Hz ({SERVO_SPEED_DEG_S:.0f} deg/s, at most {SERVO_MAX_STEP_DEG:.1f} deg per "
                "command): lower it"
            )
