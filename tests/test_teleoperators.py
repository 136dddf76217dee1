"""The ariel_spacemouse and ariel_keyboard teleoperators, headless and without hardware.

The SpaceMouse is a fake HID device at easyhid's interface, so the real pyspacemouse opens it and parses its raw
reports (a SpaceMouse Compact: channel 1 = x, y, z and channel 2 = rx, ry, rz as little-endian int16 in HID
axes, full scale 350; channel 3 = the button bitmask). The keyboard gets its key events injected.
"""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import warnings
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import draccus
import pyspacemouse.api
import pytest
from easyhid import HIDException
from lerobot.teleoperators.config import TeleoperatorConfig
from lerobot.teleoperators.utils import TeleopEvents, make_teleoperator_from_config
from lerobot.utils.errors import DeviceNotConnectedError
from lerobot_ariel.dataset_tools.label_rewards import read_labels

import lerobot_ariel  # noqa: F401 - registers the teleoperator types
from lerobot_ariel.dataset_schema import ROBOT_ACTION_NAMES
from lerobot_ariel.teleoperators.ariel_keyboard import KEY_MAP, ArielKeyboard, ArielKeyboardConfig
from lerobot_ariel.teleoperators.ariel_keyboard import ariel_keyboard as keyboard_module
from lerobot_ariel.teleoperators.ariel_spacemouse import ArielSpaceMouse, ArielSpaceMouseConfig
from lerobot_ariel.teleoperators.ariel_spacemouse import ariel_spacemouse as spacemouse_module

FULL = 350  # pyspacemouse's axis_scale: a raw value of 350 reads 1.0


# ---- the fake SpaceMouse


def translation(x=0, y=0, z=0) -> bytes:
    return struct.pack("<Bhhh", 1, x, y, z)


def rotation(rx=0, ry=0, rz=0) -> bytes:
    return struct.pack("<Bhhh", 2, rx, ry, rz)


def buttons(*pressed: int) -> bytes:
    return bytes([3, sum(1 << b for b in pressed)])


class FakeHID:
    """easyhid.HIDDevice's interface; each read() takes the next item of ``script``: a report, None (no report
    pending now) or an exception to raise. An empty script reads as no report."""

    def __init__(self, model="SpaceMouseCompact", vid_pid=None, fail_open=False):
        spec = pyspacemouse.get_device_specs()[model]
        self.vendor_id, self.product_id = vid_pid or (spec.vendor_id, spec.product_id)
        self.path = "/dev/hidraw-fake"
        self.product_string, self.manufacturer_string = "SpaceMouse Compact", "3Dconnexion"
        self.serial_number, self.release_number = "F00D", 0x0437
        self.usage_page, self.usage, self.interface_number = 1, 8, 0
        self.script: deque = deque()
        self.is_open = self.nonblocking = False
        self.fail_open = fail_open

    def open(self):
        if self.fail_open:
            raise HIDException("Failed to open device")
        self.is_open = True

    def close(self):
        self.is_open = False

    def set_nonblocking(self, enable):
        self.nonblocking = enable

    def read(self, size=64, timeout=None):
        assert self.is_open
        item = self.script.popleft() if self.script else None
        if isinstance(item, BaseException):
            raise item
        return bytearray() if item is None else bytearray(item).ljust(size, b"\0")

    def frame(self, *reports):
        """The reports the device sends before the next action, then nothing."""
        self.script.extend([*reports, None])


def plug_in(monkeypatch, *devices, enumeration_error=None):
    class Enumeration:
        def __init__(self, vid=0, pid=0):
            if enumeration_error is not None:
                raise enumeration_error
            self.device_list = list(devices)

        def find(self, **filters):
            return list(self.device_list)

    monkeypatch.setattr(pyspacemouse.api, "Enumeration", Enumeration)


class Clock:
    t = 0.0

    def __call__(self):
        return self.t


def spacemouse(tmp_path, monkeypatch, **config):
    hid = FakeHID()
    plug_in(monkeypatch, hid)
    teleop = ArielSpaceMouse(ArielSpaceMouseConfig(labels_path=tmp_path / "labels.txt", **config))
    teleop._clock = Clock()
    teleop.connect()
    return teleop, hid


