"""The scripted pick-and-place policy of the paper's data collection, for both task directions.

A proportional controller (gain 7) with five phases: move above the target, descend and close the
gripper, lift, move over the drop point, open. Forward tasks drop into the container; backward
tasks drop at a random free point of the spawn area. Collection adds N(0, 0.1) noise to every
action dimension and clips to [-0.9, 0.9]; failed trajectories are kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from .dataset_schema import FORWARD
from .envs.widowx_env import WidowXPickPlaceEnv
from .sim.robot import DOWN_ORIENTATION

APPROACH, DESCEND, LIFT, MOVE, RELEASE = "approach", "descend", "lift", "move", "release"


@dataclass
class ScriptedSettings:
    gain: float = 7.0
    noise: float = 0.1
    clip: float = 0.9
    xy_tolerance: float = 0.02  # above the object before descending
    grasp_tolerance: float = 0.02  # horizontal distance to the grasp point before closing
    grasp_height_tolerance: float = 0.008  # vertical distance: close only once the fingers surround the object
    # Descend toward a point this far below the grasp point (the workspace floor stops the arm): the last
    # centimetre before closing is then covered at speed, not in ever smaller proportional steps, so a
    # policy learned from noisy data does not stall just above the closing height.
    descend_overshoot: float = 0.02
    drop_tolerance: float = 0.02
    hover_height: float = 0.07  # above the table while approaching
    carry_height: float = 0.13  # above the table while carrying
    lifted_height: float = 0.05  # object centre above the table counts as lifted
    # Sub-optimal data on purpose: the fraction of trajectories that carry the object to the wrong place
    # (a forward trajectory to a free spot outside the container, a backward one back into the container).
    # Behaviour cloning copies those mistakes; offline RL should learn to avoid them.
    wrong_place_prob: float = 0.0
    align_yaw: bool = True  # turn the gripper so it closes across the object's narrow side
    yaw_tolerance: float = 0.15  # radians of yaw error allowed before descending


class ScriptedPickPlacePolicy:
    """Acts from the simulator's privileged state; call ``reset()`` at the start of each trajectory."""

    def __init__(self, env: WidowXPickPlaceEnv, settings: ScriptedSettings | None = None, seed: int | None = None):
        self.env = env
        self.settings = settings or ScriptedSettings()
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self) -> None:
        scene = self.env.scene
        self.phase = APPROACH
        self.release_steps = 0
        wrong = self.settings.wrong_place_prob > 0 and self.rng.random() < self.settings.wrong_place_prob
        self.wrong_place = bool(wrong)
        if (self.env.direction == FORWARD) != wrong:
            cpos, _ = scene.sim.pose(scene.container.uid)
            self.drop_xy = cpos[:2].copy()
        else:
            taken = [
                (scene.sim.pose(b.uid)[0][:2], b.radius) for n, b in scene.objects.items() if n != scene.task.object
            ]
            self.drop_xy = scene.sample_free_point(self.rng, scene.target.radius, taken)

    def _grasp_yaw(self, obj_orn: np.ndarray, gripper_yaw: float) -> float:
        """Gripper yaw that closes the fingers across the object's narrow side, nearest the current one."""
        half = self.env.scene.target.half_extents
        yaw = p.getEulerFromQuaternion(obj_orn.tolist())[2]
        narrow = yaw if half[0] <= half[1] else yaw + np.pi / 2
        candidates = [narrow]
        if max(half[0], half[1]) < 1.25 * min(half[0], half[1]):  # nearly square: either side will do
            candidates.append(narrow + np.pi / 2)
        # the gripper is symmetric: yaw and yaw + pi are the same grasp
        wrapped = [float((c - gripper_yaw + np.pi / 2) % np.pi - np.pi / 2 + gripper_yaw) for c in candidates]
        best = min(wrapped, key=lambda c: abs(c - gripper_yaw))
        return float((best + np.pi / 2) % np.pi - np.pi / 2) if abs(best) > np.pi / 2 else best

    def clean_action(self) -> np.ndarray:
        """The noiseless action for the current state (advances the phase machine)."""
        s, scene = self.settings, self.env.scene
        table = scene.settings.table_z
        tcp, tcp_orn = scene.robot.tcp_pose()
        obj, obj_orn = scene.sim.pose(scene.target.uid)
        low = scene.settings.robot.workspace_low[2]
        grasp = np.array([obj[0], obj[1], max(obj[2], low)])
        gripper = 1.0
        gripper_yaw = self._gripper_yaw(tcp_orn)
        yaw = self._grasp_yaw(obj_orn, gripper_yaw) if s.align_yaw else 0.0
        if self.phase == APPROACH:
            goal = np.array([obj[0], obj[1], table + s.hover_height])
            aligned = abs(yaw - gripper_yaw) < s.yaw_tolerance
            if np.linalg.norm(tcp[:2] - obj[:2]) < s.xy_tolerance and aligned:
                self.phase = DESCEND
        if self.phase == DESCEND:
            goal = np.array([grasp[0], grasp[1], max(grasp[2] - s.descend_overshoot, low)])
            if np.linalg.norm(tcp[:2] - obj[:2]) > 2 * s.xy_tolerance:
                self.phase = APPROACH
            elif (
                np.linalg.norm(tcp[:2] - grasp[:2]) < s.grasp_tolerance
                and abs(tcp[2] - grasp[2]) < s.grasp_height_tolerance
            ):
                # close while still moving to the grasp point; lifting starts with the next action
                self.phase = LIFT
                gripper = -1.0
        elif self.phase == LIFT:
            gripper = -1.0
            goal = np.array([tcp[0], tcp[1], table + s.carry_height])
            yaw = None
            if obj[2] > table + s.lifted_height:
                self.phase = MOVE
            elif tcp[2] > table + s.carry_height - 0.02:
                self.phase = APPROACH  # the grasp missed: try again
                gripper = 1.0
        if self.phase == MOVE:
            gripper = -1.0
            goal = np.array([self.drop_xy[0], self.drop_xy[1], table + s.carry_height])
            yaw = None
            if obj[2] < table + s.lifted_height - 0.02:
                self.phase = APPROACH  # dropped on the way
                gripper = 1.0
            elif np.linalg.norm(tcp[:2] - self.drop_xy) < s.drop_tolerance:
                self.phase = RELEASE
        if self.phase == RELEASE:
            gripper = 1.0
            goal = np.array([tcp[0], tcp[1], table + s.carry_height])
            yaw = None
        action = np.zeros(7)
        action[:3] = np.clip(s.gain * (goal - tcp), -1.0, 1.0)
        action[3:6] = self._orientation_action(tcp_orn, yaw)
        action[6] = gripper
        return action

    @staticmethod
    def _gripper_yaw(tcp_orn: np.ndarray) -> float:
        """Rotation about the world z axis of the gripper relative to the gripper-down orientation."""
        _, inv_down = p.invertTransform((0, 0, 0), DOWN_ORIENTATION)
        _, rel = p.multiplyTransforms((0, 0, 0), tcp_orn.tolist(), (0, 0, 0), inv_down)
        return float(p.getEulerFromQuaternion(rel)[2])

    def _orientation_action(self, tcp_orn: np.ndarray, yaw: float | None) -> np.ndarray:
        """Rotate toward the gripper-down orientation at ``yaw`` (None: keep the current yaw)."""
        rs = self.env.scene.settings.robot
        if yaw is None:
            yaw = self._gripper_yaw(tcp_orn)
        _, desired = p.multiplyTransforms((0, 0, 0), p.getQuaternionFromEuler((0, 0, yaw)), (0, 0, 0), DOWN_ORIENTATION)
        _, inv = p.invertTransform((0, 0, 0), tcp_orn.tolist())
        _, err = p.multiplyTransforms((0, 0, 0), desired, (0, 0, 0), inv)
        axis, angle = p.getAxisAngleFromQuaternion(err)
        if angle > np.pi:
            angle -= 2 * np.pi
        return np.clip(np.asarray(axis) * angle / rs.rot_action_scale, -1.0, 1.0)

    def __call__(self, observation=None) -> np.ndarray:
        a = self.clean_action()
        s = self.settings
        if s.noise > 0:
            a = a + self.rng.normal(0.0, s.noise, size=7)
            a = np.clip(a, -s.clip, s.clip)
        return a.astype(np.float32)


