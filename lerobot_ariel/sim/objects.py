"""Graspable objects (``pybullet_data`` meshes or boxes) and containers built from primitives."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import pybullet as p
from scipy.spatial import ConvexHull

from ..tasks import ContainerSpec, ObjectSpec
from .bullet import Bullet

FLOOR_THICKNESS = 0.006
WALL_THICKNESS = 0.006
ROUND_WALL_SEGMENTS = 12


@dataclass
class Body:
    """A body in the scene with the geometry the layout and the success tests need."""

    name: str
    uid: int
    half_extents: np.ndarray  # of the axis-aligned box around the body in its own frame
    collision_shape: int = -1
    visual_shape: int = -1
    mass: float = 0.0

    @property
    def radius(self) -> float:
        return float(np.hypot(self.half_extents[0], self.half_extents[1]))


MAX_RENDER_TRIANGLES = 1000


@cache
def _triangle_count(path: str) -> int:
    with open(path) as f:
        return sum(line.count(" ") - 2 for line in f if line.startswith("f "))


def _outward(hull: ConvexHull) -> np.ndarray:
    """Hull triangles wound counter-clockwise seen from outside (scipy's order is arbitrary)."""
    tri = hull.simplices.copy()
    pts = hull.points
    normals = np.cross(pts[tri[:, 1]] - pts[tri[:, 0]], pts[tri[:, 2]] - pts[tri[:, 0]])
    flip = np.einsum("ij,ij->i", normals, hull.equations[:, :3]) < 0
    tri[flip] = tri[flip][:, ::-1]
    return tri


@cache
def _mesh_vertices(path: str) -> np.ndarray:
    """Vertices of an OBJ file, read once per file."""
    verts = []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                verts.append([float(x) for x in line.split()[1:4]])
    if not verts:
        raise ValueError(f"mesh {path} has no vertices")
    return np.asarray(verts)


def load_object(sim: Bullet, spec: ObjectSpec) -> Body:
    """Create a dynamic object whose base frame is the centre of its bounding box."""
    c = sim.client
    if spec.box is not None:
        half = np.asarray(spec.box) / 2.0
        col = c.createCollisionShape(p.GEOM_BOX, halfExtents=half.tolist())
        vis = c.createVisualShape(p.GEOM_BOX, halfExtents=half.tolist(), rgbaColor=list(spec.rgba))
    else:
        path = Bullet.data_path(spec.mesh)
        verts = _mesh_vertices(path) * spec.scale
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        centre = (lo + hi) / 2.0
        half = (hi - lo) / 2.0
        offset = (-centre).tolist()
        scale = [spec.scale] * 3
        # One convex hull of all vertices: cheaper to simulate than a multi-part (VHACD) compound.
        col = c.createCollisionShape(p.GEOM_MESH, vertices=(verts - centre).tolist())
        if _triangle_count(path) > MAX_RENDER_TRIANGLES:
            # Rendering cost grows with triangles and the scene renders every step: draw a heavy mesh as
            # its convex hull (a few hundred triangles), which at 48-128 px looks the same.
            hull = ConvexHull(verts - centre)
            vis = c.createVisualShape(
                p.GEOM_MESH,
                vertices=hull.points.tolist(),
                indices=_outward(hull).ravel().tolist(),
                rgbaColor=list(spec.rgba),
            )
        else:
            vis = c.createVisualShape(
                p.GEOM_MESH, fileName=path, meshScale=scale, rgbaColor=list(spec.rgba), visualFramePosition=offset
            )
    body = Body(spec.name, -1, np.asarray(half), col, vis, spec.mass)
    respawn(sim, body, (0.0, 0.0, 0.0))
    return body


def respawn(sim: Bullet, body: Body, pos, orn=(0.0, 0.0, 0.0, 1.0)) -> None:
    """(Re)create a dynamic object from its cached shapes at ``pos``.

    A fresh rigid body carries no history (contact caches, split-impulse velocities), which keeps
    layouts bit-identical for the same seed; creating one from cached shapes takes microseconds.
    """
    c = sim.client
    if body.uid >= 0:
        c.removeBody(body.uid)
    body.uid = c.createMultiBody(
        baseMass=body.mass,
        baseCollisionShapeIndex=body.collision_shape,
        baseVisualShapeIndex=body.visual_shape,
        basePosition=list(pos),
        baseOrientation=list(orn),
        useMaximalCoordinates=True,
    )
    c.changeDynamics(body.uid, -1, lateralFriction=1.0, spinningFriction=0.002, rollingFriction=0.0005)
    # Resting objects fall asleep and drop out of the solver until something touches them: most of
    # the simulation cost of a scene is objects lying on the table.
    c.changeDynamics(body.uid, -1, activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING)


def _container_shapes(spec: ContainerSpec) -> list[tuple[np.ndarray, np.ndarray, tuple]]:
    """(half extents, position, orientation) of the boxes that make up a container, in its frame."""
    shapes = []
    t, h = WALL_THICKNESS, spec.wall_height
    if spec.shape == "rect":
        hx, hy = spec.half_extents
        shapes.append((np.array([hx, hy, FLOOR_THICKNESS / 2]), np.array([0, 0, FLOOR_THICKNESS / 2]), (0, 0, 0, 1)))
        if h > 0:
            for sx in (-1, 1):
                shapes.append((np.array([t / 2, hy + t, h / 2]), np.array([sx * (hx + t / 2), 0, h / 2]), (0, 0, 0, 1)))
            for sy in (-1, 1):
                shapes.append((np.array([hx, t / 2, h / 2]), np.array([0, sy * (hy + t / 2), h / 2]), (0, 0, 0, 1)))
    else:
        r = spec.radius
        # Three boxes at 0/60/120 degrees approximate the floor disc (corners stay within the wall
        # ring); boxes render faster than tessellated cylinders in the TinyRenderer.
        for k in range(3):
            yaw = k * np.pi / 3
            shapes.append(
                (
                    np.array([0.9 * r, 0.5 * r, FLOOR_THICKNESS / 2]),
                    np.array([0, 0, FLOOR_THICKNESS / 2]),
                    tuple(p.getQuaternionFromEuler((0, 0, yaw))),
                )
            )
        if h > 0:
            width = (r + t) * np.tan(np.pi / ROUND_WALL_SEGMENTS) + 0.001
            for k in range(ROUND_WALL_SEGMENTS):
                yaw = 2 * np.pi * k / ROUND_WALL_SEGMENTS
                pos = np.array([(r + t / 2) * np.cos(yaw), (r + t / 2) * np.sin(yaw), h / 2])
                shapes.append((np.array([t / 2, width, h / 2]), pos, tuple(p.getQuaternionFromEuler((0, 0, yaw)))))
    return shapes


def load_container(sim: Bullet, spec: ContainerSpec) -> Body:
    """A static container (floor plus walls) whose base frame sits on the table at its centre."""
    c = sim.client
    shapes = _container_shapes(spec)
    half = [s[0].tolist() for s in shapes]
    pos = [s[1].tolist() for s in shapes]
    orn = [list(s[2]) for s in shapes]
    n = len(shapes)
    col = c.createCollisionShapeArray(
        shapeTypes=[p.GEOM_BOX] * n, halfExtents=half, collisionFramePositions=pos, collisionFrameOrientations=orn
    )
    vis = c.createVisualShapeArray(
        shapeTypes=[p.GEOM_BOX] * n,
        halfExtents=half,
        visualFramePositions=pos,
        visualFrameOrientations=orn,
        rgbaColors=[list(spec.rgba)] * n,
    )
    uid = c.createMultiBody(
        baseMass=0.0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis, useMaximalCoordinates=True
    )
    c.changeDynamics(uid, -1, lateralFriction=0.8)
    if spec.shape == "rect":
        outer = np.array([spec.half_extents[0] + WALL_THICKNESS, spec.half_extents[1] + WALL_THICKNESS, 0.0])
    else:
        outer = np.array([spec.radius + WALL_THICKNESS, spec.radius + WALL_THICKNESS, 0.0])
    outer[2] = max(spec.wall_height, FLOOR_THICKNESS) / 2
    return Body(spec.name, uid, outer)
