"""The gymnasium env: API conformance, reset-free mechanics, determinism, bad input."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lerobot_ariel  # noqa: F401
from lerobot_ariel.envs import GYM_ID
from lerobot_ariel.tasks import TaskError


@pytest.mark.parametrize("obs_type", ["pixels", "pixels_agent_pos", "state", "pixels_state"])
def test_gymnasium_env_checker(obs_type):
    env = gym.make(GYM_ID, task="put the duck in the bowl", obs_type=obs_type)
    try:
        check_env(env.unwrapped)
    finally:
        env.close()


def test_registered_with_time_limit_and_render():
    env = gym.make(GYM_ID, task="cube_in_box", max_episode_steps=5)
    obs, info = env.reset(seed=0)
    assert obs["pixels"]["top"].shape == (48, 48, 3) and obs["pixels"]["top"].dtype == np.uint8
    assert obs["agent_pos"].shape == (16,)
    assert env.unwrapped.task_description == "put the cube in the box"
    assert env.metadata["render_fps"] == 24
    for _i in range(5):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
    assert truncated and not terminated and "is_success" in info
    frame = env.render()
    assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.close()


@pytest.mark.parametrize("size", [48, 64, 128])
def test_image_sizes(make_env, size):
    env = make_env(task="duck_in_bowl", image_size=size, obs_type="pixels")
    obs, _ = env.reset(seed=0)
    assert obs["pixels"]["top"].shape == (size, size, 3)


def test_arm_only_reset_leaves_objects_where_they_were(make_env):
    env = make_env(task="duck_in_bowl", obs_type="state")
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(15):
        env.step(rng.uniform(-1, 1, 7).astype(np.float32))
    before = env.scene.environment_state()
    env.reset_arm()
    after = env.scene.environment_state()
    np.testing.assert_array_equal(before, after)
    pos, _ = env.scene.robot.tcp_pose()
    np.testing.assert_allclose(pos, env.scene.settings.robot.neutral_tcp, atol=2e-3)
    assert env.scene.robot.gripper_open


def test_reset_free_reset_only_resets_the_arm(make_env):
    env = make_env(task="duck_in_bowl", obs_type="state", reset_free=True)
    env.reset(seed=2)
    assert env.external_resets == 1
    cpos, _ = env.scene.sim.pose(env.scene.container.uid)
    moved = [cpos[0] + 0.01, cpos[1] + 0.1, env.scene.settings.table_z + 0.03]
    env.scene.sim.set_pose(env.scene.target.uid, moved)
    env.reset()
    assert env.external_resets == 1
    np.testing.assert_allclose(env.scene.sim.pose(env.scene.target.uid)[0], moved, atol=1e-6)
    env.reset(options={"external_reset": True})
    assert env.external_resets == 2


def test_switching_task_direction_keeps_the_scene(make_env):
    env = make_env(task="duck_in_bowl", obs_type="state")
    env.reset(seed=0)
    before = env.scene.environment_state()
    assert env.switch_direction() == "duck_out_of_bowl"
    assert env.task_description == "take the duck out of the bowl"
    np.testing.assert_array_equal(before, env.scene.environment_state())
    env.set_task("put the duck in the bowl")
    assert env.direction == "forward"
    with pytest.raises(TaskError, match="create a new env"):
        env.set_task("cube_in_box")


def test_needs_external_reset_detects_unreachable_objects(make_env):
    env = make_env(task="duck_in_bowl", obs_type="state", reset_free=True)
    env.reset(seed=0)
    assert env.needs_external_reset() is None
    env.scene.sim.set_pose(env.scene.target.uid, [0.6, 0.25, -0.6])
    assert "fell off the table" in env.needs_external_reset()
    env.scene.sim.set_pose(env.scene.target.uid, [0.95, 0.25, env.scene.settings.table_z + 0.02])
    assert "out of the arm's reach" in env.needs_external_reset()
    env.reset()  # reset-free, but the scene needs a person: a full reset happens
    assert env.external_resets == 2 and env.needs_external_reset() is None


def _rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    trace = [obs]
    for a in actions:
        trace.append(env.step(a)[0])
    return trace


def test_same_seed_and_actions_give_the_same_observations(make_env):
    actions = np.random.default_rng(5).uniform(-1, 1, (25, 7)).astype(np.float32)
    env_a = make_env(task="duck_in_bowl", obs_type="pixels_state")
    env_b = make_env(task="duck_in_bowl", obs_type="pixels_state")
    for seed in range(3):  # a history of contacts with the target must not leak into the next reset
        _rollout(env_a, seed, np.random.default_rng(seed).uniform(-1, 1, (20, 7)).astype(np.float32))
    a1 = _rollout(env_a, 11, actions)
    a2 = _rollout(env_a, 11, actions)  # same env again after other steps
    b = _rollout(env_b, 11, actions)
    for x, y, z in zip(a1, a2, b, strict=True):
        for key in ("agent_pos", "environment_state"):
            np.testing.assert_array_equal(x[key], y[key])
            np.testing.assert_array_equal(x[key], z[key])
        np.testing.assert_array_equal(x["pixels"]["top"], z["pixels"]["top"])
    other = _rollout(env_b, 12, actions)
    assert not np.array_equal(other[0]["environment_state"], a1[0]["environment_state"])


def test_unknown_task_lists_known_tasks(make_env):
    with pytest.raises(TaskError, match=r"unknown task 'put the duck in the sink'; known tasks: duck_in_bowl"):
        make_env(task="put the duck in the sink")


def test_unsupported_image_size(make_env):
    with pytest.raises(ValueError, match=r"unsupported image size 96; use one of \(48, 64, 128\)"):
        make_env(image_size=96)


def test_unknown_obs_type(make_env):
    with pytest.raises(ValueError, match="unknown obs_type 'rgb'"):
        make_env(obs_type="rgb")


def test_bad_actions(make_env):
    env = make_env(obs_type="state")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(7,\)"):
        env.step(np.zeros(6))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0, 0]))


def test_actions_are_clipped_and_the_workspace_holds(make_env):
    env = make_env(task="duck_in_bowl", obs_type="state")
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.array([5, 5, -5, 0, 0, 0, 1], dtype=np.float32))
    pos, _ = env.scene.robot.tcp_pose()
    rs = env.scene.settings.robot
    assert np.all(pos >= np.subtract(rs.workspace_low, 0.01)) and np.all(pos <= np.add(rs.workspace_high, 0.01))


def test_constructor_seed_seeds_the_first_reset(make_env):
    a = make_env(task="duck_in_bowl", obs_type="state", seed=7)
    b = make_env(task="duck_in_bowl", obs_type="state")
    obs_a, _ = a.reset()
    obs_b, _ = b.reset(seed=7)
    np.testing.assert_array_equal(obs_a["environment_state"], obs_b["environment_state"])
    obs_a2, _ = a.reset()  # later resets continue the seeded stream, as gymnasium's do
    assert not np.array_equal(obs_a2["environment_state"], obs_a["environment_state"])


def test_a_closed_gripper_keeps_the_tool_in_the_carrying_box(make_env):
    """With the gripper closed (or closing) the tool's x, y stay in RobotSettings.carry_xy_low/high, the spawn
    area, so an object let go lands in reach; open, the tool goes on to the workspace's edge. From outside the
    box (an object grasped there) a closed gripper moves in freely but never farther out."""
    from dataclasses import replace

    from lerobot_ariel.errors import ArielError
    from lerobot_ariel.sim.robot import RobotSettings

    from lerobot_ariel.sim.scene import SceneSettings

    assert RobotSettings().carry_xy_low is None and RobotSettings().carry_xy_high is None, "off by default"
    spawn = SceneSettings()
    boxed = replace(RobotSettings(), carry_xy_low=spawn.spawn_low, carry_xy_high=spawn.spawn_high)
    env = make_env(task="duck_in_bowl", obs_type="state", scene_settings=replace(spawn, robot=boxed))
    env.reset(seed=0)
    robot = env.scene.robot
    s = robot.settings
    targets = []
    solve = robot.inverse_kinematics
    robot.inverse_kinematics = lambda pos, orn: (targets.append(np.asarray(pos)), solve(pos, orn))[1]

    def step(action) -> tuple[np.ndarray, np.ndarray]:
        before, _ = robot.tcp_pose()
        env.step(np.asarray(action, dtype=np.float32))
        return before, targets[-1]

    scale = s.xyz_action_scale
    before, target = step([1, 0, 0.5, 0, 0, 0, -1])  # closing, well inside: the whole step
    np.testing.assert_allclose(target - before, [scale, 0, 0.5 * scale], atol=1e-9)
    for _ in range(4):  # closed, on out in +x: stopped at the box's edge, y and z as commanded
        before, target = step([1, 0.2, -0.5, 0, 0, 0, 0])
    # (the tool may settle a hair past the edge it was sent to: then it is held where it is)
    assert target[0] == pytest.approx(max(s.carry_xy_high[0], before[0])) == pytest.approx(s.carry_xy_high[0], abs=1e-3)
    np.testing.assert_allclose(target[1:] - before[1:], [0.2 * scale, -0.5 * scale], atol=1e-9)
    for _ in range(3):  # open: on to the workspace's edge
        before, target = step([1, 0, 0, 0, 0, 0, 1])
    assert target[0] == pytest.approx(s.workspace_high[0])
    assert robot.tcp_pose()[0][0] > s.carry_xy_high[0] + 0.03
    before, target = step([1, 0, 0, 0, 0, 0, -1])  # closing outside the box: no farther out...
    assert target[0] <= before[0] + 1e-9
    before, target = step([-0.5, 0, 0, 0, 0, 0, 0])  # ...but in, freely
    assert target[0] == pytest.approx(before[0] - 0.5 * scale)
    with pytest.raises(ArielError, match="carry_xy_low/carry_xy_high must both be None"):
        replace(boxed, carry_xy_high=None)
    free = make_env(task="duck_in_bowl", obs_type="state",
                    scene_settings=replace(env.scene.settings, robot=replace(s, carry_xy_low=None, carry_xy_high=None)))  # fmt: skip
    free.reset(seed=0)
    for _ in range(5):
        free.step(np.array([1, 0, 0, 0, 0, 0, -1], dtype=np.float32))
    assert free.scene.robot.tcp_pose()[0][0] > s.carry_xy_high[0] + 0.02, "no box: the workspace only"


def test_carrying_step_is_limited_only_while_the_gripper_is_closed(make_env):
    from dataclasses import replace

    from lerobot_ariel.sim.robot import RobotSettings
    from lerobot_ariel.sim.scene import SceneSettings

    limit = 0.04
    env = make_env(task="duck_in_bowl", obs_type="state",
                   scene_settings=SceneSettings(robot=replace(RobotSettings(), carry_xyz_step=limit)))  # fmt: skip
    env.reset(seed=0)
    robot = env.scene.robot
    targets = []
    solve = robot.inverse_kinematics
    robot.inverse_kinematics = lambda pos, orn: (targets.append(np.asarray(pos)), solve(pos, orn))[1]

    def commanded_step(action) -> float:
        before, _ = robot.tcp_pose()
        env.step(np.asarray(action, dtype=np.float32))
        return float(np.linalg.norm(targets[-1] - before))

    scale = RobotSettings().xyz_action_scale
    # open: the full diagonal step, 7 cm per axis (from the neutral pose it stays inside the workspace)
    assert commanded_step([0.5, 0.5, 0.5, 0, 0, 0, 1]) == pytest.approx(np.sqrt(3) * 0.5 * scale, rel=1e-6)
    # the action that closes the gripper, and every one while it stays closed, is cut to the limit's length...
    assert commanded_step([-0.5, -0.5, -0.5, 0, 0, 0, -1]) == pytest.approx(limit, rel=1e-6)
    assert commanded_step([0.5, -0.5, 0.5, 0, 0, 0, 0]) == pytest.approx(limit, rel=1e-6)
    # ...in the commanded direction, and a step already shorter than the limit is left as it is
    before, _ = robot.tcp_pose()
    env.step(np.array([0.3, 0, 0, 0, 0, 0, 0], dtype=np.float32))
    np.testing.assert_allclose(targets[-1] - before, [0.3 * scale, 0, 0], atol=1e-9)
    # open again: full speed
    assert commanded_step([0.5, 0.5, -0.5, 0, 0, 0, 1]) == pytest.approx(np.sqrt(3) * 0.5 * scale, rel=1e-6)


def _tool_speeds(robot, action) -> np.ndarray:
    """The tool's speed over each physics substep of one action (m/s)."""
    speeds = []
    for _ in range(robot.apply_action(np.asarray(action, dtype=np.float64))):
        before, _ = robot.tcp_pose()
        robot.simulate(1)
        speeds.append(np.linalg.norm(robot.tcp_pose()[0] - before) / robot.sim.physics.timestep)
    return np.asarray(speeds)