def grasp_off_centre(env: WidowXPickPlaceEnv, offset: float, settings: ScriptedSettings | None = None) -> bool:
    """Close the gripper ``offset`` m across the fingers from the target's centre, then lift two steps.

    A probe, not a collection policy: the learned policy's grasps that ended in an unscheduled reset closed
    1-2 cm off the object's centre (benchmarks/RESULTS.md, "Issue 24, ninth session"), which the scripted
    policy never does. The gripper stays at its neutral yaw, whose fingers close along world x, so the offset
    is along y. True if the object's centre is then more than 4 cm above the table.
    """
    s = settings or ScriptedSettings()
    scene = env.scene
    table = scene.settings.table_z

    def go(goal: np.ndarray, gripper: float, steps: int) -> None:
        for _ in range(steps):
            tcp, _ = scene.robot.tcp_pose()
            move = np.clip(s.gain * (goal - tcp), -1.0, 1.0)
            env.step(np.array([*move, 0.0, 0.0, 0.0, gripper], dtype=np.float32))

    obj, _ = scene.sim.pose(scene.target.uid)
    x, y = obj[0], obj[1] + offset
    go(np.array([x, y, table + s.hover_height]), 1.0, 8)
    go(np.array([x, y, max(obj[2] - s.descend_overshoot, scene.settings.robot.workspace_low[2])]), 1.0, 5)
    go(np.array([x, y, obj[2]]), -1.0, 1)
    tcp, _ = scene.robot.tcp_pose()
    go(np.array([tcp[0], tcp[1], table + s.carry_height]), -1.0, 2)
    return bool(scene.sim.pose(scene.target.uid)[0][2] - table > 0.04)
