"""One emulated X-series servo's control table: layout, access rules and units (the firmware's view).

Written from the ROBOTIS X-series e-manual independently of the driver's own
``fetchd.drivers.dynamixel.control_table`` on purpose: if the driver had an
address or a unit wrong, sharing one table would make both ends agree on the
mistake, and the harness could never show it.

What the emulated firmware enforces, as the real one does: the EEPROM area
(addresses below 64) is writable only with torque off; read-only fields refuse
writes; a goal outside the position limits is refused with a data-limit error;
torque cannot be enabled while a hardware error is latched. Present values are
not stored: they are computed from the plant on every read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .dynamixel_protocol import ERR_ACCESS, ERR_DATA_LIMIT, ERR_DATA_RANGE, ERR_NONE, ERR_RESULT_FAIL

TABLE_SIZE = 147           # up to Present Temperature (146); indirect data is not emulated
EEPROM_END = 64            # addresses below this are EEPROM

MODEL_NUMBER = (0, 2)
FIRMWARE_VERSION = (6, 1)
ID = (7, 1)
BAUD_RATE = (8, 1)
OPERATING_MODE = (11, 1)
MOVING_THRESHOLD = (24, 4)
MAX_POSITION_LIMIT = (48, 4)
MIN_POSITION_LIMIT = (52, 4)
TORQUE_ENABLE = (64, 1)
STATUS_RETURN_LEVEL = (68, 1)
HARDWARE_ERROR_STATUS = (70, 1)
PROFILE_ACCELERATION = (108, 4)
PROFILE_VELOCITY = (112, 4)
GOAL_POSITION = (116, 4)
MOVING = (122, 1)
PRESENT_CURRENT = (126, 2)
PRESENT_VELOCITY = (128, 4)
PRESENT_POSITION = (132, 4)

#: fields the host may not write (besides the EEPROM rule): 70 and 120..146 are read-only on the
#: real servo; id and baud rate are writable there but not emulated (the bus layout is fixed)
READ_ONLY = [(0, 2), (2, 4), (6, 1), ID, BAUD_RATE, HARDWARE_ERROR_STATUS, (120, TABLE_SIZE - 120)]
#: fields computed from the plant on each read
LIVE = (MOVING, PRESENT_CURRENT, PRESENT_VELOCITY, PRESENT_POSITION)
#: writes to these tell the plant something changed
MOTION_FIELDS = (TORQUE_ENABLE, PROFILE_ACCELERATION, PROFILE_VELOCITY, GOAL_POSITION)

XM430_W350 = 1020
POSITION_MODE = 3
TICKS_PER_REV = 4096
CENTRE_TICK = 2048
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV
RAD_S_PER_VEL_UNIT = 0.229 * 2.0 * math.pi / 60.0          # 0.229 rpm
RAD_S2_PER_ACC_UNIT = 214.577 * 2.0 * math.pi / 3600.0     # 214.577 rev/min^2
AMP_PER_CURRENT_UNIT = 0.00269                              # 2.69 mA


def _overlaps(addr: int, size: int, field: tuple[int, int]) -> bool:
    return addr < field[0] + field[1] and field[0] < addr + size


@dataclass
class Measurement:
    """What the plant says right now, in SI units."""

    position: float
    velocity: float
    current: float


class ServoTable:
    """The bytes of one servo's control table, with the firmware's write rules."""

    def __init__(self, servo_id: int) -> None:
        self.mem = bytearray(TABLE_SIZE)
        self.put(MODEL_NUMBER, XM430_W350)
        self.put(FIRMWARE_VERSION, 46)
        self.put(ID, servo_id)
        self.put(BAUD_RATE, 3)
        self.put(OPERATING_MODE, POSITION_MODE)
        self.put(MOVING_THRESHOLD, 10)
        self.put(MAX_POSITION_LIMIT, TICKS_PER_REV - 1)
        self.put(MIN_POSITION_LIMIT, 0)
        self.put(STATUS_RETURN_LEVEL, 2)
        self.put(GOAL_POSITION, CENTRE_TICK)

    # -- raw access ----------------------------------------------------------------------------

    def get(self, field: tuple[int, int], signed: bool = False) -> int:
        addr, size = field
        return int.from_bytes(self.mem[addr:addr + size], "little", signed=signed)

    def put(self, field: tuple[int, int], value: int) -> None:
        addr, size = field
        self.mem[addr:addr + size] = int(value).to_bytes(size, "little", signed=value < 0)

    @property
    def torque_on(self) -> bool:
        return self.mem[TORQUE_ENABLE[0]] == 1

    @property
    def hardware_error(self) -> int:
        return self.mem[HARDWARE_ERROR_STATUS[0]]

    # -- the host's view -----------------------------------------------------------------------

    def read(self, addr: int, size: int, live: Measurement) -> tuple[int, bytes]:
        """``(error, data)`` for a READ of ``size`` bytes at ``addr``; live fields from ``live``."""
        if size < 1 or addr < 0 or addr + size > TABLE_SIZE:
            return ERR_DATA_RANGE, b""
        self._refresh(live)
        return ERR_NONE, bytes(self.mem[addr:addr + size])

    def write(self, addr: int, data: bytes) -> tuple[int, bool]:
        """Apply a WRITE; ``(error, motion_changed)``. Nothing is written unless error is 0."""
        size = len(data)
        if size < 1 or addr < 0 or addr + size > TABLE_SIZE:
            return ERR_DATA_RANGE, False
        if any(_overlaps(addr, size, f) for f in READ_ONLY):
            return ERR_ACCESS, False
        if addr < EEPROM_END and self.torque_on and not (addr == TORQUE_ENABLE[0] and size == 1):
            return ERR_ACCESS, False
        staged = bytearray(self.mem)
        staged[addr:addr + size] = data
        if _overlaps(addr, size, GOAL_POSITION):
            goal = int.from_bytes(staged[116:120], "little", signed=True)
            if not self.get(MIN_POSITION_LIMIT) <= goal <= self.get(MAX_POSITION_LIMIT):
                return ERR_DATA_LIMIT, False
        if _overlaps(addr, size, TORQUE_ENABLE):
            if staged[64] not in (0, 1):
                return ERR_DATA_RANGE, False
            if staged[64] == 1 and self.hardware_error:
                return ERR_RESULT_FAIL, False
        if _overlaps(addr, size, OPERATING_MODE) and staged[11] not in (0, 1, 3, 4, 5, 16):
            return ERR_DATA_RANGE, False
        self.mem[:] = staged
        return ERR_NONE, any(_overlaps(addr, size, f) for f in MOTION_FIELDS)

    @staticmethod
    def ticks_at(rad: float) -> int:
        return CENTRE_TICK + round(rad / RAD_PER_TICK)

    def _refresh(self, live: Measurement) -> None:
        ticks = self.ticks_at(live.position)
        vel = int(round(live.velocity / RAD_S_PER_VEL_UNIT))
        cur = max(-32768, min(32767, int(round(live.current / AMP_PER_CURRENT_UNIT))))
        self.put(PRESENT_POSITION, ticks)
        self.put(PRESENT_VELOCITY, vel)
        self.put(PRESENT_CURRENT, cur)
        self.put(MOVING, 1 if abs(vel) > self.get(MOVING_THRESHOLD) else 0)

    # -- what the plant is told ----------------------------------------------------------------

    def goal_rad(self) -> float:
        return (self.get(GOAL_POSITION, signed=True) - CENTRE_TICK) * RAD_PER_TICK

    def profile_velocity(self) -> float:
        return self.get(PROFILE_VELOCITY) * RAD_S_PER_VEL_UNIT

    def profile_acceleration(self) -> float:
        return self.get(PROFILE_ACCELERATION) * RAD_S2_PER_ACC_UNIT

    def latch_hardware_error(self, bits: int) -> None:
        """The firmware's shutdown: record the error bits and drop torque."""
        self.mem[HARDWARE_ERROR_STATUS[0]] = bits & 0xFF
        if bits:
            self.mem[TORQUE_ENABLE[0]] = 0