def _cube_on_plate_env(make_env, joint_ramp_substeps: int | None):
    from dataclasses import replace

    from lerobot_ariel.sim.robot import RobotSettings
    from lerobot_ariel.sim.scene import SceneSettings

    robot = replace(RobotSettings(), joint_ramp_substeps=joint_ramp_substeps)
    return make_env(task="cube_on_plate", obs_type="state", scene_settings=SceneSettings(robot=robot))


def test_a_ramped_arm_target_moves_the_tool_at_an_even_speed(make_env):
    """RobotSettings.joint_ramp_substeps: the joint target moves linearly to the IK goal over that many substeps,
    so a full-scale step runs at a near-even speed (without it, the position control rushes to about 2.5x the
    step's mean speed and brakes). The goal is the one an un-ramped step gets, and a teleport is not ramped."""
    from lerobot_ariel.errors import ArielError
    from lerobot_ariel.sim.robot import RobotSettings

    assert RobotSettings().joint_ramp_substeps == 8, "the default since issue 24's ninth session"
    peaks = {}
    for ramp in (None, 8):
        env = _cube_on_plate_env(make_env, ramp)
        env.reset(seed=0)
        robot = env.scene.robot
        goals = []
        send = robot._send_arm
        robot._send_arm = lambda q: (goals.append(np.asarray(q, dtype=np.float64)), send(q))[1]
        speeds = np.concatenate([_tool_speeds(robot, a) for a in ([-1, 0, 0, 0, 0, 0, 1], [0, -1, 0, 0, 0, 0, 1])])
        peaks[ramp] = speeds.max() / speeds.mean()
        if ramp:
            # one target per substep until the goal, which is then held: 8 of each action's 10 substeps
            assert len(goals) == 2 * ramp
            goal = robot.inverse_kinematics(*robot.tcp_pose())  # not the same goal, only its shape
            assert goals[-1].shape == goal.shape
            np.testing.assert_allclose(goals[ramp - 1] - goals[ramp - 2], goals[ramp - 2] - goals[ramp - 3], atol=1e-9)
            goals.clear()
            robot.set_joints(robot.neutral_joints)  # a teleport: its target at once
            assert len(goals) == 1 and np.allclose(goals[0], robot.neutral_joints)
            robot.simulate(3)
            assert len(goals) == 1, "a teleported arm holds its pose without a ramp"
    assert peaks[None] > 2.0 and peaks[8] < 1.6, peaks
    with pytest.raises(ArielError, match="joint_ramp_substeps"):
        RobotSettings(joint_ramp_substeps=0)


