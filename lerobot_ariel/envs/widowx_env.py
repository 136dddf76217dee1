"""Gymnasium env: the WidowX 250 pick-and-place scene with ARIEL's tasks and reset-free mechanics."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..dataset_schema import ACTION_NAMES, BACKWARD, CAMERA, STATE_NAMES
from ..sim.scene import PickPlaceScene, SceneSettings
from ..tasks import Task, TaskError, TaskRegistry, load_registry

OBS_TYPES = ("pixels", "pixels_agent_pos", "state", "pixels_state")
IMAGE_SIZES = (48, 64, 128)


def check_image_size(size: int) -> None:
    if size not in IMAGE_SIZES:
        raise ValueError(f"unsupported image size {size}; use one of {IMAGE_SIZES} (the paper's CNN sizes)")


def check_obs_type(obs_type: str) -> None:
    if obs_type not in OBS_TYPES:
        raise ValueError(f"unknown obs_type {obs_type!r}; use one of {OBS_TYPES}")


class WidowXPickPlaceEnv(gym.Env):
    """Pick-and-place with a WidowX 250 in PyBullet, one (object, container, direction) task at a time.

    Observations (a dict, by ``obs_type``): ``pixels`` ({"top": HxWx3 uint8}), ``agent_pos`` (16-D robot
    state, see ``STATE_NAMES``), ``environment_state`` (poses of target, container, distractors).
    Action: 7-D in [-1, 1]: end-effector xyz and roll/pitch/yaw deltas, gripper (>0.5 open, <-0.5 close).
    Reward: sparse 0/1 success of the current task direction, every step.

    ``reset()`` is the external reset: a new layout (for a backward task the target starts in the
    container). ``reset_arm()`` is the arm-only reset used between reset-free trials. With
    ``reset_free=True``, ``reset()`` after the first one only resets the arm, unless the scene needs an
    external reset or ``options={"external_reset": True}``.

    ``registry``: the task registry, or the path of a user's registry file (the bundled registry extended by
    it, ``tasks.load_registry``); None: the bundled one.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 24}

    def __init__(
        self,
        task: str = "duck_in_bowl",
        obs_type: str = "pixels_agent_pos",
        image_size: int = 48,
        render_mode: str | None = "rgb_array",
        render_size: int = 256,
        reset_free: bool = False,
        terminate_on_success: bool = False,
        solver_iterations: int | None = None,
        seed: int | None = None,
        registry: TaskRegistry | str | None = None,
        scene_settings: SceneSettings | None = None,
    ):
        check_obs_type(obs_type)
        check_image_size(image_size)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"unsupported render_mode {render_mode!r}; use 'rgb_array'")
        # a registry, or the path of a user's registry file that extends the bundled one (None: the bundled one)
        self.registry = registry if isinstance(registry, TaskRegistry) else load_registry(registry)
        self._task: Task = self.registry.get(task)
        self.obs_type = obs_type
        self.image_size = image_size
        self.render_mode = render_mode
        self.render_size = render_size
        self.reset_free = reset_free
        self.terminate_on_success = terminate_on_success
        scene_settings = scene_settings or SceneSettings()
        if solver_iterations is not None:
            if solver_iterations < 1:
                raise ValueError(f"solver_iterations must be at least 1, got {solver_iterations}")
            scene_settings = replace(
                scene_settings, physics=replace(scene_settings.physics, solver_iterations=solver_iterations)
            )
        self.scene = PickPlaceScene(self.registry, self._task, scene_settings)
        self.metadata = {
            **self.metadata,
            "render_fps": round(1.0 / (self.scene.sim.physics.timestep * self.scene.sim.physics.substeps_per_action)),
        }
        self._has_layout = False
        self._default_seed = seed  # used by the first reset() that passes no seed
        self.external_resets = 0

        obs: dict[str, spaces.Space] = {}
        if obs_type.startswith("pixels"):
            obs["pixels"] = spaces.Dict({CAMERA: spaces.Box(0, 255, (image_size, image_size, 3), dtype=np.uint8)})
        if obs_type in ("pixels_agent_pos", "state", "pixels_state"):
            obs["agent_pos"] = spaces.Box(-np.inf, np.inf, (len(STATE_NAMES),), dtype=np.float32)
        if obs_type in ("state", "pixels_state"):
            n = self.scene.environment_state().shape[0]
            obs["environment_state"] = spaces.Box(-np.inf, np.inf, (n,), dtype=np.float32)
        self.observation_space = spaces.Dict(obs)
        self.action_space = spaces.Box(-1.0, 1.0, (7,), dtype=np.float32)

    # --- task -------------------------------------------------------------------------------
    @property
    def task(self) -> str:
        return self._task.name

    @property
    def task_description(self) -> str:
        return self._task.description

    @property
    def direction(self) -> str:
        return self._task.direction

    def set_task(self, task: str) -> None:
        """Switch the current task (e.g. to its reverse) without touching the scene."""
        t = self.registry.get(task)
        self.scene.set_task(t)
        self._task = t

    def switch_direction(self) -> str:
        """Switch to the paired reverse task; returns its name."""
        self.set_task(self._task.reverse)
        return self._task.name

    # --- gym API ----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is None and self._default_seed is not None:
            seed, self._default_seed = self._default_seed, None
        super().reset(seed=seed)
        options = options or {}
        if "task" in options:
            self.set_task(options["task"])
        reason = self.scene.needs_external_reset() if self._has_layout else "first reset"
        external = not self.reset_free or seed is not None or bool(options.get("external_reset")) or reason
        if external:
            self.external_reset()
        else:
            self.reset_arm()
        return self._observation(), self._info()

    def external_reset(self) -> None:
        """A new layout, as a person would set the scene up (counted in ``external_resets``)."""
        self.scene.external_reset(self.np_random, target_inside=self._task.direction == BACKWARD)
        self._has_layout = True
        self.external_resets += 1

    def reset_arm(self) -> None:
        """Arm to neutral, gripper open; objects stay where they are."""
        self.scene.robot.reset_arm()

    def needs_external_reset(self) -> str | None:
        return self.scene.needs_external_reset()

    def step(self, action):
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (7,):
            raise ValueError(f"action must have shape (7,), got {action.shape}")
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action contains NaN or inf: {action}")
        substeps = self.scene.robot.apply_action(action)
        self.scene.robot.simulate(substeps)
        success = self.scene.success()
        reward = float(success)
        terminated = bool(success and self.terminate_on_success)
        return self._observation(), reward, terminated, False, self._info(success)

    def _observation(self) -> dict[str, Any]:
        obs: dict[str, Any] = {}
        if "pixels" in self.observation_space.spaces:
            obs["pixels"] = {CAMERA: self.scene.render(self.image_size)}
        if "agent_pos" in self.observation_space.spaces:
            obs["agent_pos"] = self.scene.robot.state()
        if "environment_state" in self.observation_space.spaces:
            obs["environment_state"] = self.scene.environment_state()
        return obs

    def _info(self, success: bool | None = None) -> dict[str, Any]:
        if success is None:
            success = self.scene.success()
        return {
            "is_success": bool(success),
            "task": self._task.name,
            "direction": self._task.direction,
        }

    def render(self):
        return self.scene.render(self.render_size)

    def close(self):
        self.scene.close()


__all__ = ["ACTION_NAMES", "CAMERA", "IMAGE_SIZES", "OBS_TYPES", "TaskError", "WidowXPickPlaceEnv"]
