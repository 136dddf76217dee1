"""``widowx_sim`` (the PyBullet scene as a LeRobot Robot) and ``ariel_scripted`` (the scripted policy as a
teleoperator): the Robot interface, what it does with bad actions, that it moves like the gym env's own step,
and LeRobot's lerobot-record and lerobot-rollout running on it headless through the installed console scripts."""

import logging
import re
import time

import numpy as np
import pytest
from _cli import run_cli, without_torchcodec_noise

from lerobot_ariel.dataset_schema import CAMERA, ROBOT_ACTION_NAMES, ROBOT_STATE_NAMES, STATE_NAMES
from lerobot_ariel.envs.widowx_env import WidowXPickPlaceEnv
from lerobot_ariel.robots.control import WidowXLimits
from lerobot_ariel.robots.widowx_sim import (
    HOLD_ACTION,
    WidowXSim,
    WidowXSimConfig,
    WidowXSimConfigError,
    WidowXSimNotFoundError,
)
from lerobot_ariel.scripted import ScriptedPickPlacePolicy, ScriptedSettings
from lerobot_ariel.tasks import TaskError
from lerobot_ariel.teleoperators.ariel_scripted import ArielScripted, ArielScriptedConfig

# Limits under which the joint step bound and the IK's iteration budget never bind for one full-scale action
# of the gym env (a 7 cm step can need ~30 degrees of one joint; placo needs ~40 iterations for it)
ENV_LIKE = {"max_joint_step_deg": 30.0, "ik_iterations": 100}


def action_dict(a) -> dict:
    return {k: float(v) for k, v in zip(ROBOT_ACTION_NAMES, a, strict=True)}


@pytest.fixture
def sims():
    """Connected sims (closed afterwards, so the process-wide lookup starts empty in every test)."""
    made = []

    def _make(**kwargs) -> WidowXSim:
        robot = WidowXSim(WidowXSimConfig(**kwargs))
        robot.connect()
        made.append(robot)
        return robot

    yield _make
    for robot in made:
        if robot.is_connected:
            robot.disconnect()


# ---- 1. the Robot interface --------------------------------------------------------------------------
def test_interface_connect_observe_act_disconnect(sims):
    from lerobot.robots.utils import make_robot_from_config
    from lerobot.teleoperators.utils import make_teleoperator_from_config

    robot = make_robot_from_config(WidowXSimConfig(image_size=64))
    assert type(robot) is WidowXSim and robot.name == "widowx_sim"
    assert type(make_teleoperator_from_config(ArielScriptedConfig())) is ArielScripted
    assert list(robot.observation_features) == [*ROBOT_STATE_NAMES, CAMERA]
    assert all(robot.observation_features[k] is float for k in ROBOT_STATE_NAMES)
    assert robot.observation_features[CAMERA] == (64, 64, 3)
    assert robot.action_features == {k: float for k in ROBOT_ACTION_NAMES}
    assert robot.cameras == {} and robot.is_calibrated and not robot.is_connected

    robot.connect()
    try:
        robot.calibrate()
        robot.configure()
        obs = robot.get_observation()
        assert set(obs) == set(robot.observation_features)
        assert all(type(obs[k]) is float for k in ROBOT_STATE_NAMES)
        assert obs[CAMERA].shape == (64, 64, 3) and obs[CAMERA].dtype == np.uint8 and obs[CAMERA].std() > 5
        # value i is the env's agent_pos value i (STATE_NAMES order)
        state = robot.env.scene.robot.state()
        assert [obs[k] for k in ROBOT_STATE_NAMES] == pytest.approx(state.tolist())
        assert obs["ee_z.pos"] == pytest.approx(state[STATE_NAMES.index("ee.z")])
        before = obs["ee_z.pos"]
        sent = robot.send_action(action_dict([0, 0, -1, 0, 0, 0, 0]))
        # what the arm did: a full step down (the sim's 30-degree step bound does not cut it), nothing else
        assert [sent[k] for k in ROBOT_ACTION_NAMES] == pytest.approx([0, 0, -1, 0, 0, 0, 0], abs=1e-3)
        assert robot.get_observation()["ee_z.pos"] < before - 0.01
        assert WidowXSim.connected() is robot
    finally:
        robot.disconnect()
    assert not robot.is_connected
    with pytest.raises(WidowXSimNotFoundError, match="no widowx_sim is connected"):
        WidowXSim.connected()
    with pytest.raises(ConnectionError):
        robot.get_observation()


