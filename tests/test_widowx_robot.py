"""The real ``widowx`` robot without hardware: LeRobot's own Dynamixel bus code over a simulated servo chain
(``_fake_dynamixel.FakeServos``, the lowest I/O layer: the SDK's port and packet handlers)."""

from __future__ import annotations

import logging
import math
import os
import time
import types
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
from _fake_dynamixel import (
    DEG_PER_TICK,
    IDS,
    MASTER_IDS,
    REVERSED,
    SHADOW_OF,
    SLEEP_POSE_RAD,
    TICK_LIMITS,
    ZERO_TICK,
    FakeBus,
    FakeCamera,
    FakeClock,
    FakeServos,
    Instruction,
    deg_to_tick,
    interbotix_calibration,
    tick_to_deg,
)  # fmt: skip
from lerobot.motors.dynamixel import OperatingMode

import lerobot_ariel  # noqa: F401 - registers --robot.type=widowx
from lerobot_ariel.dataset_schema import ARM_JOINTS, ROBOT_ACTION_NAMES, ROBOT_STATE_NAMES
from lerobot_ariel.errors import ArielError
from lerobot_ariel.robots.control import WidowXKinematics, WidowXLimits
from lerobot_ariel.robots.control.kinematics import rotation_error_deg
from lerobot_ariel.robots.widowx import WidowX, WidowXBusError, WidowXConfig
from lerobot_ariel.robots.widowx import widowx as widowx_module
from lerobot_ariel.sim.robot import RobotSettings


# ---- fixtures
@pytest.fixture
def servos(monkeypatch):
    """Fake servos behind every DynamixelMotorsBus the robot module creates; prompts fail the test."""
    s = FakeServos()
    s.clock = FakeClock()  # bounded moves (neutral, parking) sleep on it, not for real
    monkeypatch.setattr(widowx_module, "time", types.SimpleNamespace(monotonic=s.clock.monotonic, sleep=s.clock.sleep))
    monkeypatch.setattr(widowx_module, "DynamixelMotorsBus", lambda *a, **kw: FakeBus(s, *a, **kw))
    monkeypatch.setattr(widowx_module, "make_cameras_from_configs", lambda cfgs: {k: FakeCamera() for k in cfgs})
    monkeypatch.setattr("builtins.input", lambda *a: pytest.fail(f"unexpected prompt: {a}"))
    return s


def make_config(robot_id: str, **kwargs) -> WidowXConfig:
    return WidowXConfig(port="/dev/null-fake", id=robot_id, **kwargs)


@pytest.fixture
def robot(servos, request):
    """A connected robot on a calibrated fake arm at the neutral pose (gripper open)."""
    cfg = make_config(f"fixture_{request.node.name}"[:60], settle_timeout_s=0.5)
    r = WidowX(cfg)
    r.calibration = interbotix_calibration()
    r.bus.calibration = r.calibration
    r._save_calibration()
    servos.load_calibration(r.calibration)
    servos.set_pose(np.degrees(r.controller.neutral_joints()), gripper_deg=tick_to_deg(TICK_LIMITS[9][1]))
    r.connect()
    servos.log.clear()
    yield r
    if r.bus.is_connected:
        r.disconnect()


def goal_rows(servos: FakeServos) -> tuple[np.ndarray, np.ndarray]:
    """(goals, positions when each arrived): ticks, one row per Goal_Position instruction, MASTER_IDS order."""
    rows = servos.of("Goal_Position")
    assert all(ins.ids == tuple(MASTER_IDS) for ins in rows), "a goal went to a shadow or missed a master"
    return np.array([ins.values for ins in rows]), np.array([ins.present_before for ins in rows])


def assert_goals_safe(goals: np.ndarray, before: np.ndarray, limits: WidowXLimits, kin: WidowXKinematics):
    """The invariants every goal sent to the arm obeys (degrees and metres, one tiny epsilon for floats)."""
    eps = 1e-6
    goal_deg, before_deg = tick_to_deg(goals[:, :6]), tick_to_deg(before[:, :6])
    m = limits.joint_margin_deg
    lo = np.array([limits.joint_limits_deg[j][0] + m for j in ARM_JOINTS])
    hi = np.array([limits.joint_limits_deg[j][1] - m for j in ARM_JOINTS])
    assert np.all(goal_deg >= lo - eps) and np.all(goal_deg <= hi + eps), "a goal leaves the joint limits"
    step = np.abs(goal_deg - before_deg).max()
    assert step <= limits.max_joint_step_deg + eps, f"a goal is {step:.3f} deg from the measured position"
    base = np.asarray(limits.base_position)
    tcp = np.array([kin.forward_kinematics(q)[:3, 3] for q in goal_deg]) + base
    out = np.maximum(np.asarray(limits.workspace_low) - tcp, tcp - np.asarray(limits.workspace_high)).max()
    assert out <= 1e-3, f"a goal puts the tool centre point {out * 1e3:.2f} mm outside the workspace box"
    g_lo, g_hi = TICK_LIMITS[9]
    assert goals[:, 6].min() >= g_lo and goals[:, 6].max() <= g_hi, "a gripper goal leaves closed..open"


# ---- 10^5 adversarial actions
def adversarial_action(kind: int, rng: np.random.Generator):
    """(action, whether the robot must execute it) for one of N_KINDS kinds of input, 3 of them valid."""
    a = rng.uniform(-3, 3, 7)
    as_dict = lambda v: dict(zip(ROBOT_ACTION_NAMES, v, strict=True))  # noqa: E731
    match kind:
        case 0:
            return as_dict(a.tolist()), True  # uniform in [-3, 3]: clipped to [-1, 1]
        case 1:
            return [a, a.tolist()][rng.integers(2)], True  # the same as an array or a list, not a dict
        case 2:
            a[rng.integers(7, size=3)] = rng.choice([1e6, -1e6], size=3)
            return as_dict(a.tolist()), True  # huge but finite: a full-scale step
        case 3:
            a[rng.integers(7)] = np.nan
            return as_dict(a.tolist()), False
        case 4:
            a[rng.integers(7)] = rng.choice([np.inf, -np.inf])
            return as_dict(a.tolist()), False
        case 5:
            return [a[:6], np.append(a, 0.0)][rng.integers(2)], False  # shapes (6,) and (8,)
        case 6:
            return a.reshape(7, 1), False
        case 7:
            d = as_dict(a.tolist())
            del d[ROBOT_ACTION_NAMES[rng.integers(7)]]
            return d, False  # a key missing
        case 8:
            d = as_dict(a.tolist())
            d[ROBOT_ACTION_NAMES[rng.integers(7)]] = "left"
            return d, False  # a non-numeric string
        case 9:
            return ["ee_x.vel", "", {}][rng.integers(3)], False  # a string, an empty one, an empty dict
        case _:
            return [None, as_dict([None] * 7)][rng.integers(2)], False


