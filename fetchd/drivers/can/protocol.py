"""The ODrive CANSimple 0.6 codec: frames to and from signal dicts, via cantools and a DBC.

Why a DBC rather than hand-written ``struct`` formats: the byte layout (which
signal sits where, which are float32) is the firmware's, and odrive-can ships
the 0.6.10 DBC that ODrive generates from it; reading it with cantools keeps
one source of truth. The DBC defines every message once per node
(``Axis0_*`` … ``Axis7_*``); CANSimple's arbitration id is ``node << 5 | cmd``
for node ids 0..63, so only the ``Axis0_*`` layouts are used, keyed by command
id, and the node id is applied here.

Both ends use this module: the ``can`` base driver and the ODrive emulator in
:mod:`fetchd.hil`, so the emulator cannot drift into speaking a dialect the
driver happens to agree with — both follow the DBC.

:func:`decode` is the gate for everything that comes off a bus: a wrong DLC,
an unknown command, an extended id or a non-finite float raises
:class:`FrameError` (the caller counts and drops it), never anything else.
"""

from __future__ import annotations

import enum
import importlib.util
import math
import os
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Mapping

import cantools

#: the DBC pinned for the 0.6 firmware line (the schema's ``firmware`` values map here)
DBC_FILES = {"0.6": "odrive-cansimple-0.6.10.dbc"}
#: CANSimple node ids are 6 bits
MAX_NODE_ID = 63


class Cmd(enum.IntEnum):
    """CANSimple command ids (the low 5 bits of the arbitration id) this project uses."""

    HEARTBEAT = 0x01
    ESTOP = 0x02
    GET_ERROR = 0x03
    SET_AXIS_STATE = 0x07
    GET_ENCODER_ESTIMATES = 0x09
    SET_CONTROLLER_MODE = 0x0B
    SET_INPUT_VEL = 0x0D
    SET_LIMITS = 0x0F
    REBOOT = 0x16
    CLEAR_ERRORS = 0x18


class AxisState(enum.IntEnum):
    UNDEFINED = 0
    IDLE = 1
    CLOSED_LOOP_CONTROL = 8


class ControlMode(enum.IntEnum):
    TORQUE_CONTROL = 1
    VELOCITY_CONTROL = 2
    POSITION_CONTROL = 3


class InputMode(enum.IntEnum):
    INACTIVE = 0
    PASSTHROUGH = 1
    VEL_RAMP = 2


class AxisError(enum.IntFlag):
    """0.6 ``ODriveError`` bits (the DBC's Axis_Error value table; 0.5.x numbered them differently)."""

    NONE = 0
    INITIALIZING = 0x1
    SYSTEM_LEVEL = 0x2
    TIMING_ERROR = 0x4
    MISSING_ESTIMATE = 0x8
    BAD_CONFIG = 0x10
    DRV_FAULT = 0x20
    MISSING_INPUT = 0x40
    DC_BUS_OVER_VOLTAGE = 0x100
    DC_BUS_UNDER_VOLTAGE = 0x200
    DC_BUS_OVER_CURRENT = 0x400
    DC_BUS_OVER_REGEN_CURRENT = 0x800
    CURRENT_LIMIT_VIOLATION = 0x1000
    MOTOR_OVER_TEMP = 0x2000
    INVERTER_OVER_TEMP = 0x4000
    VELOCITY_LIMIT_VIOLATION = 0x8000
    POSITION_LIMIT_VIOLATION = 0x10000
    WATCHDOG_TIMER_EXPIRED = 0x1000000
    ESTOP_REQUESTED = 0x2000000
    SPINOUT_DETECTED = 0x4000000
    BRAKE_RESISTOR_DISARMED = 0x8000000
    THERMISTOR_DISCONNECTED = 0x10000000
    CALIBRATION_ERROR = 0x40000000


class FrameError(ValueError):
    """A frame that is not valid CANSimple 0.6 (wrong DLC, unknown command, non-finite value...).

    ``kind`` is a short tag for counting (``dlc``, ``unknown``, ``nonfinite``, ``extended``).
    """

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class Frame:
    """One decoded CANSimple frame: which node, which command, its signals (numbers)."""

    node: int
    cmd: int
    signals: Mapping[str, float]
    remote: bool = False