def test_config_errors_are_one_line_ariel_errors():
    with pytest.raises(WidowXSimConfigError, match="image_size must be one of"):
        WidowXSimConfig(image_size=50)
    with pytest.raises(TaskError, match="unknown task"):
        WidowXSimConfig(task="no_such_task")
    assert WidowXSimConfig(task="put the duck in the bowl").task == "duck_in_bowl"


def test_connected_lookup_by_id(sims):
    a, b = sims(id="a"), sims(id="b", seed=1)
    assert WidowXSim.connected("b") is b and WidowXSim.connected("a") is a
    with pytest.raises(WidowXSimNotFoundError, match="2 widowx_sim robots are connected"):
        WidowXSim.connected()
    with pytest.raises(WidowXSimNotFoundError, match="no widowx_sim with id 'c'"):
        WidowXSim.connected("c")


def _joint_bounds_deg(limits: WidowXLimits):
    names = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")
    low = np.array([limits.joint_limits_deg[j][0] + limits.joint_margin_deg for j in names])
    high = np.array([limits.joint_limits_deg[j][1] - limits.joint_margin_deg for j in names])
    return low, high


def test_adversarial_actions_never_leave_the_limits_and_refused_ones_hold_still(sims, caplog):
    robot = sims(reset_after_success_s=0, reset_when_unreachable=False)
    lim, arm = robot.config.limits, robot.env.scene.robot
    low, high = _joint_bounds_deg(lim)
    rng = np.random.default_rng(0)
    for _ in range(3):
        robot.send_action(HOLD_ACTION)  # settle
    refused = [
        {**action_dict(np.zeros(7)), "ee_x.vel": np.nan},
        {**action_dict(np.zeros(7)), "ee_z.vel": np.inf},
        {**action_dict(np.zeros(7)), "gripper.vel": -np.inf},
        {k: v for k, v in action_dict(np.ones(7)).items() if k != "ee_y.vel"},  # a missing key
        {},
        {**action_dict(np.zeros(7)), "ee_x.vel": [0.5, 0.5]},  # wrong shape
        {**action_dict(np.zeros(7)), "ee_x.vel": "fast"},
        {**action_dict(np.zeros(7)), "ee_x.vel": None},
        np.ones(6),
        {f"{j}.pos": 0.0 for j in ("waist", "shoulder", "elbow")},  # lerobot-rollout's return-to-start
    ]
    caplog.set_level(logging.WARNING, logger="lerobot_ariel.robots.widowx_sim.widowx_sim")
    for action in refused:
        q, tcp = arm.joint_positions(), arm.tcp_pose()[0]
        assert robot.send_action(action) == HOLD_ACTION
        assert np.degrees(np.abs(arm.joint_positions() - q)).max() < 0.2, action  # settling only
        assert np.linalg.norm(arm.tcp_pose()[0] - tcp) < 1e-3, action
    assert robot.actions_refused == len(refused)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "action refused, holding still" in warnings[0]  # rate-limited: one line

    # huge finite values are full-scale steps, bounded by the workspace, the joint limits and the step bound
    for _ in range(150):
        q = np.degrees(arm.joint_positions())
        a = rng.choice([-1e6, 1e6], 7) * rng.integers(0, 2, 7)
        sent = robot.send_action(action_dict(a))
        assert all(abs(v) <= 1.0 for v in sent.values())
        q_new = np.degrees(arm.joint_positions())
        assert np.all(q_new >= low - 0.5) and np.all(q_new <= high + 0.5)
        assert np.abs(q_new - q).max() <= lim.max_joint_step_deg + 0.5
    assert robot.actions_refused == len(refused)