N_KINDS = 11
N_ADVERSARIAL = 100_000
# A goal's safety cannot depend on the IK's iteration count (every bound comes after the IK), so the 10^5
# run uses a 1-iteration IK without restarts (~1 ms per executed action here): at the default
# (WidowXLimits.ik_iterations, 100) an executed action costs ~2.7 ms and 10^5 actions would take ~1.5 min.
# The default runs on 3,000.
FAST_IK_ITERATIONS = 1


@pytest.mark.parametrize("ik_iterations, n", [(FAST_IK_ITERATIONS, N_ADVERSARIAL), (None, 3_000)],
                         ids=["fast-ik-100000", "default-ik-3000"])  # fmt: skip
def test_adversarial_actions_never_leave_the_bounds(servos, ik_iterations, n):
    limits = WidowXLimits() if ik_iterations is None else WidowXLimits(ik_iterations=ik_iterations, ik_restarts=0)
    r = WidowX(make_config(f"adversarial_{n}", limits=limits))
    r.calibration = interbotix_calibration()
    r.bus.calibration = r.calibration
    servos.load_calibration(r.calibration)
    servos.set_pose(np.degrees(r.controller.neutral_joints()))
    r.connect(calibrate=False)
    servos.log.clear()
    rng = np.random.default_rng(12345)
    kinds = rng.integers(N_KINDS, size=n)
    executed = 0
    start = time.perf_counter()
    for kind in kinds:
        action, valid = adversarial_action(int(kind), rng)
        n_before = len(servos.log)
        out = r.send_action(action)
        wrote = len(servos.log) - n_before
        assert wrote == (1 if valid else 0), f"{action!r}: {wrote} instructions (expected {int(valid)})"
        assert set(out) == set(ROBOT_ACTION_NAMES) and all(-1 <= v <= 1 for v in out.values())
        if not valid:
            assert all(v == 0.0 for v in out.values()), "a refused action returns the hold action"
        executed += valid
    elapsed = time.perf_counter() - start
    goals, before = goal_rows(servos)
    assert len(goals) == executed and executed > 0.25 * n
    assert_goals_safe(goals, before, limits, r.controller.kinematics)
    assert r.refusals == n - executed
    print(f"\n{n} adversarial actions ({executed} executed, IK {limits.ik_iterations} it.) in {elapsed:.1f} s")
    r.disconnect()


def test_quantised_goals_are_kept_in_the_box(servos):
    """The robot's last check, on the whole ticks the motors get: a step out of the box is shortened."""
    r = WidowX(make_config("quantised"))
    kin, lim = r.controller.kinematics, r.config.limits
    edge = r.controller.neutral_joints()
    target_pose = kin.forward_kinematics(np.degrees(edge))
    target_pose[2, 3] = lim.workspace_high[2] - lim.base_position[2] - 0.002  # 2 mm under the box's top
    measured = kin.inverse_kinematics(np.degrees(edge), target_pose)
    for _ in range(5):
        measured = kin.inverse_kinematics(measured, target_pose)
    measured = tick_to_deg(deg_to_tick(measured))  # as read back from the motors
    assert 0 == r.controller.workspace.outside_m(measured)
    # every +-step combination of the first five joints; some leave the box (the check is not vacuous)
    signs = np.array(np.meshgrid(*[[-1, 1]] * 5)).reshape(5, -1).T
    steps = [np.append(s, 0) * lim.max_joint_step_deg for s in signs]
    leaving = [st for st in steps if r.controller.workspace.outside_m(measured + st) > 0]
    assert len(leaving) >= 4
    for st in leaving:
        ticks = r._arm_ticks(measured + st, measured)
        assert r.controller.workspace.outside_m(tick_to_deg(ticks)) == 0
        assert np.all(np.abs(tick_to_deg(ticks) - measured) <= np.abs(st) + 1e-9)  # a part of the step


def test_refusals_log_one_line_then_every_hundredth(robot, servos, caplog):
    with caplog.at_level(logging.WARNING, logger=widowx_module.__name__):
        for _ in range(250):
            assert robot.send_action({"ee_x.vel": 0.1}) == dict.fromkeys(ROBOT_ACTION_NAMES, 0.0)
    lines = [rec.getMessage() for rec in caplog.records if rec.name == widowx_module.__name__]
    assert len(lines) == 3 and all("\n" not in line and "refused" in line for line in lines)  # 1st, 101st, 201st
    assert servos.log == [], "a refused action wrote to the bus"


# ---- IK round trip
def reachable_poses(kin: WidowXKinematics, limits: WidowXLimits, n: int, rng) -> np.ndarray:
    """``n`` joint vectors (deg) within the limits less the margin whose tool centre point is in the box."""
    m = limits.joint_margin_deg
    lo = np.array([limits.joint_limits_deg[j][0] + m for j in ARM_JOINTS])
    hi = np.array([limits.joint_limits_deg[j][1] - m for j in ARM_JOINTS])
    base, w_lo, w_hi = (np.asarray(v) for v in (limits.base_position, limits.workspace_low, limits.workspace_high))
    found = []
    while len(found) < n:
        q = rng.uniform(lo, hi)
        xyz = kin.forward_kinematics(q)[:3, 3] + base
        if np.all(xyz >= w_lo) and np.all(xyz <= w_hi):
            found.append(q)
    return np.array(found)


@dataclass
class RoundTrip:
    within: np.ndarray  # (n,) bool: IK from one step away reached the pose within 1 mm and 1 degree
    error_mm: np.ndarray
    error_deg: np.ndarray
    from_neutral: int  # how many of the poses IK from the neutral pose reaches as closely


