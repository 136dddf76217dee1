"""Thin wrapper around one headless PyBullet physics client.

Every simulated scene owns its own client (``p.DIRECT``), so several envs can live in one
process, and holds the physics settings of the paper's simulator in one place.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass

import numpy as np
import pybullet as p
import pybullet_data
from pybullet_utils.bullet_client import BulletClient

from . import quiet_native_output


@dataclass(frozen=True)
class PhysicsSettings:
    """The paper's simulator settings (roboverse lineage)."""

    timestep: float = 1.0 / 240.0
    solver_iterations: int = 150
    gravity: float = -10.0
    substeps_per_action: int = 10


class _Client(BulletClient):
    def __del__(self, _suppress=contextlib.suppress):
        # pybullet_utils' destructor fails noisily at interpreter exit (when module globals such as
        # contextlib may already be gone, hence the bound default); the connection dies anyway.
        with _suppress(Exception):
            super().__del__()


class Bullet:
    """A PyBullet client with the few operations the scene needs."""

    def __init__(self, physics: PhysicsSettings = PhysicsSettings()):
        self.physics = physics
        with quiet_native_output():
            self.client = _Client(connection_mode=p.DIRECT)
        self.client.setAdditionalSearchPath(pybullet_data.getDataPath())
        self.client.setTimeStep(physics.timestep)
        self.client.setPhysicsEngineParameter(
            numSolverIterations=physics.solver_iterations, deterministicOverlappingPairs=1
        )
        self.client.setGravity(0, 0, physics.gravity)

    @staticmethod
    def data_path(relative: str) -> str:
        """A path inside ``pybullet_data``; an absolute path (a user's own mesh) as it is."""
        return os.path.join(pybullet_data.getDataPath(), relative)

    def step(self, n: int) -> None:
        step = self.client.stepSimulation
        for _ in range(n):
            step()

    def pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        pos, orn = self.client.getBasePositionAndOrientation(body)
        return np.asarray(pos), np.asarray(orn)

    def set_pose(self, body: int, pos, orn=(0.0, 0.0, 0.0, 1.0)) -> None:
        self.client.resetBasePositionAndOrientation(body, list(pos), list(orn))
        self.client.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0])

    def render(self, width: int, height: int, view: list[float], projection: list[float]) -> np.ndarray:
        _, _, rgba, _, _ = self.client.getCameraImage(
            width,
            height,
            viewMatrix=view,
            projectionMatrix=projection,
            renderer=p.ER_TINY_RENDERER,
            flags=p.ER_NO_SEGMENTATION_MASK,
            shadow=0,
        )
        if not isinstance(rgba, np.ndarray):
            # PyBullet built without numpy returns a tuple; bytes() converts it 3x faster than asarray
            rgba = np.frombuffer(bytes(rgba), dtype=np.uint8)
        return np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3])

    def close(self) -> None:
        with contextlib.suppress(p.error):
            self.client.disconnect()
