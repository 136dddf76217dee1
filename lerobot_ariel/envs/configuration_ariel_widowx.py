"""LeRobot ``EnvConfig`` for the simulated WidowX: ``--env.type=ariel_widowx``."""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig

from ..dataset_schema import ACTION, CAMERA, ENV_STATE_DIM, ENV_TO_FEATURE, STATE_NAMES
from ..tasks import TaskRegistry, load_registry
from .widowx_env import check_image_size, check_obs_type

GYM_NAMESPACE = "gym_ariel_widowx"
GYM_ID = f"{GYM_NAMESPACE}/PickPlace-v0"


@EnvConfig.register_subclass("ariel_widowx")
@dataclass
class ArielWidowXEnvConfig(EnvConfig):
    """The PyBullet WidowX 250 pick-and-place env.

    ``task`` is a task name from the registry (``duck_in_bowl``) or its description
    (``"put the duck in the bowl"``); ``ariel-scripted-eval --list=true`` prints them all. Several tasks,
    comma-separated, or a split (``train``, ``test``, ``all``: both directions) make lerobot-eval
    evaluate each task in turn and report it as its own group, named by the task.

    ``registry`` is a YAML file of the user's own objects, containers and pairs, in the format of
    ``configs/tasks.yaml`` (README, "Your own tasks"): it extends the bundled registry, so ``task`` may name
    the user's tasks and the bundled ones alike.
    """

    task: str | None = "duck_in_bowl"
    # --env.registry=my_tasks.yaml: your own objects, containers and (object, container) pairs, in the format of
    # configs/tasks.yaml. It EXTENDS the bundled registry (every section optional; its pairs may use the bundled
    # objects and containers); a name the bundled registry already has is an error. None: the bundled one alone.
    registry: str | None = None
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
    features_map: dict[str, str] = field(default_factory=lambda: {ACTION: ACTION, **ENV_TO_FEATURE})

    def __post_init__(self):
        check_obs_type(self.obs_type)
        check_image_size(self.image_size)
        if self.episode_length < 1:
            raise ValueError(f"episode_length must be at least 1, got {self.episode_length}")
        if self.solver_iterations < 1:
            raise ValueError(f"solver_iterations must be at least 1, got {self.solver_iterations}")
        if self.registry is not None and not str(self.registry).strip():
            self.registry = None
        if self.registry is not None:
            self.registry = str(self.registry)
        self.task = ",".join(resolve_tasks(self.task, self.registry))  # fails early, listing the known tasks
        if self.obs_type.startswith("pixels"):
            self.features[f"pixels.{CAMERA}"] = PolicyFeature(
                type=FeatureType.VISUAL, shape=(self.image_size, self.image_size, 3)
            )
        if self.obs_type != "pixels":
            self.features["agent_pos"] = PolicyFeature(type=FeatureType.STATE, shape=(len(STATE_NAMES),))
        if self.obs_type in ("state", "pixels_state"):
            self.features["environment_state"] = PolicyFeature(type=FeatureType.ENV, shape=(ENV_STATE_DIM,))

    @property
    def task_names(self) -> list[str]:
        return self.task.split(",")

    def create_envs(self, n_envs: int, use_async_envs: bool = False) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        """One vector env per task, grouped by task name: {task: {0: VectorEnv}}.

        With several tasks the envs are synchronous: LeRobot builds every task's envs before evaluating
        any, and one process per env and task (16 tasks x 10 envs) runs a 2-core, 24 GB machine out of
        memory; in-process PyBullet envs cost a few MB each.
        """
        if len(self.task_names) == 1:
            return {self.type: super().create_envs(n_envs, use_async_envs)[self.type]}
        from . import widowx_env  # noqa: F401  (registers the gym id)

        out = {}
        for name in self.task_names:
            kwargs = {**self.gym_kwargs, "task": name}

            def make(kwargs=kwargs):
                return gym.make(self.gym_id, disable_env_checker=self.disable_env_checker, **kwargs)

            envs = [make for _ in range(n_envs)]
            out[name] = {0: gym.vector.SyncVectorEnv(envs, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)}
        return out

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
            "task": self.task_names[0],
            "obs_type": self.obs_type,
            "image_size": self.image_size,
            "render_size": self.render_size,
            "reset_free": self.reset_free,
            "terminate_on_success": self.terminate_on_success,
            "solver_iterations": self.solver_iterations,
            "seed": self.seed,
            "registry": self.registry,  # a path: gym.make's kwargs also travel to async env processes
            "max_episode_steps": self.episode_length,
        }


SPLITS = ("train", "test", "all")


def resolve_tasks(spec: str | None, registry: TaskRegistry | str | None = None) -> list[str]:
    """Task names for a task, a comma-separated list, or a split (both directions of each pair).

    ``registry``: a registry, or the path of a user's registry file extending the bundled one (None: bundled)."""
    if not isinstance(registry, TaskRegistry):
        registry = load_registry(registry)
    if spec in SPLITS:
        return registry.names(split=None if spec == "all" else spec)
    names = []
    for key in (spec or "").split(","):
        name = registry.get(key.strip()).name
        if name not in names:
            names.append(name)
    return names