def test_joint_position_actions_are_refused_with_a_hint(sims, caplog):
    """lerobot-rollout's return to the initial position sends joint positions (``*.pos``), not ARIEL actions."""
    robot = sims()
    caplog.set_level(logging.WARNING, logger="lerobot_ariel.robots.widowx_sim.widowx_sim")
    start = robot.get_observation()
    assert robot.send_action({k: v for k, v in start.items() if k.endswith(".pos")}) == HOLD_ACTION
    (line,) = [r.getMessage() for r in caplog.records]
    assert "lacks" in line and "--return_to_initial_position=false" in line


def _max_outside_workspace_m(robot: WidowXSim, actions) -> float:
    lim, arm, worst = robot.config.limits, robot.env.scene.robot, 0.0
    for a in actions:
        robot.send_action(action_dict(a))
        tcp = arm.tcp_pose()[0]
        worst = max(worst, float(np.max(np.subtract(lim.workspace_low, tcp))), float(np.max(tcp - lim.workspace_high)))
    return worst


def test_full_scale_actions_keep_the_tool_in_the_workspace(sims):
    robot = sims(reset_after_success_s=0, reset_when_unreachable=False)
    rng = np.random.default_rng(0)
    actions = rng.choice([-1e6, 1e6], (300, 7)) * rng.integers(0, 2, (300, 7))
    worst = _max_outside_workspace_m(robot, actions)
    print(f"\nfull-scale actions: tool at most {worst * 1e3:.2f} mm outside the workspace")
    # The commanded joints keep the tool inside (WorkspaceGuard; exactly so on the real arm's fake bus, where
    # the servos reach each goal: tests/test_widowx_robot.py). In sim the arm lags 30-degree steps and swings
    # through: measured over 6 seeds up to 20 mm (without the guard: 177 mm).
    assert worst < 0.03


def test_scene_helpers_tasks_resets_and_neutral(sims):
    robot = sims(task="duck_in_bowl", seed=3, reset_after_success_s=0, reset_when_unreachable=False)
    env, arm = robot.env, robot.env.scene.robot
    layout = env.scene.environment_state().copy()
    assert robot.task == "duck_in_bowl" and not robot.success() and robot.needs_external_reset() is None
    robot.set_task("duck_out_of_bowl")
    assert robot.task == "duck_out_of_bowl" and robot.success()  # the duck is outside the bowl
    assert robot.success("forward") is False
    with pytest.raises(TaskError):
        robot.set_task("cube_in_box")  # the scene holds no cube
    robot.set_task("duck_in_bowl")
    for _ in range(5):
        robot.send_action(action_dict([1, 1, -1, 0, 0, 0, -1]))
    assert not arm.gripper_open and not robot.controller.gripper_open
    robot.move_to_neutral()
    assert arm.gripper_open and robot.controller.gripper_open
    np.testing.assert_allclose(arm.tcp_pose()[0], robot.config.limits.neutral_tcp, atol=2e-3)
    resets = env.external_resets
    robot.external_reset(seed=3)
    np.testing.assert_allclose(env.scene.environment_state(), layout, atol=1e-6)  # the same seed, the same layout
    robot.external_reset()
    assert env.external_resets == resets + 2
    assert np.abs(env.scene.environment_state() - layout).max() > 0.01

    # the duck off the table: nobody can bring it back, so the scene needs a reset (or makes one itself)
    duck = env.scene.target.uid
    env.scene.sim.set_pose(duck, [0.6, 0.25, -1.0])
    assert "fell off the table" in robot.needs_external_reset()
    robot.send_action(HOLD_ACTION)
    assert robot.auto_resets == 0 and robot.needs_external_reset()
    robot.config.reset_when_unreachable = True
    robot.send_action(HOLD_ACTION)
    assert robot.auto_resets == 1 and robot.needs_external_reset() is None


