"""A WidowX 250's servo chain without hardware, for LeRobot's own Dynamixel bus code.

``FakeServos`` stands in for the DYNAMIXEL SDK objects the bus talks through (port handler, packet
handler, group sync read/write), the lowest I/O layer: LeRobot's ``DynamixelMotorsBus`` still encodes,
normalises, calibrates and checks everything as with real servos. The fake keeps a control table per id
(EEPROM writes refused while the torque is on, Present_Position = physical position + Homing_Offset,
RAM writes also executed by motors whose Secondary_ID matches, as the ROBOTIS e-manual describes) and
records every instruction with the positions the motors had when it arrived. Used by the robot's tests
(tests/test_widowx_robot.py) and its fault-injection harness (benchmarks/fault_harness.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, COMM_TX_FAIL
from lerobot.motors import MotorCalibration
from lerobot.motors.dynamixel import DynamixelMotorsBus
from lerobot.motors.dynamixel.tables import MODEL_NUMBER_TABLE, X_SERIES_CONTROL_TABLE, X_SERIES_ENCODINGS_TABLE

from lerobot_ariel.dataset_schema import ARM_JOINTS

# ---- the arm as wx250s.yaml (Interbotix) describes it, written out independently of the robot's code
IDS = {"waist": 1, "shoulder": 2, "shoulder_shadow": 3, "elbow": 4, "elbow_shadow": 5, "forearm_roll": 6,
       "wrist_angle": 7, "wrist_rotate": 8, "gripper": 9}  # fmt: skip
MODELS = {i: ("xl430-w250" if i in (8, 9) else "xm430-w350") for i in IDS.values()}
REVERSED = {3, 5, 7}  # Drive_Mode 1
SHADOW_OF = {3: 2, 5: 4}  # shadow id -> master id (Secondary_ID)
MASTER_IDS = [IDS[j] for j in ARM_JOINTS] + [IDS["gripper"]]
# Position limits in ticks (wx250s.yaml); the gripper's is a recorded closed..open range (the yaml has 0-4095)
TICK_LIMITS = {1: (0, 4095), 2: (819, 3345), 3: (819, 3345), 4: (648, 3094), 5: (648, 3094), 6: (0, 4095),
               7: (910, 3447), 8: (0, 4095), 9: (1500, 2600)}  # fmt: skip
ZERO_TICK = 2047  # what the zero pose reads after LeRobot's half-turn homing
DEG_PER_TICK = 360 / 4095  # LeRobot's DEGREES scale
SLEEP_POSE_RAD = [0.0, -1.80, 1.55, 0.0, 0.8, 0.0]  # wx250s.yaml's sleep pose (arm joints)

REG = {name: addr for name, (addr, _) in X_SERIES_CONTROL_TABLE.items()}
REG_NAME = {addr: name for name, addr in REG.items()}
REG_SIZE = {addr: size for addr, size in X_SERIES_CONTROL_TABLE.values()}
FIRST_RAM_ADDRESS = REG["Torque_Enable"]  # 64: below it the EEPROM area
ACCESS_ERROR = 7  # protocol 2.0 status error: writing EEPROM with the torque on


def to_signed(value: int, size: int, name: str = "Goal_Position") -> int:
    """A register's value as a number: two's complement for the registers that have a sign."""
    if name not in X_SERIES_ENCODINGS_TABLE:
        return value
    bits = 8 * size
    return value - (1 << bits) if value >= 1 << (bits - 1) else value


def to_unsigned(value: int, size: int) -> int:
    return value & ((1 << (8 * size)) - 1)


def deg_to_tick(deg):
    return np.round(ZERO_TICK + np.asarray(deg) / DEG_PER_TICK).astype(int)


def tick_to_deg(tick):
    return (np.asarray(tick, dtype=float) - ZERO_TICK) * DEG_PER_TICK


@dataclass
class Instruction:
    """One instruction as the motors received it: register, ids, values, and positions when it arrived."""

    name: str
    ids: tuple[int, ...]
    values: tuple[int, ...]  # signed
    present_before: tuple[int, ...]


class FakeServos:
    """The servo chain: a control table per id and the shaft positions (ticks, before Homing_Offset)."""

    def __init__(self):
        self.table = {i: {REG["Model_Number"]: MODEL_NUMBER_TABLE[MODELS[i]], REG["Max_Position_Limit"]: 4095,
                          REG["Secondary_ID"]: 255, REG["Operating_Mode"]: 3} for i in IDS.values()}  # fmt: skip
        self.physical = dict.fromkeys(IDS.values(), ZERO_TICK)
        self.log: list[Instruction] = []
        self.followers: dict[int, list[int]] = {}  # id -> ids whose Secondary_ID it is
        self.stuck: set[int] = set()  # ids whose shaft does not move
        self.fail_writes_of: str | None = None  # a register whose writes fail on the wire
        self.fail_reads = False
        self.garbled = 0  # the next this many packets, reads or writes, come back garbled (then they work)
        self.packets = 0  # packets on the wire so far (pings excluded)
        self.packet_hook = None  # packet_hook(number) -> True: that packet fails (fault injection)
        self.torque_drops: list[np.ndarray] = []  # the arm's joints (deg) each time a master's torque went 1 -> 0

    def glitch(self) -> bool:
        """Whether this packet fails on the wire (garbled, or the injected fault's)."""
        self.packets += 1
        if self.packet_hook is not None and self.packet_hook(self.packets):
            return True
        if self.garbled > 0:
            self.garbled -= 1
            return True
        return False

    def arm_deg(self) -> np.ndarray:
        return tick_to_deg(np.array([self.present(IDS[j]) for j in ARM_JOINTS]))

    # -- the control table
    def get(self, id_: int, name: str) -> int:
        addr = REG[name]
        return to_signed(self.table[id_].get(addr, 0), REG_SIZE[addr], name)

    def present(self, id_: int) -> int:
        return self.physical[id_] + self.get(id_, "Homing_Offset")

    def read(self, id_: int, addr: int) -> int:
        if addr == REG["Present_Position"]:
            return to_unsigned(self.present(id_), 4)
        return self.table[id_].get(addr, 0)

    def write(self, ids: list[int], addr: int, raw: list[int]) -> int:
        """Execute one instruction; the protocol error (0 = none)."""
        name = REG_NAME[addr]
        self.log.append(Instruction(name, tuple(ids), tuple(to_signed(v, REG_SIZE[addr], name) for v in raw),
                                    tuple(self.present(i) for i in ids)))  # fmt: skip
        eeprom = addr < FIRST_RAM_ADDRESS
        for id_, value in zip(ids, raw, strict=True):
            if eeprom and self.get(id_, "Torque_Enable"):
                return ACCESS_ERROR
            self._apply(id_, addr, value)
            if not eeprom:  # the RAM area: motors whose Secondary_ID is this id execute it too
                for follower in self.followers.get(id_, ()):
                    self._apply(follower, addr, value)
        return 0

    def _apply(self, id_: int, addr: int, value: int) -> None:
        if addr == REG["Torque_Enable"] and id_ in MASTER_IDS[:-1] and self.get(id_, "Torque_Enable") and not value:
            self.torque_drops.append(self.arm_deg())
        self.table[id_][addr] = value
        if addr == REG["Secondary_ID"]:
            self.followers = {}
            for i in IDS.values():
                self.followers.setdefault(self.get(i, "Secondary_ID"), []).append(i)
        if addr == REG["Goal_Position"] and self.get(id_, "Torque_Enable") and id_ not in self.stuck:
            self.physical[id_] = to_signed(value, 4) - self.get(id_, "Homing_Offset")  # the servo arrives

    # -- what the tests read back
    def of(self, name: str) -> list[Instruction]:
        return [ins for ins in self.log if ins.name == name]

    def last_value(self, name: str, id_: int) -> int | None:
        for ins in reversed(self.log):
            if ins.name == name and id_ in ins.ids:
                return ins.values[ins.ids.index(id_)]
        return None

    def set_pose(self, joints_deg, gripper_deg: float = 0.0) -> None:
        """Put the arm there by hand (ticks as read after homing; shadows with their masters)."""
        for joint, deg in zip([*ARM_JOINTS, "gripper"], [*joints_deg, gripper_deg], strict=True):
            self.physical[IDS[joint]] = int(deg_to_tick(deg)) - self.get(IDS[joint], "Homing_Offset")
        for shadow, master in SHADOW_OF.items():
            self.physical[shadow] = self.present(master) - self.get(shadow, "Homing_Offset")

    def load_calibration(self, calibration: dict[str, MotorCalibration]) -> None:
        for motor, cal in calibration.items():
            t = self.table[IDS[motor]]
            t[REG["Drive_Mode"]] = cal.drive_mode
            t[REG["Homing_Offset"]] = to_unsigned(cal.homing_offset, 4)
            t[REG["Min_Position_Limit"]], t[REG["Max_Position_Limit"]] = cal.range_min, cal.range_max


# ---- the DYNAMIXEL SDK objects the bus calls, over FakeServos
class FakePortHandler:
    def __init__(self):
        self.is_open, self.is_using, self.baudrate = False, False, 1_000_000

    def openPort(self):  # noqa: N802 - the SDK's names
        self.is_open = True
        return True

    def closePort(self):  # noqa: N802
        self.is_open = False

    def clearPort(self):  # noqa: N802
        pass

    def setPacketTimeoutMillis(self, ms):  # noqa: N802
        pass

    def getBaudRate(self):  # noqa: N802
        return self.baudrate

    def setBaudRate(self, baudrate):  # noqa: N802
        self.baudrate = baudrate
        return True


class FakePacketHandler:
    def __init__(self, servos: FakeServos):
        self.servos = servos

    def getTxRxResult(self, comm):  # noqa: N802
        return f"[fake] comm result {comm}"

    def getRxPacketError(self, error):  # noqa: N802
        return f"[fake] packet error {error}"

    def ping(self, port, id_):
        if id_ not in self.servos.table:
            return 0, COMM_RX_TIMEOUT, 0
        return self.servos.get(id_, "Model_Number"), COMM_SUCCESS, 0

    def _read(self, port, id_, addr):
        if self.servos.fail_reads or self.servos.glitch():
            return 0, COMM_RX_TIMEOUT, 0
        return self.servos.read(id_, addr), COMM_SUCCESS, 0

    read1ByteTxRx = read2ByteTxRx = read4ByteTxRx = _read  # noqa: N815

    def writeTxRx(self, port, id_, addr, length, data):  # noqa: N802
        if self.servos.fail_writes_of == REG_NAME[addr] or self.servos.glitch():
            return COMM_TX_FAIL, 0
        return COMM_SUCCESS, self.servos.write([id_], addr, [int.from_bytes(bytes(data), "little")])


class FakeSyncRead:
    def __init__(self, servos: FakeServos):
        self.servos, self.ids, self.start_address, self.data_length = servos, [], 0, 0

    def clearParam(self):  # noqa: N802
        self.ids = []

    def addParam(self, id_):  # noqa: N802
        self.ids.append(id_)
        return True

    def txRxPacket(self):  # noqa: N802
        return COMM_RX_TIMEOUT if self.servos.fail_reads or self.servos.glitch() else COMM_SUCCESS

    def getData(self, id_, addr, length):  # noqa: N802
        return self.servos.read(id_, addr)


class FakeSyncWrite:
    def __init__(self, servos: FakeServos):
        self.servos, self.params, self.start_address, self.data_length = servos, {}, 0, 0

    def clearParam(self):  # noqa: N802
        self.params = {}

    def addParam(self, id_, data):  # noqa: N802
        self.params[id_] = int.from_bytes(bytes(data), "little")
        return True

    def txPacket(self):  # noqa: N802
        if self.servos.fail_writes_of == REG_NAME[self.start_address] or self.servos.glitch():
            return COMM_TX_FAIL
        self.servos.write(list(self.params), self.start_address, list(self.params.values()))  # no status
        return COMM_SUCCESS


class FakeBus(DynamixelMotorsBus):
    """LeRobot's DynamixelMotorsBus, its SDK objects swapped for FakeServos."""

    def __init__(self, servos: FakeServos, port, motors, calibration=None):
        super().__init__(port, motors, calibration)
        self.port_handler = FakePortHandler()
        self.packet_handler = FakePacketHandler(servos)
        self.sync_reader = FakeSyncRead(servos)
        self.sync_writer = FakeSyncWrite(servos)


class FakeCamera:
    """640x480 RGB: a green 480x480 centre between two red bands (the centre crop keeps only green)."""

    def __init__(self):
        self.is_connected = False
        self.frame = np.zeros((480, 640, 3), np.uint8)
        self.frame[:, :, 0] = 255
        self.frame[:, 80:560] = (0, 255, 0)
        self.fail_connect = False

    def connect(self, warmup=True):
        if self.fail_connect:
            raise ConnectionError("[fake] camera not found")
        self.is_connected = True

    def read_latest(self, max_age_ms=500):
        return self.frame.copy()

    def disconnect(self):
        self.is_connected = False


class FakeClock:
    """time.monotonic/time.sleep for move_to_neutral: sleeping advances the clock, no real waiting."""

    def __init__(self):
        self.now = 1000.0

    def monotonic(self):
        return self.now

    def sleep(self, seconds):
        self.now += seconds


def interbotix_calibration() -> dict[str, MotorCalibration]:
    """The calibration of an arm assembled as Interbotix ships it: zero pose at the half turn, no homing."""
    names = {i: n for n, i in IDS.items()}
    return {names[i]: MotorCalibration(i, int(i in REVERSED), 0, *TICK_LIMITS[i]) for i in IDS.values()}