def _off_centre_grasp_thrown(env, offset: float, seed: int) -> bool | None:
    """Grasp the target ``offset`` m across the fingers from its centre, lift, make 3 full-scale horizontal steps
    with the gripper closed: True if the object then lies more than 5 cm from the tool (None: no lift)."""
    from lerobot_ariel.scripted import grasp_off_centre

    env.reset(seed=seed)
    if not grasp_off_centre(env, offset):
        return None
    scene = env.scene
    angle = np.random.default_rng(seed).uniform(0, 2 * np.pi)
    for i in range(6):
        env.step(np.array([np.cos(angle) * (i < 3), np.sin(angle) * (i < 3), 0, 0, 0, 0, -1], dtype=np.float32))
    obj, _ = scene.sim.pose(scene.target.uid)
    return bool(np.linalg.norm(obj - scene.robot.tcp_pose()[0]) > 0.05)


def test_with_the_ramp_an_object_held_off_centre_stays_in_the_fingers(make_env):
    """The learned policy's unscheduled resets start as grasps 1-2 cm off the object's centre, across the
    fingers: without the ramp a full-scale step squeezes such an object out and flings it at about twice the
    tool's mean speed; with the ramp it stays in the hand (RESULTS, "Issue 24, ninth session")."""
    thrown = {}
    for ramp in (None, 8):
        env = _cube_on_plate_env(make_env, ramp)
        runs = [_off_centre_grasp_thrown(env, sign * 0.015, seed) for seed in range(6) for sign in (-1, 1)]
        lifted = [r for r in runs if r is not None]
        assert len(lifted) >= 10, f"the off-centre grasp lifted only {len(lifted)} of 12"
        thrown[ramp] = sum(lifted)
    assert thrown[None] >= 3 and thrown[8] <= 1, thrown