@pytest.fixture(scope="module")
def ik_round_trip() -> RoundTrip:
    """1,000 reachable poses, each solved by IK (WidowXKinematics, the controller's iterations) from the
    joints of a pose one maximum command step away (every joint +-max_joint_step_deg), as the controller
    solves from the measured state; then FK of the solution against the pose. Also from the neutral pose."""
    limits = WidowXLimits()
    kin = WidowXKinematics(limits.ik_iterations, restarts=limits.ik_restarts)
    rng = np.random.default_rng(7)
    poses = reachable_poses(kin, limits, 1000, rng)
    m = limits.joint_margin_deg
    lo = np.array([limits.joint_limits_deg[j][0] + m for j in ARM_JOINTS])
    hi = np.array([limits.joint_limits_deg[j][1] - m for j in ARM_JOINTS])
    neutral = np.degrees(widowx_module.ArmController(limits).neutral_joints())

    def errors(seed, target):
        reached = kin.forward_kinematics(kin.inverse_kinematics(seed, target))
        return 1e3 * float(np.linalg.norm(reached[:3, 3] - target[:3, 3])), rotation_error_deg(reached, target)

    mm, deg, from_neutral = [], [], 0
    for q in poses:
        target = kin.forward_kinematics(q)
        e_mm, e_deg = errors(np.clip(q + rng.choice([-1, 1], 6) * limits.max_joint_step_deg, lo, hi), target)
        mm.append(e_mm)
        deg.append(e_deg)
        n_mm, n_deg = errors(neutral, target)
        from_neutral += n_mm <= 1.0 and n_deg <= 1.0
    mm, deg = np.array(mm), np.array(deg)
    result = RoundTrip((mm <= 1.0) & (deg <= 1.0), mm, deg, from_neutral)
    print(f"\nIK round trip from one step away: {result.within.sum()}/1000 within 1 mm and 1 deg (worst "
          f"{mm.max():.1f} mm, {deg.max():.2f} deg); from the neutral pose: {from_neutral}/1000")  # fmt: skip
    return result


def test_ik_round_trip_reaches_all_1000_poses_within_1mm_and_1deg(ik_round_trip):
    assert ik_round_trip.within.all(), (
        f"{(~ik_round_trip.within).sum()} of 1000 poses missed (worst {ik_round_trip.error_mm.max():.1f} mm, "
        f"{ik_round_trip.error_deg.max():.2f} deg)"
    )


# ---- connection, calibration, set-up
def test_connect_configures_the_motors(robot, servos):
    r, s = robot, servos
    # torque came back on everywhere after the EEPROM set-up (the fake refuses EEPROM writes otherwise)
    assert all(s.get(i, "Torque_Enable") == 1 for i in IDS.values())
    assert s.get(3, "Secondary_ID") == 2 and s.get(5, "Secondary_ID") == 4
    assert all(s.get(i, "Secondary_ID") == 255 for i in IDS.values() if i not in SHADOW_OF)
    assert all(s.get(i, "Drive_Mode") == int(i in REVERSED) for i in IDS.values())
    assert all(s.get(i, "Operating_Mode") == OperatingMode.POSITION.value for i in IDS.values())
    assert all(s.get(i, "Velocity_Limit") == 131 for i in IDS.values())
    assert all(0 < s.get(i, "Profile_Velocity") <= 131 for i in IDS.values())
    assert 0 < s.get(9, "PWM_Limit") < 885
    assert r.is_calibrated


def test_shadows_follow_their_masters_without_being_commanded(robot, servos):
    robot.send_action(dict.fromkeys(ROBOT_ACTION_NAMES, 0.5))
    goals = servos.of("Goal_Position")
    assert len(goals) == 1 and 3 not in goals[0].ids and 5 not in goals[0].ids
    assert servos.present(3) == servos.present(2) and servos.present(5) == servos.present(4)


def test_observation(robot, servos):
    obs = robot.get_observation()
    assert robot.observation_features == {**dict.fromkeys(ROBOT_STATE_NAMES, float), "top": (48, 48, 3)}
    assert robot.action_features == dict.fromkeys(ROBOT_ACTION_NAMES, float)
    assert set(obs) == set(robot.observation_features)
    joints = np.array([obs[f"{j}.pos"] for j in ARM_JOINTS])
    present = [servos.present(IDS[j]) for j in ARM_JOINTS]
    np.testing.assert_allclose(joints, np.radians(tick_to_deg(present)), atol=1e-9)
    np.testing.assert_allclose(joints, robot.controller.neutral_joints(), atol=np.radians(0.1))
    xyz = [obs[k] for k in ("ee_x.pos", "ee_y.pos", "ee_z.pos")]
    np.testing.assert_allclose(xyz, robot.config.limits.neutral_tcp, atol=2e-3)  # within a tick of neutral
    quat = np.array([obs[k] for k in ("ee_qx.pos", "ee_qy.pos", "ee_qz.pos", "ee_qw.pos")])
    assert abs(np.linalg.norm(quat) - 1) < 1e-6
    lim = robot.config.limits
    assert obs["left_finger.pos"] == pytest.approx(lim.finger_open)  # the gripper at its open end
    assert obs["right_finger.pos"] == pytest.approx(-lim.finger_open)  # the sim's sign convention
    assert obs["gripper_open.pos"] == 1.0
    img = obs["top"]
    assert img.shape == (48, 48, 3) and img.dtype == np.uint8
    assert np.all(img[..., 0] == 0) and np.all(img[..., 1] == 255), "the centre crop kept the red bands"


def test_gripper_follows_the_latch_and_the_linear_map(robot, servos):
    close = dict.fromkeys(ROBOT_ACTION_NAMES, 0.0) | {"gripper.vel": -1.0}
    robot.send_action(close)
    assert servos.last_value("Goal_Position", 9) == TICK_LIMITS[9][0]
    obs = robot.get_observation()
    assert obs["left_finger.pos"] == pytest.approx(robot.config.limits.finger_closed) and obs["gripper_open.pos"] == 0
    robot.send_action(dict.fromkeys(ROBOT_ACTION_NAMES, 0.0))  # 0 holds the latch: still closed
    assert servos.last_value("Goal_Position", 9) == TICK_LIMITS[9][0]


def test_explicit_gripper_degrees_are_used(servos):
    r = WidowX(make_config("gripper_cfg", gripper_closed_deg=10.0, gripper_open_deg=-50.0))
    lim = r.config.limits
    assert r._finger_m(10.0) == pytest.approx(lim.finger_closed)
    assert r._finger_m(-50.0) == pytest.approx(lim.finger_open)
    assert r._finger_m(-20.0) == pytest.approx((lim.finger_closed + lim.finger_open) / 2)
    assert tick_to_deg(r._gripper_tick(lim.finger_open)) == pytest.approx(-50.0, abs=DEG_PER_TICK)