def label_lines(path):
    return [line for line in path.read_text().splitlines() if not line.startswith("#")]


def one_line_error(excinfo) -> str:
    message = str(excinfo.value)
    assert message and "\n" not in message
    return message


# ---- SpaceMouse


def test_spacemouse_replay(tmp_path, monkeypatch, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # LEGACY's axis convention would warn
        teleop, hid = spacemouse(tmp_path, monkeypatch, rotation_scale=0.5, label_hold_s=1.0)
    assert capsys.readouterr().out == ""  # pyspacemouse's "<name> found" kept off stdout
    assert teleop.is_connected and hid.is_open and hid.nonblocking is True
    assert teleop.action_features == {name: float for name in ROBOT_ACTION_NAMES}
    clock = teleop._clock

    def act(*reports, t=None):
        if t is not None:
            clock.t = t
        hid.frame(*reports)
        action = teleop.get_action()
        assert list(action) == list(ROBOT_ACTION_NAMES) and all(type(v) is float for v in action.values())
        return action

    rest = dict.fromkeys(ROBOT_ACTION_NAMES, 0.0) | {"gripper.vel": 1.0}
    assert act() == rest  # the gripper starts open

    a = act(translation(x=FULL // 2))  # half right: (0.5 - dead zone 0.1) / 0.9
    assert a["ee_x.vel"] == pytest.approx(0.4 / 0.9) and a["ee_y.vel"] == a["ee_z.vel"] == 0.0

    # several reports in one frame: the last one counts. x inside the dead zone is exactly 0; away from
    # you (HID -y) is +y, up (HID -z) is +z, and twice full scale clips to 1
    a = act(translation(x=FULL // 2), translation(x=20, y=-FULL, z=-2 * FULL))
    assert (a["ee_x.vel"], a["ee_y.vel"], a["ee_z.vel"]) == (0.0, 1.0, 1.0)
    assert act() == a  # no report: the cap is still where it was

    # rotations, scaled by 0.5; counter-clockwise from above (HID -rz) is +yaw, HID +ry is -pitch
    a = act(translation(), rotation(rx=FULL, ry=FULL // 2, rz=-FULL // 2))
    assert a["ee_x.vel"] == a["ee_y.vel"] == a["ee_z.vel"] == 0.0
    assert a["ee_roll.vel"] == pytest.approx(0.5)
    assert a["ee_pitch.vel"] == pytest.approx(-0.5 * 0.4 / 0.9)
    assert a["ee_yaw.vel"] == pytest.approx(0.5 * 0.4 / 0.9)
    assert act(rotation(rx=-30, ry=30, rz=34)) == rest  # all inside the dead zone

    # the gripper button toggles on press, also for a click that begins and ends between two actions
    assert act(buttons(0))["gripper.vel"] == -1.0
    assert act(buttons())["gripper.vel"] == -1.0
    assert act(buttons(0), buttons())["gripper.vel"] == 1.0

    # a short press of the success button labels SUCCESS, on release
    act(buttons(1), t=10.0)
    assert label_lines(teleop.labels.path) == []
    act(buttons(), t=10.3)
    assert label_lines(teleop.labels.path) == ["0 1"]
    events = teleop.get_teleop_events()
    assert events[TeleopEvents.SUCCESS] and events[TeleopEvents.TERMINATE_EPISODE]
    assert not events[TeleopEvents.FAILURE] and not events[TeleopEvents.IS_INTERVENTION]
    assert not teleop.get_teleop_events()[TeleopEvents.TERMINATE_EPISODE]  # reported once

    # holding it label_hold_s labels FAILURE while still held; the release adds nothing
    act(buttons(1), t=20.0)
    act(t=20.9)
    assert label_lines(teleop.labels.path) == ["0 1"]
    act(t=21.0)
    assert label_lines(teleop.labels.path) == ["0 1", "1 0"]
    assert teleop.get_teleop_events()[TeleopEvents.FAILURE]
    act(buttons(), t=21.5)
    # a press and a long-held release drained in one frame is a FAILURE too
    act(buttons(1), t=30.0)
    act(translation(x=FULL), buttons(), t=32.0)
    assert label_lines(teleop.labels.path) == ["0 1", "1 0", "2 0"]
    assert teleop.get_teleop_events()[TeleopEvents.IS_INTERVENTION]

    assert read_labels(teleop.labels.path) == {0: True, 1: False, 2: False}
    teleop.disconnect()
    assert not teleop.is_connected and not hid.is_open
    assert capsys.readouterr().out == ""


def test_spacemouse_signs_scale_and_bounded_drain(tmp_path, monkeypatch):
    teleop, hid = spacemouse(tmp_path, monkeypatch, dead_zone=0.0, translation_scale=0.5,
                             axis_signs=[-1, 1, 1, 1, 1, -1])  # fmt: skip
    hid.frame(translation(x=FULL), rotation(rz=-FULL))
    a = teleop.get_action()
    assert a["ee_x.vel"] == pytest.approx(-0.5) and a["ee_yaw.vel"] == pytest.approx(-1.0)

    # a flood of reports is read in bounded chunks, and the later ones arrive with the next action
    flood = spacemouse_module.MAX_REPORTS_PER_ACTION
    hid.script.extend([translation(x=FULL)] * flood + [translation(y=-FULL)])
    assert teleop.get_action()["ee_y.vel"] == 0.0
    assert teleop.get_action()["ee_y.vel"] == pytest.approx(0.5)


@pytest.mark.parametrize("error", [HIDException("Failed to read from HID device: -1"), OSError(19, "No such device")])
def test_spacemouse_lost_mid_episode_sends_nothing_more(tmp_path, monkeypatch, error):
    from lerobot.processor import make_default_processors
    from lerobot.scripts.lerobot_record import record_loop

    teleop, hid = spacemouse(tmp_path, monkeypatch)
    for x in (FULL, FULL // 2, FULL):
        hid.frame(translation(x=x))
    hid.script.append(error)
    hid.frame(translation(x=FULL))  # reports after the loss never reach the robot

    class RecordingRobot:
        name = "recording_robot"

        def __init__(self):
            self.sent = []

        def get_observation(self):
            return {}

        def send_action(self, action):
            self.sent.append(dict(action))
            return action

    robot = RecordingRobot()
    teleop_proc, robot_proc, obs_proc = make_default_processors()
    events = {"exit_early": False, "rerecord_episode": False, "stop_recording": False}
    with pytest.raises(DeviceNotConnectedError) as excinfo:
        record_loop(robot=robot, events=events, fps=200, teleop_action_processor=teleop_proc,
                    robot_action_processor=robot_proc, robot_observation_processor=obs_proc, teleop=teleop,
                    control_time_s=10)  # fmt: skip
    message = one_line_error(excinfo)
    assert message.startswith("SpaceMouse lost mid-episode") and "re-record this episode" in message
    assert [a["ee_x.vel"] for a in robot.sent] == pytest.approx([1.0, 0.4 / 0.9, 1.0])
    assert not teleop.is_connected and not hid.is_open  # lerobot-record's finally skips disconnect()
    with pytest.raises(DeviceNotConnectedError):
        teleop.get_action()
    assert len(robot.sent) == 3


@pytest.mark.parametrize(
    "setup, config, expected",
    [
        (lambda mp: plug_in(mp), {}, "no SpaceMouse found"),
        (lambda mp: plug_in(mp, FakeHID(vid_pid=(0x046D, 0xC31C))), {}, "plug it in"),  # a keyboard's HID
        (lambda mp: plug_in(mp, FakeHID()), {"device": "SpaceNavigator"}, "no SpaceMouse found"),
        (lambda mp: plug_in(mp, FakeHID()), {"device": "NoSuchMouse"}, "Unknown device"),
        (lambda mp: plug_in(mp, FakeHID(fail_open=True)), {}, "udev rule"),
        (lambda mp: plug_in(mp, enumeration_error=AttributeError("function/symbol 'hid_enumerate' not found")),
         {"device": "SpaceMouseCompact"}, "hidapi"),
        (lambda mp: plug_in(mp, enumeration_error=AttributeError("function/symbol 'hid_enumerate' not found")),
         {}, "hidapi"),
        (lambda mp: plug_in(mp), {"device_path": "/dev/no-such-hidraw"}, "device_path=/dev/no-such-hidraw"),
        (lambda mp: mp.setitem(sys.modules, "pyspacemouse", None), {},
         'pip install "lerobot_policy_ariel[spacemouse]"'),
    ],
)  # fmt: skip
def test_spacemouse_cannot_connect_says_what_to_do(tmp_path, monkeypatch, capsys, setup, config, expected):
    setup(monkeypatch)
    teleop = ArielSpaceMouse(ArielSpaceMouseConfig(labels_path=tmp_path / "labels.txt", **config))
    with pytest.raises(DeviceNotConnectedError) as excinfo:
        teleop.connect()
    assert expected in one_line_error(excinfo)
    assert not teleop.is_connected and not (tmp_path / "labels.txt").exists()
    assert capsys.readouterr().out == ""


# ---- keyboard


def keyboard(tmp_path, **config):
    teleop = ArielKeyboard(ArielKeyboardConfig(labels_path=tmp_path / "labels.txt", listener=False, **config))
    teleop.connect()
    return teleop


def press(teleop, char):
    teleop._on_press(SimpleNamespace(char=char))  # a pynput KeyCode, as far as KeyboardTeleop looks


def release(teleop, char):
    teleop._on_release(SimpleNamespace(char=char))


def test_keyboard_key_map(tmp_path):
    teleop = keyboard(tmp_path, speed=0.5)
    assert teleop.is_connected and teleop.action_features == {name: float for name in ROBOT_ACTION_NAMES}
    rest = dict.fromkeys(ROBOT_ACTION_NAMES, 0.0) | {"gripper.vel": 1.0}
    assert teleop.get_action() == rest
    expected = {"d": ("ee_x.vel", 1), "a": ("ee_x.vel", -1), "w": ("ee_y.vel", 1), "s": ("ee_y.vel", -1),
                "e": ("ee_z.vel", 1), "c": ("ee_z.vel", -1), "u": ("ee_roll.vel", 1), "o": ("ee_roll.vel", -1),
                "i": ("ee_pitch.vel", 1), "k": ("ee_pitch.vel", -1), "j": ("ee_yaw.vel", 1),
                "l": ("ee_yaw.vel", -1)}  # fmt: skip
    assert {k: (name, s) for name, keys in KEY_MAP.items() for k, s in zip(keys, (1, -1), strict=True)} == expected
    for key, (name, sign) in expected.items():
        press(teleop, key)
        assert teleop.get_action() == rest | {name: 0.5 * sign}, key
        assert teleop.get_action() == rest | {name: 0.5 * sign}, key  # held
        release(teleop, key)
        assert teleop.get_action() == rest, key
    assert set(expected).isdisjoint({"n", "r", "q"})  # lerobot-record's keys

    press(teleop, "d"), press(teleop, "w"), press(teleop, "a")
    assert teleop.get_action() == rest | {"ee_y.vel": 0.5}  # d and a cancel
    assert teleop.get_teleop_events()[TeleopEvents.IS_INTERVENTION]
    release(teleop, "d"), release(teleop, "w"), release(teleop, "a")
    # Shift between press and release must not leave the key stuck
    teleop.event_queue.put(("E", True))
    assert teleop.get_action()["ee_z.vel"] == 0.5
    release(teleop, "e")
    assert teleop.get_action() == rest


def test_keyboard_speed_clips(tmp_path):
    assert ArielKeyboardConfig(speed=3.0).speed == 3.0
    teleop = keyboard(tmp_path, speed=3.0)
    press(teleop, "s")
    assert teleop.get_action()["ee_y.vel"] == -1.0
    teleop.disconnect()


def test_keyboard_gripper_and_labels(tmp_path):
    teleop = keyboard(tmp_path, first_episode=5)
    press(teleop, "g")
    assert teleop.get_action()["gripper.vel"] == -1.0
    press(teleop, "g")  # auto-repeat of a held key: no second toggle
    release(teleop, "g")
    assert teleop.get_action()["gripper.vel"] == -1.0
    press(teleop, "g"), release(teleop, "g")
    assert teleop.get_action()["gripper.vel"] == 1.0

    press(teleop, "1"), release(teleop, "1")
    teleop.get_action()
    events = teleop.get_teleop_events()
    assert events[TeleopEvents.SUCCESS] and events[TeleopEvents.TERMINATE_EPISODE]
    press(teleop, "0"), press(teleop, "0"), release(teleop, "0")
    events = teleop.get_teleop_events()  # reads the keys itself
    assert events[TeleopEvents.FAILURE] and not events[TeleopEvents.SUCCESS]
    assert label_lines(teleop.labels.path) == ["5 1", "6 0"]
    assert read_labels(teleop.labels.path) == {5: True, 6: False}

    teleop.disconnect()
    assert not teleop.is_connected
    with pytest.raises(DeviceNotConnectedError):
        teleop.get_action()


def test_keyboard_headless_connect_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setattr(keyboard_module, "pynput_can_capture", lambda: False)
    teleop = ArielKeyboard(ArielKeyboardConfig(labels_path=tmp_path / "labels.txt"))
    with pytest.raises(DeviceNotConnectedError) as excinfo:
        teleop.connect()
    assert "no keyboard capture here (headless / Wayland)" in one_line_error(excinfo)
    assert not teleop.is_connected and not (tmp_path / "labels.txt").exists()


def test_default_labels_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    first, second = (ArielKeyboard(ArielKeyboardConfig(listener=False)) for _ in range(2))
    first.connect(), second.connect()
    assert first.labels.path.parent == second.labels.path.parent == Path("outputs/labels")
    assert first.labels.path != second.labels.path and first.labels.path.name.startswith("ariel_keyboard_")
    press(first, "1")
    first.get_action()
    assert read_labels(first.labels.path) == {0: True} and read_labels(second.labels.path) == {}


# ---- registration and CLI parsing


def test_make_teleoperator_from_config(tmp_path):
    assert isinstance(make_teleoperator_from_config(ArielSpaceMouseConfig()), ArielSpaceMouse)
    assert isinstance(make_teleoperator_from_config(ArielKeyboardConfig()), ArielKeyboard)


def test_draccus_parses_teleop_type():
    @dataclass
    class Cli:
        teleop: TeleoperatorConfig

    cfg = draccus.parse(Cli, args=["--teleop.type=ariel_spacemouse", "--teleop.dead_zone=0.2",
                                   "--teleop.axis_signs=[1,-1,1,1,1,-1]", "--teleop.labels_path=l.txt"])  # fmt: skip
    assert type(cfg.teleop) is ArielSpaceMouseConfig and cfg.teleop.type == "ariel_spacemouse"
    assert cfg.teleop.dead_zone == 0.2 and cfg.teleop.axis_signs == [1, -1, 1, 1, 1, -1]
    assert str(cfg.teleop.labels_path) == "l.txt"
    cfg = draccus.parse(Cli, args=["--teleop.type=ariel_keyboard", "--teleop.speed=0.3"])
    assert type(cfg.teleop) is ArielKeyboardConfig and cfg.teleop.speed == 0.3 and cfg.teleop.listener
    with pytest.raises(ValueError, match="dead_zone"):
        ArielSpaceMouseConfig(dead_zone=1.0)


def test_registering_on_a_headless_machine_logs_nothing():
    # Stock lerobot-train / lerobot-eval do not import LeRobot's keyboard modules; our plug-in does, and there
    # they log pynput's multi-line "no display" notice at INFO, which every run would then print.
    code = (
        "import logging; logging.basicConfig(level=logging.INFO)  # as init_logging\n"
        "import lerobot_policy_ariel\n"
        "from lerobot.teleoperators.keyboard import teleop_keyboard\n"
        "print('pynput keyboard:', teleop_keyboard.keyboard)\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    if sys.platform.startswith("linux"):  # pynput found no display, so LeRobot did log its notice
        assert "pynput keyboard: None" in res.stdout
    assert "pynput" not in res.stderr, res.stderr
