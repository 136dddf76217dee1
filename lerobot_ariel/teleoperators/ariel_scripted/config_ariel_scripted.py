"""``--teleop.type=ariel_scripted``: the scripted pick-and-place policy as a teleoperator for ``widowx_sim``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from lerobot.teleoperators.config import TeleoperatorConfig

from ...errors import ArielError
from ...scripted import ScriptedSettings

DEFAULT_NOISE = ScriptedSettings.noise  # 0.1, as ariel-collect's --noise default


class ArielScriptedConfigError(ArielError):
    """A ``--teleop.*`` value the scripted teleoperator cannot use."""


@TeleoperatorConfig.register_subclass("ariel_scripted")
@dataclass
class ArielScriptedConfig(TeleoperatorConfig):
    # Which connected widowx_sim to drive, by its --robot.id; None: the only one connected in this process
    robot_id: str | None = None
    # Standard deviation of the Gaussian noise added to every action dimension (then clipped to +-0.9), as
    # ariel-collect's scripted data; 0 gives the noiseless controller
    noise: float = DEFAULT_NOISE
    # Seed of the noise (and of a backward task's drop point)
    seed: int = 0
    # Turn the gripper to close across the object's narrow side (ariel-collect's default); False: the
    # paper's scripted policy, which never turns it
    align_yaw: bool = True
    # The sim's stand-in for a person's end-of-episode label: at disconnect, append whether the task was done
    # in the scene the episode ended on, ``EPISODE LABEL``, to this file (the human teleoperators' format, which
    # ``ariel-dataset label-rewards --labels`` reads). lerobot-record tells a teleoperator nothing of episode
    # boundaries, so record one episode per call (--dataset.num_episodes=1, then --resume=true to add the next)
    # with --robot.reset_after_success_s=0 (a success stays in view until the end). Episodes are numbered on
    # from the labels already in the file.
    labels_path: Path | None = None

    def __post_init__(self):
        if self.noise < 0:
            raise ArielScriptedConfigError(f"--teleop.noise must be >= 0, got {self.noise}")
