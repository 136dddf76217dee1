"""``--robot.type=widowx``: the real WidowX 250 6-DOF (Interbotix wx250s) on its Dynamixel bus, no ROS."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.cameras import CameraConfig
from lerobot.cameras.opencv import OpenCVCameraConfig
from lerobot.robots.config import RobotConfig

from ...dataset_schema import ARM_JOINTS, CAMERA
from ..control import WidowXLimits
from .motors import VELOCITY_LIMIT

IMAGE_SIZES = (48, 64, 128)  # the sizes ARIEL's sim images (and so its policies) come in
PWM_MAX = 885  # PWM_Limit's maximum on the XL430-W250 (ROBOTIS e-manual, control table address 36)


def _default_cameras() -> dict[str, CameraConfig]:
    return {CAMERA: OpenCVCameraConfig(index_or_path=0, fps=30, width=640, height=480)}


@RobotConfig.register_subclass("widowx")
@dataclass
class WidowXConfig(RobotConfig):
    # Serial port of the U2D2 / DYNAMIXEL adapter: /dev/ttyDXL with Interbotix's udev rule, else /dev/ttyUSB0
    port: str
    # Disconnecting parks the arm (neutral, then park_joints_deg, by bounded steps), then switches every
    # motor's torque off; False leaves the arm where it is, holding its pose with torque on
    disable_torque_on_disconnect: bool = True
    # The parking pose (arm joints, degrees): Interbotix's sleep pose (wx250s.yaml, [0, -1.80, 1.55, 0, 0.8, 0]
    # rad), the arm folded onto its rest, where it stays put with the torque off
    park_joints_deg: list[float] = field(default_factory=lambda: [0.0, -103.13, 88.81, 0.0, 45.84, 0.0])
    # Retries of every bus read and write before a failure holds the arm (LeRobot's num_retry)
    bus_retries: int = 3
    # Cameras; frames are centre-cropped to a square and resized to image_size (policies see the sim's size)
    cameras: dict[str, CameraConfig] = field(default_factory=_default_cameras)
    # Side of the square images in observations (48, 64 or 128 px, as the sim renders them)
    image_size: int = 48
    # Workspace box, joint limits, step bounds, action scales and neutral pose (shared with widowx_sim)
    limits: WidowXLimits = field(default_factory=WidowXLimits)
    # move_to_neutral: time to arrive once the bounded steps have been sent, and how close counts as there
    settle_timeout_s: float = 5.0
    settle_tolerance_deg: float = 2.0
    # Gripper motor angle (degrees from its homing pose, as calibrate() sets it) at the fingers' closed and
    # open positions (limits.finger_closed / finger_open); the map between them is linear. None: the ends of
    # the gripper's range recorded by calibrate(), the lower end closed (it opens with positive rotation)
    gripper_closed_deg: float | None = None
    gripper_open_deg: float | None = None
    # Velocity-based profile of every motor (Profile_Velocity in 0.229 rpm, Profile_Acceleration in
    # 214.577 rev/min^2): the servos themselves cap the speed at the yaml's Velocity_Limit (180 deg/s), above
    # the software bound (limits.max_joint_step_deg per command at 24 Hz = 144 deg/s) so they never lag it,
    # but a second line of defence should a bad goal reach them; 100 reaches that speed in about 0.08 s
    profile_velocity: int = VELOCITY_LIMIT
    profile_acceleration: int = 100
    # PWM_Limit of the gripper (of 885): the XL430 has no current sensor (no current-based position mode),
    # so its grip force is capped by PWM; about a third holds a small object without overheating the servo
    gripper_pwm_limit: int = 300

    def __post_init__(self):
        super().__post_init__()
        from ...errors import ArielError

        if self.image_size not in IMAGE_SIZES:
            raise ArielError(f"--robot.image_size must be one of {list(IMAGE_SIZES)}, not {self.image_size}")
        if self.settle_timeout_s <= 0 or self.settle_tolerance_deg <= 0:
            raise ArielError("--robot.settle_timeout_s and --robot.settle_tolerance_deg must be positive")
        if (self.gripper_closed_deg is None) != (self.gripper_open_deg is None):
            raise ArielError("--robot.gripper_closed_deg and --robot.gripper_open_deg: give both or neither")
        if self.gripper_closed_deg is not None and self.gripper_closed_deg == self.gripper_open_deg:
            raise ArielError("--robot.gripper_closed_deg and --robot.gripper_open_deg must differ")
        if not 1 <= self.profile_velocity <= VELOCITY_LIMIT:
            raise ArielError(f"--robot.profile_velocity must be in 1..{VELOCITY_LIMIT} (0 would lift the speed cap)")
        if self.profile_acceleration < 1:
            raise ArielError("--robot.profile_acceleration must be at least 1 (0 is unlimited acceleration)")
        self.limits.check_real_arm()
        if len(self.park_joints_deg) != len(ARM_JOINTS) or not self.limits_hold(self.park_joints_deg):
            raise ArielError(
                f"--robot.park_joints_deg needs {len(ARM_JOINTS)} angles ({', '.join(ARM_JOINTS)}) inside the joint "
                f"limits less the margin, got {self.park_joints_deg}"
            )
        if not 0 <= self.bus_retries <= 20:
            raise ArielError(f"--robot.bus_retries must be in 0..20, got {self.bus_retries}")
        if not 1 <= self.gripper_pwm_limit <= PWM_MAX:
            raise ArielError(f"--robot.gripper_pwm_limit must be in 1..{PWM_MAX}")

    def limits_hold(self, joints_deg: list[float]) -> bool:
        m = self.limits.joint_margin_deg
        lims = [self.limits.joint_limits_deg[j] for j in ARM_JOINTS]
        return all(lo + m <= v <= hi - m for v, (lo, hi) in zip(joints_deg, lims, strict=True))
