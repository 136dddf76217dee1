"""``--robot.type=widowx_sim``: the PyBullet WidowX 250 scene as a LeRobot robot (headless)."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.robots.config import RobotConfig

from ...envs.widowx_env import IMAGE_SIZES
from ...errors import ArielError
from ..control import WidowXLimits

SIM_MAX_JOINT_STEP_DEG = 30.0


class WidowXSimConfigError(ArielError):
    """A ``--robot.*`` value the simulated robot cannot use."""


@RobotConfig.register_subclass("widowx_sim")
@dataclass
class WidowXSimConfig(RobotConfig):
    # The registry task (name or description) the scene is built for: it holds that task's object,
    # container and distractors; a forward task starts with the object outside the container, a backward
    # one inside. ``WidowXSim.set_task`` switches to the paired reverse task without a new scene.
    task: str = "duck_in_bowl"
    # --robot.registry=my_tasks.yaml: your own objects, containers and pairs (the format of configs/tasks.yaml),
    # extending the bundled registry, so that ``task`` may be one of yours. None: the bundled registry alone.
    registry: str | None = None
    # Side of the square "top" camera image (pixels): 48, 64 or 128
    image_size: int = 48
    # Seed of the first layout; later layouts continue the same random stream
    seed: int = 0
    # What every command obeys: workspace box, joint limits and step, action scales (shared with ``widowx``).
    # The joint step is 30 deg here, not the real arm's 6: the gym env (and so the prior data) lets a joint
    # turn that far in one 7 cm step, and with it one widowx_sim step lands within 0.1 mm of the env's.
    limits: WidowXLimits = field(default_factory=lambda: WidowXLimits(max_joint_step_deg=SIM_MAX_JOINT_STEP_DEG))
    # In sim nobody resets the scene by hand between lerobot-record episodes: once the current task has been
    # successful for this long (simulated seconds), the scene gets a new layout and the arm goes to neutral.
    # 0 turns it off (a loop that resets the scene itself, e.g. the online fine-tuning loop).
    reset_after_success_s: float = 1.0
    # Likewise a new layout at once when the object has left the arm's reach (fell off the table): nobody
    # can bring it back in sim. False leaves it to the caller (``needs_external_reset()``).
    reset_when_unreachable: bool = True

    def __post_init__(self):
        super().__post_init__()
        if self.image_size not in IMAGE_SIZES:
            raise WidowXSimConfigError(f"--robot.image_size must be one of {IMAGE_SIZES}, got {self.image_size}")
        if self.reset_after_success_s < 0:
            raise WidowXSimConfigError(
                f"--robot.reset_after_success_s must be >= 0 (0 turns it off), got {self.reset_after_success_s}"
            )
        from ...tasks import load_registry

        if self.registry is not None:
            self.registry = str(self.registry) if str(self.registry).strip() else None
        self.task = load_registry(self.registry).get(self.task).name  # an unknown task fails here, in one line