# ---- 2. widowx_sim moves like the gym env's own step ---------------------------------------------------
def _snapshot(env: WidowXPickPlaceEnv):
    scene, arm = env.scene, env.scene.robot
    poses = {name: scene.sim.pose(body.uid) for name, body in scene.objects.items()}
    poses[None] = scene.sim.pose(scene.container.uid)
    return poses, arm.joint_positions(), arm.finger_positions(), arm.gripper_open


def _restore(env: WidowXPickPlaceEnv, snap) -> None:
    """Objects, arm joints, fingers and gripper state as in ``snap``, every velocity zero."""
    poses, q, fingers, gripper_open = snap
    scene, arm = env.scene, env.scene.robot
    for name, (pos, orn) in poses.items():
        scene.sim.set_pose(scene.container.uid if name is None else scene.objects[name].uid, pos, orn)
    arm.set_joints(q)
    for joint, value in zip(arm.fingers, fingers, strict=True):
        scene.sim.client.resetJointState(arm.body, joint, float(value))
    arm.gripper_open = gripper_open
    arm._command_gripper()


def _one_step_differences(limits: WidowXLimits, seeds=(0, 1, 2), actions_per_state=4):
    """From states along scripted trajectories (every 6th step), the same random action through
    ``WidowXSim.send_action`` and through ``env.step`` (PyBullet IK) from an identical scene."""
    robot = WidowXSim(WidowXSimConfig(limits=limits, reset_after_success_s=0, reset_when_unreachable=False))
    robot.connect()
    env = WidowXPickPlaceEnv(task="duck_in_bowl", obs_type="state")
    rng = np.random.default_rng(0)
    rows = []
    try:
        for seed in seeds:
            env.reset(seed=seed)
            robot.external_reset(seed=seed)
            policy = ScriptedPickPlacePolicy(env, seed=seed)
            for t in range(30):
                if t % 6 == 0:
                    snap = _snapshot(env)
                    for _ in range(actions_per_state):
                        a = rng.uniform(-1, 1, 7)
                        _restore(env, snap)
                        _restore(robot.env, snap)
                        robot.controller.reset()
                        env.step(a.astype(np.float32))
                        robot.send_action(action_dict(a))
                        e, s = env.scene.robot, robot.env.scene.robot
                        (pe, oe), (ps, os_) = e.tcp_pose(), s.tcp_pose()
                        rows.append(
                            {
                                "tcp_m": float(np.linalg.norm(pe - ps)),
                                "rot_deg": float(2 * np.degrees(np.arccos(min(1.0, abs(float(np.dot(oe, os_))))))),
                                "finger_m": float(np.abs(e.finger_positions() - s.finger_positions()).max()),
                                "same_gripper": e.gripper_open == s.gripper_open,
                                # the largest joint move the env's IK made: beyond the step bound, ours must differ
                                "env_step_deg": float(np.degrees(np.abs(e.joint_positions() - snap[1])).max()),
                            }
                        )
                    _restore(env, snap)
                env.step(policy())
    finally:
        robot.disconnect()
        env.close()
    return rows


def test_send_action_moves_the_tool_like_the_gym_env_step():
    rows = _one_step_differences(WidowXLimits(**ENV_LIKE))
    tcp = np.array([r["tcp_m"] for r in rows])
    assert len(rows) == 60 and all(r["same_gripper"] for r in rows)
    unbound = [r for r in rows if r["env_step_deg"] < ENV_LIKE["max_joint_step_deg"] - 3]
    print(
        f"\nwidowx_sim vs env, {len(rows)} random actions from 15 states: tool centre point max "
        f"{tcp.max() * 1e3:.2f} mm, 90% {np.percentile(tcp, 90) * 1e3:.3f} mm, median {np.median(tcp) * 1e3:.4f} mm; "
        f"orientation max {max(r['rot_deg'] for r in rows):.2f} deg; fingers max "
        f"{max(r['finger_m'] for r in rows) * 1e3:.2f} mm; {len(unbound)} within the step bound: max "
        f"{max(r['tcp_m'] for r in unbound) * 1e3:.3f} mm"
    )
    assert len(unbound) >= 55
    assert max(r["tcp_m"] for r in unbound) < 3e-3  # a few millimetres at most
    assert max(r["rot_deg"] for r in unbound) < 1.0
    assert np.percentile(tcp, 90) < 1e-3


