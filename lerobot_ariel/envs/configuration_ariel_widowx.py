"""LeRobot ``EnvConfig`` for the simulated WidowX: ``--env.type=ariel_widowx``."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE

from ..sim.robot import STATE_NAMES
from ..tasks import NUM_DISTRACTORS, default_registry
from .widowx_env import CAMERA, check_image_size, check_obs_type

GYM_NAMESPACE = "gym_ariel_widowx"
GYM_ID = f"{GYM_NAMESPACE}/PickPlace-v0"
ENV_STATE_DIM = 7 * (2 + NUM_DISTRACTORS)  # target, container, distractors: xyz + quaternion each


@EnvConfig.register_subclass("ariel_widowx")
@dataclass
class ArielWidowXEnvConfig(EnvConfig):
    """The PyBullet WidowX 250 pick-and-place env.

    ``task`` is a task name from the registry (``duck_in_bowl``) or its description
    (``"put the duck in the bowl"``); ``ariel-scripted-eval --list`` prints them all.
    """

    task: str | None = "duck_in_bowl"
    fps: int = 24
    episode_length: int = 40
    obs_type: str = "pixels_agent_pos"
    image_size: int = 48
    render_size: int = 256
    reset_free: bool = False
    terminate_on_success: bool = False
    # PyBullet solver iterations per substep; 150 as in the paper's code. Fewer run faster (50: ~1.5x).
    solver_iterations: int = 150
    # Seed of the env's first reset when the caller passes none (lerobot-eval passes its own --seed).
    seed: int | None = None
    features: dict[str, PolicyFeature] = field(
        default_factory=lambda: {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(7,))}
    )
    features_map: dict[str, str] = field(
        default_factory=lambda: {
            ACTION: ACTION,
            "agent_pos": OBS_STATE,
            "environment_state": OBS_ENV_STATE,
            f"pixels.{CAMERA}": f"{OBS_IMAGES}.{CAMERA}",
        }
    )

    def __post_init__(self):
        check_obs_type(self.obs_type)
        check_image_size(self.image_size)
        if self.episode_length < 1:
            raise ValueError(f"episode_length must be at least 1, got {self.episode_length}")
        if self.solver_iterations < 1:
            raise ValueError(f"solver_iterations must be at least 1, got {self.solver_iterations}")
        self.task = default_registry().get(self.task).name  # fails early, listing the known tasks
        if self.obs_type.startswith("pixels"):
            self.features[f"pixels.{CAMERA}"] = PolicyFeature(
                type=FeatureType.VISUAL, shape=(self.image_size, self.image_size, 3)
            )
        if self.obs_type != "pixels":
            self.features["agent_pos"] = PolicyFeature(type=FeatureType.STATE, shape=(len(STATE_NAMES),))
        if self.obs_type in ("state", "pixels_state"):
            self.features["environment_state"] = PolicyFeature(type=FeatureType.ENV, shape=(ENV_STATE_DIM,))

    @property
    def package_name(self) -> str:
        return "lerobot_ariel.envs"

    @property
    def gym_id(self) -> str:
        # Task strings contain spaces, which gym ids cannot: the task travels in gym_kwargs.
        return GYM_ID

    @property
    def gym_kwargs(self) -> dict:
        return {
            "task": self.task,
            "obs_type": self.obs_type,
            "image_size": self.image_size,
            "render_size": self.render_size,
            "reset_free": self.reset_free,
            "terminate_on_success": self.terminate_on_success,
            "solver_iterations": self.solver_iterations,
            "seed": self.seed,
            "max_episode_steps": self.episode_length,
        }
