"""The URDF's kinematics against the WidowX 250 6-DOF's published kinematic parameters.

The reference is computed independently of the URDF and of PyBullet: the product-of-exponentials
model of the arm (screw axes and home pose of ``ee_gripper_link``, as Interbotix publishes them for
the wx250s), evaluated here with numpy.
"""

import numpy as np
import pybullet as p
import pytest

from lerobot_ariel.sim.bullet import Bullet
from lerobot_ariel.sim.robot import ARM_JOINTS, RobotSettings, WidowX250

# Space-frame screw axes (w, v) of waist, shoulder, elbow, forearm_roll, wrist_angle, wrist_rotate.
SLIST = np.array(
    [
        [0, 0, 1, 0, 0, 0],
        [0, 1, 0, -0.11065, 0, 0],
        [0, 1, 0, -0.36065, 0, 0.04975],
        [1, 0, 0, 0, 0.36065, 0],
        [0, 1, 0, -0.36065, 0, 0.29975],
        [1, 0, 0, 0, 0.36065, 0],
    ]
)
HOME = np.array([[1, 0, 0, 0.458325], [0, 1, 0, 0], [0, 0, 1, 0.36065], [0, 0, 0, 1]])
# Published joint limits in degrees (waist, forearm_roll and wrist_rotate: +-180).
LIMITS_DEG = [(-180, 180), (-108, 114), (-123, 92), (-180, 180), (-100, 123), (-180, 180)]


def _skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def _exp6(screw, theta):
    w, v = screw[:3], screw[3:]
    W = _skew(w)
    R = np.eye(3) + np.sin(theta) * W + (1 - np.cos(theta)) * W @ W
    G = np.eye(3) * theta + (1 - np.cos(theta)) * W + (theta - np.sin(theta)) * W @ W
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = G @ v
    return T


def poe_fk(q):
    T = np.eye(4)
    for screw, theta in zip(SLIST, q, strict=True):
        T = T @ _exp6(screw, theta)
    return T @ HOME


@pytest.fixture(scope="module")
def robot():
    sim = Bullet()
    yield WidowX250(sim, RobotSettings(base_position=(0.0, 0.0, 0.0)))
    sim.close()


JOINT_VECTORS = [
    np.zeros(6),
    np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]),
    np.array([0.0, 0.4, -0.3, 0.0, 0.6, 0.0]),
    np.array([-1.2, -0.5, 0.7, 1.0, -0.8, 2.0]),
    np.array([2.5, 1.2, -1.5, -2.0, 1.5, -1.0]),
    np.array([1.57, -0.6, 0.9, 0.3, 1.2, -0.4]),
]


@pytest.mark.parametrize("q", JOINT_VECTORS, ids=range(len(JOINT_VECTORS)))
def test_forward_kinematics_matches_published_model(robot, q):
    robot.set_joints(q)
    pos, orn = robot.tcp_pose()
    expected = poe_fk(q)
    np.testing.assert_allclose(pos, expected[:3, 3], atol=1e-6)
    R = np.asarray(p.getMatrixFromQuaternion(orn.tolist())).reshape(3, 3)
    np.testing.assert_allclose(R, expected[:3, :3], atol=1e-6)


def test_home_pose_is_the_published_home(robot):
    robot.set_joints(np.zeros(6))
    pos, _ = robot.tcp_pose()
    np.testing.assert_allclose(pos, [0.458325, 0.0, 0.36065], atol=1e-9)


def test_joint_limits_are_the_published_ones(robot):
    c = robot.sim.client
    for j, name, (lo, hi) in zip(robot.arm, ARM_JOINTS, LIMITS_DEG, strict=True):
        info = c.getJointInfo(robot.body, j)
        assert info[1].decode() == name
        assert np.degrees(info[8]) == pytest.approx(lo, abs=1e-6)
        assert np.degrees(info[9]) == pytest.approx(hi, abs=1e-6)


def test_inverse_kinematics_reaches_poses_across_the_workspace(robot):
    from lerobot_ariel.sim.robot import DOWN_ORIENTATION

    for target in [(0.15, 0.12, 0.02), (0.0, 0.38, 0.02), (-0.15, 0.25, 0.1), (0.1, 0.2, 0.25)]:
        for _ in range(3):
            robot.set_joints(robot.inverse_kinematics(target, DOWN_ORIENTATION))
        pos, orn = robot.tcp_pose()
        assert np.linalg.norm(pos - target) < 1e-3, target
        assert abs(abs(np.dot(orn, DOWN_ORIENTATION)) - 1) < 1e-4