def test_default_limits_bound_each_joint_step():
    """With the real arm's defaults (6 degrees a command) a full-scale step of the gym env (up to ~30 degrees)
    is cut short: the same action moves the tool less far, and never faster than the bound."""
    rows = _one_step_differences(WidowXLimits(), seeds=(0,), actions_per_state=4)
    tcp = np.array([r["tcp_m"] for r in rows])
    print(
        f"\ndefault limits: tool centre point vs env max {tcp.max() * 1e3:.1f} mm, median {np.median(tcp) * 1e3:.1f} mm"
    )
    assert all(r["same_gripper"] for r in rows)
    small = [r for r in rows if r["env_step_deg"] < 5.0]
    assert all(r["tcp_m"] < 3e-3 for r in small)


def _success_steps(run_step, reset, success, seeds, steps):
    out = []
    for seed in seeds:
        step_fn = reset(seed)
        out.append(next((i for i in range(steps) if (run_step(step_fn), success())[1]), None))
    return out


@pytest.mark.parametrize("limits", [ENV_LIKE, {}], ids=["env_like_limits", "default_limits"])
def test_scripted_policy_solves_the_task_on_widowx_sim_as_on_the_env(sims, limits):
    seeds, steps = range(5), 30
    env = WidowXPickPlaceEnv(task="duck_in_bowl", obs_type="state")
    try:

        def env_reset(seed):
            env.reset(seed=seed)
            return ScriptedPickPlacePolicy(env, ScriptedSettings(noise=0.1), seed=seed)

        on_env = _success_steps(lambda pol: env.step(pol()), env_reset, lambda: env.scene.success(), seeds, steps)
    finally:
        env.close()
    robot = sims(task="duck_in_bowl", limits=WidowXLimits(**limits), reset_after_success_s=0)

    def sim_reset(seed):
        robot.external_reset(seed=seed)
        teleop = ArielScripted(ArielScriptedConfig(noise=0.1, seed=seed))
        teleop.connect()
        return teleop

    on_sim = _success_steps(lambda tel: robot.send_action(tel.get_action()), sim_reset, robot.success, seeds, steps)
    print(f"\nsteps to success, env: {on_env}; widowx_sim ({limits or 'default limits'}): {on_sim}")
    n_env, n_sim = sum(s is not None for s in on_env), sum(s is not None for s in on_sim)
    assert n_env >= 4
    if limits:  # the same loop: the same layouts, noise and outcome
        assert on_sim == on_env
    else:  # slower (6 degrees a command), but as successful within the 30 steps of ariel-collect
        assert n_sim >= n_env


# ---- the ariel_scripted teleoperator -------------------------------------------------------------------
def test_scripted_teleop_finds_the_sim_late_and_replans_on_new_layouts(sims):
    teleop = ArielScripted(ArielScriptedConfig(noise=0.0))
    teleop.connect()  # before the robot, as lerobot-record does
    assert teleop.sim is None and teleop.action_features == {k: float for k in ROBOT_ACTION_NAMES}
    robot = sims(task="duck_in_bowl", reset_after_success_s=0.5, limits=WidowXLimits(**ENV_LIKE))
    layouts = robot.env.external_resets
    for _ in range(60):
        action = teleop.get_action()
        assert list(action) == list(ROBOT_ACTION_NAMES) and all(type(v) is float for v in action.values())
        robot.send_action(action)
        if robot.auto_resets:
            break
    assert teleop.sim is robot and robot.auto_resets == 1 and robot.env.external_resets == layouts + 1
    assert not robot.success()  # a new layout, the arm back at neutral
    np.testing.assert_allclose(robot.env.scene.robot.tcp_pose()[0], robot.config.limits.neutral_tcp, atol=2e-3)
    plans = teleop.plans
    teleop.get_action()
    assert teleop.plans == plans + 1 and teleop.policy.phase == "approach"
    robot.set_task("duck_out_of_bowl")
    teleop.get_action()
    assert teleop.plans == plans + 2
    teleop.disconnect()
    assert not teleop.is_connected


