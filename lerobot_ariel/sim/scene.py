"""The pick-and-place scene: table, WidowX, one container, a target object and distractors.

The scene is built once per env (meshes loaded once). An external reset re-creates the objects
from their cached shapes and resets the arm's joints: a fresh rigid body carries no simulator
history, so the same seed gives bit-identical layouts, and it costs a millisecond, not a reload.
(PyBullet's saveState/restoreState keeps contact caches and split-impulse velocities across the
restore, which made layouts drift by ~1e-7 m with the previous trajectory.)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from ..dataset_schema import FORWARD
from ..tasks import ContainerSpec, Task, TaskError, TaskRegistry
from .bullet import Bullet, PhysicsSettings
from .objects import FLOOR_THICKNESS, Body, load_container, load_object, respawn
from .robot import RobotSettings, WidowX250


@dataclass(frozen=True)
class SceneSettings:
    table_z: float = -0.37
    # Where objects are spawned, and where a backward (reset) task must leave the target.
    spawn_low: tuple[float, float] = (0.43, 0.12)
    spawn_high: tuple[float, float] = (0.77, 0.38)
    # Where the container's centre is sampled.
    container_low: tuple[float, float] = (0.54, 0.21)
    container_high: tuple[float, float] = (0.66, 0.29)
    clearance: float = 0.01
    # A target whose centre is below table_z + low_height rests on the table.
    low_height: float = 0.04
    settle_substeps: int = 12
    # Camera as in the paper's code: look-at point, distance, yaw, pitch, field of view.
    camera_target: tuple[float, float, float] = (0.6, 0.25, -0.37)
    camera_distance: float = 0.46
    camera_yaw: float = 180.0
    camera_pitch: float = -56.0
    camera_fov: float = 60.0
    robot: RobotSettings = field(default_factory=RobotSettings)
    physics: PhysicsSettings = field(default_factory=PhysicsSettings)


class PickPlaceScene:
    def __init__(self, registry: TaskRegistry, task: Task, settings: SceneSettings = SceneSettings()):
        self.settings = settings
        self.registry = registry
        self.sim = Bullet(settings.physics)
        c = self.sim.client
        s = settings
        table_half = [0.5, 0.5, 0.025]
        table_col = c.createCollisionShape(p.GEOM_BOX, halfExtents=table_half)
        # Only the table's top is ever seen: one quad renders at half the cost of a box's twelve triangles.
        hx, hy, hz = table_half
        table_vis = c.createVisualShape(
            p.GEOM_MESH,
            vertices=[[-hx, -hy, hz], [hx, -hy, hz], [hx, hy, hz], [-hx, hy, hz]],
            indices=[0, 1, 2, 0, 2, 3],
            rgbaColor=[0.72, 0.62, 0.50, 1],
        )
        self.table = c.createMultiBody(
            0, table_col, table_vis, basePosition=[0.6, 0.25, s.table_z - table_half[2]], useMaximalCoordinates=True
        )
        c.changeDynamics(self.table, -1, lateralFriction=0.8)
        self.robot = WidowX250(self.sim, s.robot)
        self.container_spec: ContainerSpec = registry.containers[task.container]
        self.container = load_container(self.sim, self.container_spec)
        self.objects: dict[str, Body] = {}
        for name in (task.object, *task.distractors):
            self.objects[name] = load_object(self.sim, registry.objects[name])
        self.task = task
        self._view = c.computeViewMatrixFromYawPitchRoll(
            s.camera_target, s.camera_distance, s.camera_yaw, s.camera_pitch, 0.0, 2
        )
        self._projection = c.computeProjectionMatrixFOV(s.camera_fov, 1.0, 0.1, 2.0)

    # --- task -------------------------------------------------------------------------------
    def set_task(self, task: Task) -> None:
        """Switch the task the rewards refer to; the scene itself is not touched."""
        if task.container != self.container_spec.name or task.object not in self.objects:
            raise TaskError(
                f"task {task.name!r} needs object {task.object!r} and container {task.container!r}, but this scene "
                f"holds {sorted(self.objects)} and {self.container_spec.name!r}; create a new env for it"
            )
        self.task = task

    @property
    def target(self) -> Body:
        return self.objects[self.task.object]

    # --- layout -----------------------------------------------------------------------------
    def external_reset(self, rng: np.random.Generator, target_inside: bool) -> None:
        """New object layout; the target starts inside the container when ``target_inside``."""
        s = self.settings
        cxy = rng.uniform(s.container_low, s.container_high)
        self.sim.set_pose(self.container.uid, [cxy[0], cxy[1], s.table_z])
        placed: list[tuple[np.ndarray, float]] = []
        for name, body in self.objects.items():
            yaw = rng.uniform(-np.pi, np.pi)
            orn = p.getQuaternionFromEuler((0, 0, yaw))
            if name == self.task.object and target_inside:
                xy = cxy + rng.uniform(-0.01, 0.01, size=2)
                z = s.table_z + FLOOR_THICKNESS + body.half_extents[2] + 0.002
            else:
                xy = self.sample_free_point(rng, body.radius, placed)
                z = s.table_z + body.half_extents[2] + 0.002
            placed.append((xy, body.radius))
            respawn(self.sim, body, [xy[0], xy[1], z], orn)
        self.robot.reset_arm()
        self.sim.step(s.settle_substeps)
        # settled objects sleep, costing nothing until the arm touches them
        for body in self.objects.values():
            self.sim.client.changeDynamics(body.uid, -1, activationState=p.ACTIVATION_STATE_SLEEP)
        for body in self.objects.values():
            self.sim.client.changeDynamics(body.uid, -1, activationState=p.ACTIVATION_STATE_SLEEP)

    def sample_free_point(
        self, rng: np.random.Generator, radius: float, taken: list[tuple[np.ndarray, float]] = (), tries: int = 500
    ) -> np.ndarray:
        """A point in the spawn area outside the container and clear of ``taken`` circles."""
        s = self.settings
        cpos, _ = self.sim.pose(self.container.uid)
        low, high = np.add(s.spawn_low, radius), np.subtract(s.spawn_high, radius)
        for _ in range(tries if np.all(low < high) else 0):  # an object wider than the spawn area: no try
            xy = rng.uniform(low, high)
            if self._near_container(xy, cpos[:2], radius + s.clearance):
                continue
            if all(np.linalg.norm(xy - q) > r + radius + s.clearance for q, r in taken):
                return xy
        sizes = ", ".join(f"{n} {2 * b.radius:.3f} m" for n, b in self.objects.items())
        raise TaskError(
            f"could not place the objects of task {self.task.name!r} without overlap beside its container "
            f"{self.container_spec.name!r} (objects' widths: {sizes}): the spawn area is too small for them; use "
            "smaller objects or containers in the task registry, or enlarge SceneSettings.spawn_low/spawn_high"
        )

    def _near_container(self, xy: np.ndarray, cxy: np.ndarray, margin: float) -> bool:
        spec = self.container_spec
        d = xy - cxy
        if spec.shape == "round":
            return float(np.hypot(*d)) < spec.radius + margin
        hx, hy = spec.half_extents
        return abs(d[0]) < hx + margin and abs(d[1]) < hy + margin

    # --- success tests ----------------------------------------------------------------------
    def in_container(self, pos: np.ndarray) -> bool:
        """Forward success: centre low enough and inside the container's rim."""
        cpos, _ = self.sim.pose(self.container.uid)
        return pos[2] < self.settings.table_z + self.container_spec.success_height and self._near_container(
            pos[:2], cpos[:2], 0.0
        )

    def out_of_container(self, pos: np.ndarray) -> bool:
        """Backward success: outside the container, resting low, inside the spawn area."""
        s = self.settings
        cpos, _ = self.sim.pose(self.container.uid)
        inside_spawn = bool(np.all(pos[:2] >= s.spawn_low) and np.all(pos[:2] <= s.spawn_high))
        return inside_spawn and pos[2] < s.table_z + s.low_height and not self._near_container(pos[:2], cpos[:2], 0.0)

    def success(self, direction: str | None = None) -> bool:
        pos, _ = self.sim.pose(self.target.uid)
        direction = direction or self.task.direction
        return self.in_container(pos) if direction == FORWARD else self.out_of_container(pos)

    def needs_external_reset(self) -> str | None:
        """Why the scene cannot continue without a person (or ``reset()``), or None."""
        s, rs = self.settings, self.settings.robot
        name = self.task.object
        pos, _ = self.sim.pose(self.target.uid)
        if pos[2] < s.table_z - 0.02:
            return f"the {name} fell off the table"
        if np.any(pos[:2] < np.subtract(rs.workspace_low[:2], 0.02)) or np.any(
            pos[:2] > np.add(rs.workspace_high[:2], 0.02)
        ):
            return f"the {name} is out of the arm's reach"
        return None

    # --- observations -----------------------------------------------------------------------
    def environment_state(self) -> np.ndarray:
        """Poses (xyz + quaternion xyzw) of the target, the container, then the distractors."""
        bodies = [self.target, self.container] + [b for n, b in self.objects.items() if n != self.task.object]
        return np.concatenate([np.concatenate(self.sim.pose(b.uid)) for b in bodies]).astype(np.float32)

    def render(self, size: int) -> np.ndarray:
        return self.sim.render(size, size, self._view, self._projection)

    def close(self) -> None:
        self.sim.close()
