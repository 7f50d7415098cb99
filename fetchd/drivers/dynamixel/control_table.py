"""X-series control table addresses and units, and the conversions between them and SI.

Every number here is from the ROBOTIS X-series e-manual (XM430/XL430, Protocol
2.0); the driver reads and writes only these fields. Positions use the
position-control mode's single turn: 4096 ticks per revolution with tick 2048
as 0 rad, so a joint's range must lie inside (-pi, pi].
"""

from __future__ import annotations

import math

# (address, size in bytes)
OPERATING_MODE = (11, 1)
TORQUE_ENABLE = (64, 1)
HARDWARE_ERROR_STATUS = (70, 1)
PROFILE_ACCELERATION = (108, 4)
PROFILE_VELOCITY = (112, 4)
GOAL_POSITION = (116, 4)
MOVING = (122, 1)
PRESENT_CURRENT = (126, 2)
PRESENT_VELOCITY = (128, 4)
PRESENT_POSITION = (132, 4)

#: the block one sync read fetches each tick: Moving (122) through Present Position (132..135)
STATE_BLOCK = (MOVING[0], PRESENT_POSITION[0] + PRESENT_POSITION[1] - MOVING[0])

POSITION_CONTROL = 3           # Operating Mode value: single-turn position control

TICKS_PER_REV = 4096
CENTRE_TICK = 2048
MAX_TICK = TICKS_PER_REV - 1
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV
RAD_S_PER_VEL_UNIT = 0.229 * 2.0 * math.pi / 60.0          # Present Velocity / Profile Velocity: 0.229 rpm
RAD_S2_PER_ACC_UNIT = 214.577 * 2.0 * math.pi / 3600.0     # Profile Acceleration: 214.577 rev/min^2
AMP_PER_CURRENT_UNIT = 0.00269                              # Present Current: 2.69 mA (XM430)

#: Hardware Error Status bits and what they mean
HARDWARE_ERRORS = {0x01: "input voltage error", 0x04: "overheating", 0x08: "motor encoder error",
                   0x10: "electrical shock", 0x20: "overload"}


def rad_to_ticks(rad: float) -> int:
    """A goal position in ticks, clamped to the single-turn range 0..4095."""
    return min(MAX_TICK, max(0, CENTRE_TICK + round(rad / RAD_PER_TICK)))


def ticks_to_rad(ticks: int) -> float:
    return (ticks - CENTRE_TICK) * RAD_PER_TICK


def velocity_units(rad_s: float) -> int:
    """Profile Velocity for at most ``rad_s`` (rounded down so the limit is never exceeded; >= 1,
    because 0 would mean unlimited)."""
    return max(1, math.floor(rad_s / RAD_S_PER_VEL_UNIT + 1e-9))


def acceleration_units(rad_s2: float) -> int:
    """Profile Acceleration nearest ``rad_s2`` (>= 1: 0 would mean unlimited)."""
    return max(1, round(rad_s2 / RAD_S2_PER_ACC_UNIT))


def signed(value: int, size: int) -> int:
    """Reinterpret an unsigned ``size``-byte value from the SDK as two's complement."""
    bits = 8 * size
    return value - (1 << bits) if value & (1 << (bits - 1)) else value


def describe_hardware_error(bits: int) -> str:
    """The set bits of a Hardware Error Status as words, e.g. ``"overload (0x20)"``."""
    names = [name for bit, name in HARDWARE_ERRORS.items() if bits & bit]
    unknown = bits & ~sum(HARDWARE_ERRORS)
    if unknown:
        names.append(f"unknown bits 0x{unknown:02x}")
    return f"{', '.join(names) or 'none'} (0x{bits:02x})"
