"""``ariel-park``: park an arm, then switch its torque off.

    ariel-park --robot.type=widowx --robot.port=/dev/ttyDXL --robot.id=my_arm

For an arm a fault left holding its pose with torque on (``ariel-finetune`` and ``lerobot-record`` say so in
one line): once the cause is fixed (cable, power), this connects without switching the torque off (the arm
keeps holding), moves it to neutral and then to its parking pose by bounded steps, and only then releases
it. A Ctrl-C while it moves is the emergency stop: torque off where the arm is.
"""

import logging
import sys
from dataclasses import dataclass

from lerobot.configs import parser
from lerobot.robots.config import RobotConfig


@dataclass
class ParkConfig:
    robot: RobotConfig  # --robot.type=widowx|widowx_sim and that robot's flags (port, id, limits, park pose)


@parser.wrap()
def park(cfg: ParkConfig) -> None:
    from lerobot.robots.utils import make_robot_from_config

    from ..errors import ArielError, one_line

    if cfg.robot.type not in ("widowx", "widowx_sim"):
        sys.exit(f"ariel-park: error: --robot.type must be widowx or widowx_sim, not {cfg.robot.type!r}")
    robot = make_robot_from_config(cfg.robot)
    try:
        robot.connect()
    except (ArielError, ConnectionError, OSError) as e:
        sys.exit(f"ariel-park: error: {one_line(e)}")
    try:
        released = robot.park_and_release()
    finally:
        if robot.is_connected:
            robot.config.disable_torque_on_disconnect = False  # parked and released above, or held: as it is
            robot.disconnect()
    if not released:
        sys.exit(f"ariel-park: error: {robot} could not be parked: {robot.fault}")
    print(f"ariel-park: {robot} parked" + (", torque off" if robot.name == "widowx" else ""))


def main():
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    import lerobot_ariel  # noqa: F401 - registers the robot types with draccus

    park()


if __name__ == "__main__":
    main()