def torque_offs(servos: FakeServos) -> list[Instruction]:
    return [ins for ins in servos.of("Torque_Enable") if 0 in ins.values]


def arm_deg(servos: FakeServos) -> np.ndarray:
    return tick_to_deg(np.array([servos.present(IDS[j]) for j in ARM_JOINTS]))


def test_disconnect_parks_the_arm_then_turns_every_torque_off(robot, servos):
    robot.send_action(dict.fromkeys(ROBOT_ACTION_NAMES, 0.0) | {"ee_z.vel": -1.0})  # somewhere in the box
    servos.log.clear()
    robot.disconnect()
    park = np.asarray(robot.config.park_joints_deg)
    goals, before = goal_rows(servos)
    first_off = servos.log.index(torque_offs(servos)[0])
    assert all(ins.name != "Goal_Position" for ins in servos.log[first_off:]), "no goal after the torque went off"
    assert np.abs(arm_deg(servos) - park).max() <= robot.config.settle_tolerance_deg, "torque off only when parked"
    step = np.abs(tick_to_deg(goals[:, :6]) - tick_to_deg(before[:, :6])).max()
    assert step <= robot.config.limits.max_joint_step_deg + 1e-6, "parked by bounded steps"
    assert all(servos.last_value("Torque_Enable", i) == 0 for i in IDS.values())
    assert not robot.bus.is_connected and not any(c.is_connected for c in robot.cameras.values())


def test_disconnect_closes_everything_even_when_a_torque_write_fails(robot, servos):
    servos.fail_writes_of = "Torque_Enable"
    robot.disconnect()  # logs the failures, does not stop at them
    assert not robot.bus.is_connected and not any(c.is_connected for c in robot.cameras.values())


def test_a_garbled_packet_is_retried(robot, servos):
    servos.garbled = robot.config.bus_retries  # every call fails that often, then succeeds on its last try
    robot.get_observation()
    servos.garbled = robot.config.bus_retries
    robot.send_action(dict.fromkeys(ROBOT_ACTION_NAMES, 0.3))
    assert robot.fault is None and len(servos.of("Goal_Position")) == 1


@pytest.mark.parametrize("failing", ["write", "read"])
def test_a_bus_failure_holds_the_arm_with_torque_on(robot, servos, caplog, failing):
    """A failure that outlasts the retries: nothing more is sent, the torque stays on (the servos hold their last
    goal), later commands are refused in one line, and disconnect closes the port without touching the arm."""
    if failing == "write":
        servos.fail_writes_of = "Goal_Position"
        doing, call = "sending the goal positions", lambda: robot.send_action(dict.fromkeys(ROBOT_ACTION_NAMES, 0.3))
    else:
        servos.fail_reads = True
        doing, call = "reading the joints", robot.get_observation
    with pytest.raises(WidowXBusError, match=doing) as err:
        call()
    assert "\n" not in str(err.value) and isinstance(err.value, ConnectionError) and "torque on" in str(err.value)
    servos.fail_writes_of, servos.fail_reads = None, False  # even once the bus works again: held until reconnected
    n = len(servos.log)
    with pytest.raises(WidowXBusError, match="refused"):
        robot.send_action(dict.fromkeys(ROBOT_ACTION_NAMES, 0.3))
    held = arm_deg(servos)
    with caplog.at_level(logging.WARNING, logger=widowx_module.__name__):
        robot.disconnect()
    assert len(servos.log) == n, "nothing sent after the fault: no goal, no torque off"
    assert all(servos.get(i, "Torque_Enable") == 1 for i in IDS.values()) and np.allclose(arm_deg(servos), held)
    (line,) = [r.getMessage() for r in caplog.records if "not parked" in r.getMessage()]
    assert "holds its pose with torque on" in line and "ariel-park --robot.type=widowx" in line
    assert not robot.bus.is_connected