def test_scripted_teleop_without_a_sim_fails_in_one_line():
    teleop = ArielScripted(ArielScriptedConfig(robot_id="nowhere"))
    teleop.connect()
    with pytest.raises(WidowXSimNotFoundError, match="no widowx_sim with id 'nowhere'"):
        teleop.get_action()


def test_scripted_teleop_labels_the_scene_each_episode_ends_on(sims, tmp_path):
    """--teleop.labels_path: the sim's stand-in for a person's end-of-episode button. One session (one lerobot-record
    call, one episode) appends one line: 1 if the task was done in the scene last seen, else 0; a second session
    numbers on from the file. It needs the success to stay in view (reset_after_success_s=0)."""
    from lerobot_ariel.teleoperators.ariel_scripted.config_ariel_scripted import ArielScriptedConfigError

    labels = tmp_path / "labels.txt"
    outcomes = []
    for episode, steps in enumerate((60, 2)):  # the noiseless policy finishes within 60 steps, not within 2
        robot = sims(task="duck_in_bowl", reset_after_success_s=0, limits=WidowXLimits(**ENV_LIKE))
        robot.external_reset(seed=episode)
        teleop = ArielScripted(ArielScriptedConfig(noise=0.0, labels_path=labels))
        teleop.connect()
        for _ in range(steps):
            robot.send_action(teleop.get_action())
        outcomes.append(robot.success())
        robot.disconnect()  # lerobot-record disconnects the robot before the teleoperator
        teleop.disconnect()
    assert outcomes == [True, False]
    lines = [ln for ln in labels.read_text().splitlines() if not ln.startswith("#")]
    assert lines == ["0 1", "1 0"]
    robot = sims(task="duck_in_bowl")  # the default: a success is replaced by a new layout after 1 s
    teleop = ArielScripted(ArielScriptedConfig(labels_path=tmp_path / "other.txt"))
    with pytest.raises(ArielScriptedConfigError, match="reset_after_success_s=0"):
        teleop.connect()  # finds the sim at once here; under lerobot-record, at the first action
        teleop.get_action()


# ---- 3. lerobot-record ---------------------------------------------------------------------------------
RECORD_SECONDS: dict[str, float] = {}


@pytest.fixture(scope="session")
def widowx_sim_recording(tmp_path_factory):
    """Two episodes recorded with the stock lerobot-record on widowx_sim by ariel_scripted: the dataset root."""
    root = tmp_path_factory.mktemp("widowx_sim_record") / "sim_demos"
    start = time.perf_counter()
    res = run_cli(
        "lerobot-record", "--robot.type=widowx_sim", "--robot.task=duck_in_bowl", "--teleop.type=ariel_scripted",
        "--dataset.repo_id=local/sim_demos", f"--dataset.root={root}", "--dataset.single_task=duck_in_bowl",
        "--dataset.num_episodes=2", "--dataset.episode_time_s=1", "--dataset.reset_time_s=0", "--dataset.fps=24",
        "--dataset.video=false", "--dataset.push_to_hub=false", "--play_sounds=false", "--display_data=false",
    )  # fmt: skip
    RECORD_SECONDS["lerobot-record"] = time.perf_counter() - start
    err = without_torchcodec_noise(res.stderr)
    assert res.returncode == 0, err[-3000:]
    assert "Traceback" not in err, err[-3000:]
    return root