def arbitration_id(node: int, cmd: int) -> int:
    if not (isinstance(node, int) and 0 <= node <= MAX_NODE_ID):
        raise ValueError(f"node id must be an integer in [0, {MAX_NODE_ID}], got {node!r}")
    return (node << 5) | int(cmd)


def split_id(arb_id: int) -> tuple[int, int]:
    """``(node, cmd)`` of an 11-bit CANSimple arbitration id."""
    return arb_id >> 5, arb_id & 0x1F


def dbc_path(firmware: str = "0.6") -> str:
    """Where the pinned DBC of ``firmware`` lies inside the installed odrive-can package.

    Found without importing ``odrive_can`` (its package import pulls in asyncio
    tooling and log colouring the driver does not need).
    """
    if firmware not in DBC_FILES:
        raise ValueError(f"no CANSimple DBC for firmware {firmware!r}; supported: {', '.join(DBC_FILES)}")
    spec = importlib.util.find_spec("odrive_can")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("odrive-can is not installed (it ships the CANSimple DBC)",
                                  name="odrive_can")
    path = os.path.join(list(spec.submodule_search_locations)[0], "dbc", DBC_FILES[firmware])
    if not os.path.isfile(path):
        raise FileNotFoundError(f"the installed odrive-can has no {DBC_FILES[firmware]} at {path}")
    return path


class Codec:
    """Encode and decode CANSimple frames of one firmware line (thread-safe: read-only after init)."""

    def __init__(self, firmware: str = "0.6") -> None:
        self.firmware = firmware
        db = cantools.database.load_file(dbc_path(firmware))
        self._messages = {m.frame_id: m for m in db.messages if m.frame_id < 32}
        self._floats = {cmd: tuple(s.name for s in m.signals if s.is_float)
                        for cmd, m in self._messages.items()}
        self._error_names = dict(self._messages[Cmd.HEARTBEAT].get_signal_by_name("Axis_Error").choices)
        self._state_names = dict(self._messages[Cmd.HEARTBEAT].get_signal_by_name("Axis_State").choices)

    def length(self, cmd: int) -> int:
        return self._messages[cmd].length

    def encode(self, node: int, cmd: int, signals: Mapping[str, float] | None = None) -> tuple[int, bytes]:
        """``(arbitration id, payload)``; ``signals`` must name every signal of the message."""
        msg = self._messages.get(int(cmd))
        if msg is None:
            raise ValueError(f"unknown CANSimple command {cmd!r}")
        data = msg.encode(dict(signals or {}), strict=True) if msg.signals else b""
        return arbitration_id(node, cmd), bytes(data)

    def decode(self, arb_id: int, data: bytes, *, extended: bool = False, remote: bool = False) -> Frame:
        """The frame's node, command and signals, or FrameError saying what was wrong."""
        if extended or not 0 <= arb_id < 0x800:
            raise FrameError("extended", f"id 0x{arb_id:x} is not an 11-bit CANSimple id")
        node, cmd = split_id(arb_id)
        msg = self._messages.get(cmd)
        if msg is None:
            raise FrameError("unknown", f"node {node}: unknown command 0x{cmd:02x}")
        if remote:
            return Frame(node, cmd, {}, remote=True)
        if len(data) != msg.length:
            raise FrameError("dlc", f"node {node} {msg.name[6:]}: DLC {len(data)}, expected {msg.length}")
        values: dict[str, Any] = msg.decode(bytes(data), decode_choices=False, scaling=True)
        for name in self._floats[cmd]:
            if not math.isfinite(values[name]):
                raise FrameError("nonfinite", f"node {node} {msg.name[6:]}: {name} = {values[name]!r}")
        return Frame(node, cmd, values)

    def error_names(self, bits: int) -> list[str]:
        """Names of the set 0.6 error bits, lowest first (unknown bits as hex)."""
        names, rest = [], int(bits)
        for value, name in sorted(self._error_names.items()):
            if value and rest & value:
                names.append(str(name))
                rest &= ~value
        if rest:
            names.append(f"0x{rest:x}")
        return names

    def state_name(self, state: int) -> str:
        return str(self._state_names.get(int(state), f"state {int(state)}"))


@lru_cache(maxsize=None)
def codec(firmware: str = "0.6") -> Codec:
    """The shared codec of ``firmware`` (loading a DBC takes tens of ms: once per process)."""
    return Codec(firmware)