def test_ctrl_c_while_parking_is_the_emergency_stop(robot, servos, monkeypatch):
    sleeps = []

    def second_ctrl_c(seconds):
        sleeps.append(seconds)
        if len(sleeps) == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(widowx_module.time, "sleep", second_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        robot.disconnect()
    assert robot.emergency_stopped and all(servos.last_value("Torque_Enable", i) == 0 for i in IDS.values())
    assert not robot.bus.is_connected


def test_connecting_to_an_arm_that_holds_its_pose_does_not_drop_it(robot, servos):
    robot.send_action(dict.fromkeys(ROBOT_ACTION_NAMES, 0.0) | {"ee_z.vel": -1.0})
    servos.fail_writes_of = "Goal_Position"
    with pytest.raises(WidowXBusError):
        robot.send_action(dict.fromkeys(ROBOT_ACTION_NAMES, 0.3))
    robot.disconnect()  # held, torque on
    servos.fail_writes_of = None
    held, n = arm_deg(servos), len(servos.log)
    again = WidowX(robot.config)
    again.connect()
    assert not [ins for ins in servos.log[n:] if ins.name == "Torque_Enable" and 0 in ins.values]
    assert all(ins.name in ("Profile_Velocity", "Profile_Acceleration", "Goal_Position", "Torque_Enable")
               for ins in servos.log[n:]), "no EEPROM write (it would need the torque off)"
    assert np.abs(arm_deg(servos) - held).max() <= DEG_PER_TICK + 1e-9, "switching the torque on moved nothing"
    again.disconnect()  # parks, then torque off
    assert np.abs(arm_deg(servos) - np.asarray(again.config.park_joints_deg)).max() <= again.config.settle_tolerance_deg


@pytest.mark.parametrize("settings", ["unreadable", "different"])
def test_a_held_arm_whose_motor_settings_cannot_be_kept_is_not_dropped(robot, servos, monkeypatch, settings):
    """Configuring the motors' EEPROM needs the torque off. For an arm that holds its pose (left so by a fault)
    whose settings cannot be read (a bus burst) or differ, the connect is refused in one line and the torque
    stays on; before 2026-12-22 an unreadable one was configured, and the arm fell."""
    from _fake_dynamixel import REG

    robot.send_action(dict.fromkeys(ROBOT_ACTION_NAMES, 0.0) | {"ee_z.vel": -1.0})
    servos.fail_writes_of = "Goal_Position"
    with pytest.raises(WidowXBusError):
        robot.send_action(dict.fromkeys(ROBOT_ACTION_NAMES, 0.3))
    robot.disconnect()  # held, torque on
    servos.fail_writes_of = None
    held, n = arm_deg(servos), len(servos.log)
    again = WidowX(robot.config)
    if settings == "unreadable":
        read = again.bus.read

        def failing_read(register, motor, **kw):
            if register == "Drive_Mode":
                raise ConnectionError("[fake] comm result -3001")
            return read(register, motor, **kw)

        monkeypatch.setattr(again.bus, "read", failing_read)
        why = "failed while reading the motors' settings of an arm that holds its pose"
    else:
        servos.table[IDS["elbow"]][REG["Velocity_Limit"]] = 300
        why = "settings differ from what this robot needs.*power-cycle"
    with pytest.raises(ArielError, match=why) as err:
        again.connect()
    assert "\n" not in str(err.value)
    assert not [ins for ins in servos.log[n:] if ins.name == "Torque_Enable" and 0 in ins.values], "torque stayed on"
    assert all(servos.get(i, "Torque_Enable") == 1 for i in IDS.values()) and np.allclose(arm_deg(servos), held)
    assert not again.bus.is_connected


def test_one_process_per_serial_port(robot, servos):
    from lerobot_ariel.ownership import OwnedElsewhereError

    second = WidowX(make_config("second_owner"))
    second.calibration = second.bus.calibration = robot.calibration
    n = len(servos.log)
    with pytest.raises(OwnedElsewhereError, match=f"pid {os.getpid()}.* owns the arm on /dev/null-fake"):
        second.connect()
    assert len(servos.log) == n and robot.bus.is_connected, "the second one touched nothing"
    robot.disconnect()
    second.connect()  # the port is free again
    second.disconnect()


def test_send_action_returns_the_step_executed(robot, servos):
    """What lerobot-record logs is what the arm did: a full-scale action is cut to the joint-step bound, and
    the returned action is the tool motion of the goals actually sent."""
    kin, lim = robot.controller.kinematics, robot.config.limits
    before = arm_deg(servos)
    out = robot.send_action(dict(zip(ROBOT_ACTION_NAMES, [1.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0], strict=True)))
    goal = tick_to_deg(goal_rows(servos)[0][-1, :6])
    moved = (kin.forward_kinematics(goal)[:3, 3] - kin.forward_kinematics(before)[:3, 3]) / lim.xyz_action_scale
    got = np.array([out[k] for k in ROBOT_ACTION_NAMES])
    assert np.allclose(got[:3], moved, atol=1e-6) and np.abs(got[:3]).max() < 0.9, got
    assert got[6] == -1.0


def test_a_step_from_outside_the_joint_limits_is_bounded(robot, servos):
    """From the measured pose, never from the limit it is clipped to: a shoulder 9 degrees past its soft limit is
    led back by bounded steps."""
    lim = robot.config.limits
    outside = np.degrees(robot.controller.neutral_joints())
    outside[1] = lim.joint_limits_deg["shoulder"][0] + lim.joint_margin_deg - 9.0
    servos.set_pose(outside)
    servos.log.clear()
    for _ in range(3):
        robot.send_action(dict.fromkeys(ROBOT_ACTION_NAMES, 0.0) | {"ee_x.vel": 1.0})
    goals, before = goal_rows(servos)
    step = np.abs(tick_to_deg(goals[:, :6]) - tick_to_deg(before[:, :6])).max()
    assert step <= lim.max_joint_step_deg + 1e-6, f"a {step:.1f} deg step from outside the limits"
    shoulder = tick_to_deg(goals[:, 1])
    assert np.all(np.diff(np.r_[outside[1], shoulder]) >= -1e-9), "the shoulder only moves back in"


def test_neutral_moves_stay_in_the_box_once_inside(robot, servos):
    kin, lim = robot.controller.kinematics, robot.config.limits
    base = np.asarray(lim.base_position)
    # a pose in the box whose straight joint-space line to neutral takes the tool 24 mm out of it (found by search)
    start = np.array([4.2, 41.6, 86.3, 27.1, 91.2, 82.2])
    servos.set_pose(start)
    ws = robot.controller.workspace
    assert ws.outside_m(arm_deg(servos)) == 0
    neutral = np.degrees(robot.controller.neutral_joints())
    assert max(ws.outside_m(start + f * (neutral - start)) for f in np.linspace(0, 1, 41)) > 0.02
    servos.log.clear()
    robot.move_to_neutral()
    assert np.abs(arm_deg(servos) - neutral).max() <= robot.config.settle_tolerance_deg
    goals, _ = goal_rows(servos)
    tcp = np.array([kin.forward_kinematics(q)[:3, 3] for q in tick_to_deg(goals[:, :6])]) + base
    out = np.maximum(np.asarray(lim.workspace_low) - tcp, tcp - np.asarray(lim.workspace_high)).max()
    assert out <= 1e-9, f"the move to neutral left the box by {out * 1e3:.2f} mm"


def test_an_unreachable_neutral_pose_is_one_line(servos):
    r = WidowX(make_config("far_neutral", limits=WidowXLimits(neutral_tcp=[1.5, 0.0, 0.3])))
    with pytest.raises(ArielError, match="no joint pose puts the tool at --robot.limits.neutral_tcp"):
        r.controller.neutral_joints()


def test_a_failing_camera_at_connect_leaves_nothing_on(servos):
    r = WidowX(make_config("camera_fails"))
    r.calibration = interbotix_calibration()
    r.bus.calibration = r.calibration
    servos.load_calibration(r.calibration)
    r.cameras["top"].fail_connect = True
    with pytest.raises(ConnectionError, match="camera"):
        r.connect()
    assert not r.bus.is_connected
    assert all(servos.last_value("Torque_Enable", i) == 0 for i in IDS.values()), "it was off before connect"


def run_calibration(servos: FakeServos, monkeypatch, zero_physical: dict[int, int]):
    """Answer the prompts like a person: arm at the zero pose, then each recorded joint to both ends."""
    monkeypatch.setattr("builtins.input", lambda *a: "")
    for i, tick in zero_physical.items():
        servos.physical[i] = tick
    ends = iter(["low", "high", None])

    def enter_pressed():  # the person moves the joints between reads, then presses ENTER
        end = next(ends)
        if end is None:
            return True
        for i, (lo, hi) in TICK_LIMITS.items():
            if i not in (1, 6, 8):  # full-turn joints are not recorded
                servos.physical[i] = (lo if end == "low" else hi) - servos.get(i, "Homing_Offset")
        return False

    monkeypatch.setattr("lerobot.motors.motors_bus.enter_pressed", enter_pressed)
    monkeypatch.setattr("lerobot.motors.motors_bus.move_cursor_up", lambda n: None)


def test_calibration_is_recorded_saved_and_loaded(servos, monkeypatch, capsys):
    # a factory-fresh chain whose zero pose reads a little off the half turn on every motor
    zero = {i: ZERO_TICK + 13 * (i - 5) for i in IDS.values()}
    run_calibration(servos, monkeypatch, zero)
    r = WidowX(make_config("calibration_test"))
    assert not r.calibration_fpath.exists()
    r.connect()  # no calibration file: calibrates, then configures
    fpath = Path(os.environ["HF_LEROBOT_CALIBRATION"]) / "robots" / "widowx" / "calibration_test.json"
    assert r.calibration_fpath == fpath and fpath.is_file()
    cal = r.calibration
    for name, i in IDS.items():
        assert cal[name].homing_offset == ZERO_TICK - zero[i], "the zero pose must read the half turn"
        assert cal[name].drive_mode == int(i in REVERSED)
    for name in ("waist", "forearm_roll", "wrist_rotate"):
        assert (cal[name].range_min, cal[name].range_max) == (0, 4095)
    for shadow, master in (("shoulder_shadow", "shoulder"), ("elbow_shadow", "elbow")):
        assert (cal[shadow].range_min, cal[shadow].range_max) == (cal[master].range_min, cal[master].range_max)
    assert (cal["shoulder"].range_min, cal["shoulder"].range_max) == TICK_LIMITS[2]
    assert "Gripper range" in capsys.readouterr().out
    # at the zero pose the joints read 0, whatever the (asymmetric) range's middle
    for i, tick in zero.items():
        servos.physical[i] = tick
    obs = r.get_observation()
    assert all(abs(obs[f"{j}.pos"]) < 1e-9 for j in ARM_JOINTS)
    r.disconnect()

    # a second robot with the same id loads the file, and the motors hold it: no prompt
    monkeypatch.setattr("builtins.input", lambda *a: pytest.fail("prompted although calibrated"))
    again = WidowX(make_config("calibration_test"))
    assert again.calibration == cal
    again.connect()
    assert again.is_calibrated
    again.disconnect()


def test_a_saved_calibration_is_written_to_fresh_motors(servos, monkeypatch):
    r = WidowX(make_config("rewrite_test"))
    r.calibration = interbotix_calibration()
    r._save_calibration()
    prompts = []
    monkeypatch.setattr("builtins.input", lambda *a: prompts.append(a) or "")  # ENTER: use the file
    r2 = WidowX(make_config("rewrite_test"))
    r2.connect()
    assert len(prompts) == 1 and r2.is_calibrated
    assert servos.get(7, "Drive_Mode") == 1 and servos.get(2, "Min_Position_Limit") == 819
    r2.disconnect()


def test_connect_without_calibration_then_reading_says_what_to_run(servos):
    r = WidowX(make_config("never_calibrated"))
    r.connect(calibrate=False)  # what lerobot-calibrate does before calibrate()
    with pytest.raises(ArielError, match="run lerobot-calibrate --robot.type=widowx"):
        r.get_observation()
    assert all(servos.get(i, "Torque_Enable") == 1 for i in IDS.values()), "not a bus failure: torque stays"
    r.disconnect()


# ---- move_to_neutral
@pytest.fixture
def clock(servos):
    return servos.clock


def test_move_to_neutral_in_bounded_steps(robot, servos, clock):
    servos.set_pose(np.degrees(SLEEP_POSE_RAD))
    robot.send_action(dict.fromkeys(ROBOT_ACTION_NAMES, 0.0) | {"gripper.vel": -1.0})  # closes the gripper
    servos.log.clear()
    robot.move_to_neutral()
    goals, before = goal_rows(servos)
    target = np.degrees(robot.controller.neutral_joints())
    distance = np.abs(target - np.degrees(SLEEP_POSE_RAD)).max()
    assert len(goals) >= math.ceil(distance / robot.config.limits.max_joint_step_deg)
    step = np.abs(tick_to_deg(goals[:, :6]) - tick_to_deg(before[:, :6])).max()
    assert step <= robot.config.limits.max_joint_step_deg + 1e-6
    arrived = tick_to_deg([servos.present(IDS[j]) for j in ARM_JOINTS])
    assert np.abs(arrived - target).max() <= robot.config.settle_tolerance_deg
    assert np.all(goals[:, 6] == TICK_LIMITS[9][1]), "the gripper opens on the way"
    assert robot.controller.gripper_open and robot.get_observation()["gripper_open.pos"] == 1.0


def test_move_to_neutral_names_a_stuck_joint(robot, servos, clock):
    servos.set_pose(np.degrees(SLEEP_POSE_RAD))
    servos.stuck = {IDS["elbow"]}
    start = clock.now
    with pytest.raises(ArielError, match=r"did not reach neutral .*: elbow at 88.8 deg \(neutral 29.5, its goal") as e:
        robot.move_to_neutral()
    message = str(e.value)
    assert "\n" not in message
    assert message.count("does not follow") == 1, "only the stuck joint is said not to follow its goal"
    assert clock.now - start >= robot.config.settle_timeout_s  # it waited the settle time
    assert all(servos.get(i, "Torque_Enable") == 1 for i in IDS.values()), "the torque stays on"


# ---- config and factory
def test_make_robot_from_config_returns_widowx(servos):
    from lerobot.robots.utils import make_robot_from_config

    robot = make_robot_from_config(WidowXConfig(port="/dev/null-fake", id="factory"))
    assert type(robot) is WidowX and robot.name == "widowx" and robot.config.type == "widowx"


@pytest.mark.parametrize("bad", [{"image_size": 50}, {"settle_timeout_s": 0}, {"gripper_closed_deg": 5.0},
                                 {"profile_velocity": 0}, {"gripper_pwm_limit": 900}, {"bus_retries": -1},
                                 {"park_joints_deg": [0, -120, 88, 0, 45, 0]}])  # fmt: skip
def test_config_refuses_bad_values(bad):
    with pytest.raises(ArielError):
        WidowXConfig(port="/dev/null-fake", **bad)


@pytest.mark.parametrize("limits, says", [
    ({"joint_margin_deg": -1.0}, "joint_margin_deg must be >= 0"),
    ({"joint_limits_deg": {**{j: [-100.0, 100.0] for j in ARM_JOINTS}, "elbow": [-123.0, 95.0]}},
     "elbow -123.0..95.0 is wider than the wx250s' published -123.0..92.0"),
    ({"max_joint_step_deg": 7.6}, "more than the wx250s servos follow at 24 Hz"),
])  # fmt: skip
def test_limits_are_checked_against_the_hardware_table(limits, says):
    from lerobot_ariel.robots.widowx_sim import WidowXSimConfig

    with pytest.raises(ArielError, match=says) as e:
        WidowXConfig(port="/dev/null-fake", limits=WidowXLimits(**limits))
    assert "\n" not in str(e.value)
    WidowXConfig(port="/dev/null-fake", limits=WidowXLimits(max_joint_step_deg=7.5))  # 180 deg/s at 24 Hz
    assert WidowXSimConfig().limits.max_joint_step_deg == 30.0  # the sim keeps its gym env's step


# ---- Ctrl-C and SIGTERM in the online loop: the step finishes, the arm parks, then the torque goes off
def _trial_env(robot):
    from lerobot_ariel.trial_envs import HumanSuccessLabel, RobotTrialEnv

    return RobotTrialEnv(robot, "duck_in_box", "duck_out_of_box", {}, HumanSuccessLabel(ask=lambda q: "y"),
                         prompt=lambda q: "")  # fmt: skip


@pytest.mark.parametrize("signals", [["SIGINT"], ["SIGTERM"], ["SIGINT", "SIGINT"]])
def test_a_signal_mid_trial_parks_the_arm_and_a_second_one_stops_it(robot, servos, monkeypatch, signals):
    import signal as signal_module

    from lerobot_ariel.graceful_stop import EmergencyStop, GracefulStop, StopRequested
    from lerobot_ariel.practice import rollout

    sent = []
    send = robot.send_action

    def send_and_signal(action):  # the signals arrive while the arm executes step 3 (in the middle of its I/O)
        if len(sent) == 2:
            for name in signals:
                os.kill(os.getpid(), getattr(signal_module, name))
        out = send(action)
        sent.append(out)
        return out

    monkeypatch.setattr(robot, "send_action", send_and_signal)
    env = _trial_env(robot)
    announced = []
    with GracefulStop(announce=announced.append), pytest.raises(KeyboardInterrupt) as stop:
        try:
            rollout(env, lambda obs: np.array([0.5, 0.5, -0.5, 0, 0, 0, 1.0]), env.arm_reset(), 10,
                    ["observation.state"])  # fmt: skip
        finally:
            servos.log.append("closing")  # a marker: what follows is the close
            env.close()
    close_at = servos.log.index("closing")
    offs = [i for i, ins in enumerate(servos.log) if i > close_at and ins.name == "Torque_Enable" and 0 in ins.values]
    assert offs and not robot.bus.is_connected
    if len(signals) == 1:
        assert type(stop.value) is StopRequested and len(sent) == 3, "stopped after the step that was running"
        assert announced and "parking the arm" in announced[0]
        assert np.abs(arm_deg(servos) - np.asarray(robot.config.park_joints_deg)).max() <= 2.0
        goals = [ins for ins in servos.log[close_at + 1 : offs[0]] if ins.name == "Goal_Position"]
        assert goals, "it parked before the torque went off"
    else:
        assert type(stop.value) is EmergencyStop and robot.emergency_stopped
        assert not [ins for ins in servos.log[close_at + 1 :] if getattr(ins, "name", "") == "Goal_Position"]


def test_ariel_park_parks_an_arm_a_fault_left_holding(robot, servos, monkeypatch, capsys):
    from lerobot_ariel.scripts import ariel_park as park_script

    servos.fail_reads = True
    with pytest.raises(WidowXBusError):
        robot.get_observation()
    robot.disconnect()  # held with torque on
    servos.fail_reads = False
    assert all(servos.get(i, "Torque_Enable") == 1 for i in IDS.values())
    monkeypatch.setattr("sys.argv", ["ariel-park", "--robot.type=widowx", "--robot.port=/dev/null-fake",
                                     f"--robot.id={robot.id}"])  # fmt: skip
    park_script.main()
    assert capsys.readouterr().out.strip().endswith("parked, torque off")
    assert np.abs(arm_deg(servos) - np.asarray(robot.config.park_joints_deg)).max() <= 2.0
    assert all(servos.last_value("Torque_Enable", i) == 0 for i in IDS.values())


def test_ariel_park_on_the_sim_and_a_robot_it_cannot_park():
    from _cli import assert_one_line_error, run_cli

    res = run_cli("ariel-park", "--robot.type=widowx_sim")
    assert res.returncode == 0 and res.stdout.strip() == "ariel-park: widowx_sim parked", res.stderr[-2000:]
    res = run_cli("ariel-park", "--robot.type=so100_follower", "--robot.port=/dev/null")
    assert_one_line_error(res, "ariel-park", "--robot.type must be widowx or widowx_sim")


def test_a_bus_failure_mid_run_holds_the_arm_keeps_the_trials_and_the_run_resumes(offline_images, servos, robot,
                                                                                  monkeypatch, tmp_path):  # fmt: skip
    """ariel-finetune on the arm (a person's labels): the bus dies in trial 3; the error is one line, the arm holds
    with torque on, the trials before it are on disk, and once the bus works again the run resumes from them."""
    from lerobot_ariel.online.config import FinetuneConfig
    from lerobot_ariel.online.finetune import Finetuner
    from lerobot_ariel.online.recorder import TrajectoryRecorder

    prior, policy_dir = offline_images
    robot_id = robot.id
    robot.disconnect()  # the run connects its own; the fixture's calibration file stays
    monkeypatch.setattr("builtins.input", lambda *a: "n")  # the person: no success, scene set up

    def config(resume=False):
        cfg = FinetuneConfig.build(policy_dir, "duck_in_box", tmp_path / "ft", prior_root=prior, total_trials=5,
                                   trajectory_length=4, warmup_trajectories=10, eval_episodes=0, resume=resume,
                                   dataset_flush_every=1, external_reset_every=3)  # fmt: skip
        cfg.robot = WidowXConfig(port="/dev/null-fake", id=robot_id, settle_timeout_s=0.5)
        return cfg

    ft = Finetuner(config())
    servos.log.clear()
    servos.torque_drops.clear()
    servos.packet_hook = lambda k: ft.state.trial >= 2  # dead from the third trial on
    with pytest.raises(WidowXBusError, match="holds its last goal with torque on") as err:
        try:
            ft.run(progress=False)
        finally:
            ft.close()
    assert "\n" not in str(err.value)
    assert all(servos.get(IDS[j], "Torque_Enable") == 1 for j in ARM_JOINTS) and not servos.torque_drops, "held"
    done = ft.state.trial
    assert 1 <= done < 5
    kept = list(TrajectoryRecorder(tmp_path / "ft" / "online_data", "local/x", {}, {}).trajectories(
        ["observation.state"]))  # fmt: skip
    assert len(kept) == done
    servos.packet_hook = None  # the cable is back
    resumed = Finetuner(config(resume=True))
    try:
        resumed.run(progress=False)
    finally:
        resumed.close()
    assert resumed.state.trial == 5
    assert np.abs(servos.arm_deg() - np.asarray(WidowXConfig(port="x").park_joints_deg)).max() <= 2.0
    assert all(servos.last_value("Torque_Enable", i) == 0 for i in IDS.values()), "parked, then released"


def test_the_controller_limits_a_closed_grippers_step_as_the_sim_does():
    """With --robot.limits.carry_xyz_step, widowx and widowx_sim carry an object as slowly as the gym env does
    with RobotSettings.carry_xyz_step: a full-scale step is cut to the limit's length while the gripper is closed
    or closing, not while it is open. Off by default, as in the sim."""
    assert WidowXLimits().carry_xyz_step is None
    limits = WidowXLimits(max_joint_step_deg=30.0, carry_xyz_step=0.04)
    ctl = widowx_module.ArmController(limits)
    joints = ctl.neutral_joints()

    def step(action) -> tuple[np.ndarray, bool]:
        nonlocal joints
        before = ctl.tcp_pose(joints)[0]
        cmd = ctl.command(dict(zip(ROBOT_ACTION_NAMES, action, strict=True)), joints)
        joints = cmd.joints
        return ctl.tcp_pose(joints)[0] - before, cmd.gripper_open

    open_move, is_open = step([0.5, 0.5, 0.5, 0.0, 0.0, 0.0, 1.0])
    assert is_open and np.linalg.norm(open_move) == pytest.approx(np.sqrt(3) * 0.5 * limits.xyz_action_scale, abs=1e-3)
    closing, is_open = step([-0.5, -0.5, -0.5, 0.0, 0.0, 0.0, -1.0])
    assert not is_open and np.linalg.norm(closing) == pytest.approx(0.04, abs=1e-3)
    np.testing.assert_allclose(closing / np.linalg.norm(closing), -np.ones(3) / np.sqrt(3), atol=0.02)
    held, is_open = step([0.5, -0.5, 0.5, 0.0, 0.0, 0.0, 0.0])  # the gripper holds: still closed, still limited
    assert not is_open and np.linalg.norm(held) == pytest.approx(0.04, abs=1e-3)
    unlimited = widowx_module.ArmController(WidowXLimits(max_joint_step_deg=30.0, carry_xyz_step=None))
    q = unlimited.neutral_joints()
    cmd = unlimited.command(dict(zip(ROBOT_ACTION_NAMES, [-0.5, -0.5, -0.5, 0, 0, 0, -1.0], strict=True)), q)
    assert np.linalg.norm(unlimited.tcp_pose(cmd.joints)[0] - unlimited.tcp_pose(q)[0]) > 0.055
    with pytest.raises(ArielError, match="carry_xyz_step must be a positive distance"):
        WidowXLimits(carry_xyz_step=0.0)


def test_the_controller_keeps_a_closed_grippers_tool_in_the_carrying_box_as_the_sim_does():
    """widowx and widowx_sim keep a closed gripper's tool in --robot.limits.carry_xy_low/high, the sim's
    RobotSettings box (off by default in both): x stops at the box's edge while closed, goes on while open, and from outside
    the box moves in but not farther out."""
    assert WidowXLimits().carry_xy_low is None and WidowXLimits().carry_xy_high is None, "off, as in the sim"
    sim = replace(RobotSettings(), carry_xy_low=(0.43, 0.12), carry_xy_high=(0.77, 0.38))
    limits = WidowXLimits(max_joint_step_deg=30.0, carry_xy_low=[0.43, 0.12], carry_xy_high=[0.77, 0.38])
    ctl = widowx_module.ArmController(limits)
    joints = ctl.neutral_joints()

    def step(action) -> tuple[np.ndarray, np.ndarray]:
        nonlocal joints
        before = ctl.tcp_pose(joints)[0]
        joints = ctl.command(dict(zip(ROBOT_ACTION_NAMES, action, strict=True)), joints).joints
        return before, ctl.tcp_pose(joints)[0]

    for _ in range(5):
        before, after = step([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])
    assert after[0] == pytest.approx(sim.carry_xy_high[0], abs=1e-3)
    for _ in range(3):
        before, after = step([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    assert after[0] > sim.carry_xy_high[0] + 0.03, "open: on toward the workspace's edge"
    before, after = step([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])
    assert after[0] <= before[0] + 1e-3, "closed outside the box: no farther out"
    before, after = step([-0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert after[0] == pytest.approx(before[0] - 0.5 * limits.xyz_action_scale, abs=1e-3)
    free = widowx_module.ArmController(WidowXLimits(max_joint_step_deg=30.0, carry_xy_low=None, carry_xy_high=None))
    q = free.neutral_joints()
    for _ in range(5):
        q = free.command(dict(zip(ROBOT_ACTION_NAMES, [1.0, 0, 0, 0, 0, 0, -1.0], strict=True)), q).joints
    assert free.tcp_pose(q)[0][0] > sim.carry_xy_high[0] + 0.03
    with pytest.raises(ArielError, match="carry_xy_low/carry_xy_high must both be null"):
        WidowXLimits(carry_xy_low=[0.43, 0.12])
    with pytest.raises(ArielError, match="low < high"):
        WidowXLimits(carry_xy_low=[0.5, 0.3], carry_xy_high=[0.4, 0.4])