def test_lerobot_record_on_widowx_sim_with_the_scripted_teleop(widowx_sim_recording):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/sim_demos", root=widowx_sim_recording)
    meta = ds.meta
    print(f"\nlerobot-record: {RECORD_SECONDS.get('lerobot-record', float('nan')):.1f} s for {len(ds)} frames")
    assert meta.total_episodes == 2 and meta.robot_type == "widowx_sim" and meta.fps == 24
    feats = meta.features
    assert feats["observation.state"]["shape"] == (16,)
    assert feats["observation.state"]["names"] == list(ROBOT_STATE_NAMES)
    assert feats["observation.images.top"]["shape"] == (48, 48, 3)
    assert feats["action"]["shape"] == (7,) and feats["action"]["names"] == list(ROBOT_ACTION_NAMES)
    assert len(ds) >= 2 * 12  # ~24 frames a second of recording each
    frame = ds[len(ds) - 1]
    assert frame["task"] == "duck_in_bowl" and frame["observation.images.top"].shape == (3, 48, 48)
    actions = np.stack([ds[i]["action"].numpy() for i in range(0, len(ds), 4)])
    assert np.abs(actions).max() <= 0.9 + 1e-6 and np.abs(actions[:, :3]).max() > 0.3  # the scripted policy moved
    states = np.stack([ds[i]["observation.state"].numpy() for i in (0, len(ds) - 1)])
    assert np.linalg.norm(states[1, 6:9] - states[0, 6:9]) > 0.02  # the tool centre point moved


def test_lerobot_replay_and_teleoperate_run_on_widowx_sim(widowx_sim_recording):
    """The rest of LeRobot's robot CLIs: replay a recorded episode's actions, teleoperate for a second."""
    res = run_cli(
        "lerobot-replay", "--robot.type=widowx_sim", "--robot.task=duck_in_bowl", "--dataset.repo_id=local/sim_demos",
        f"--dataset.root={widowx_sim_recording}", "--dataset.episode=0", "--dataset.fps=24", "--play_sounds=false",
    )  # fmt: skip
    err = without_torchcodec_noise(res.stderr)
    assert res.returncode == 0 and "Traceback" not in err, err[-3000:]
    assert "0 refused" in err, err[-2000:]  # every recorded action was executed (the disconnect line counts them)
    res = run_cli("lerobot-teleoperate", "--robot.type=widowx_sim", "--teleop.type=ariel_scripted",
                  "--teleop_time_s=1", "--fps=24", "--display_data=false")  # fmt: skip
    err = without_torchcodec_noise(res.stderr)
    assert res.returncode == 0 and "Traceback" not in err, err[-3000:]


# ---- 4. lerobot-rollout --------------------------------------------------------------------------------
def test_lerobot_rollout_runs_an_ariel_image_policy_on_widowx_sim(offline_images):
    _, policy_dir = offline_images  # conftest: an image+state ariel policy (the CNN) trained for 2 steps
    start = time.perf_counter()
    res = run_cli(
        "lerobot-rollout", "--robot.type=widowx_sim", "--robot.task=duck_in_bowl", f"--policy.path={policy_dir}",
        "--strategy.type=base", "--task=put the duck in the bowl", "--duration=3", "--fps=24", "--device=cpu",
        "--play_sounds=false", "--display_data=false", "--return_to_initial_position=false",
    )  # fmt: skip
    seconds = time.perf_counter() - start
    out = without_torchcodec_noise(res.stderr + res.stdout)
    assert res.returncode == 0, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    done = re.search(r"widowx_sim disconnected after (\d+) actions \((\d+) refused.*travelled ([0-9.]+) m", out)
    assert done, out[-3000:]
    actions, refused, travelled = int(done[1]), int(done[2]), float(done[3])
    print(f"\nlerobot-rollout: {seconds:.1f} s, {actions} actions, tool travelled {travelled:.3f} m")
    assert actions >= 10 and refused == 0
    assert travelled > 1e-3  # holding still travels ~1e-6 m a step; the barely trained policy moves it a little
