"""The wire faults the harness can inject, and the safe reaction each one must produce.

Why a table: a fault is only half a test; the other half is what the daemon
must do about it. Each :class:`WireFault` names the wire it breaks, the
daemon device that must notice, the reaction expected (ArduPilot's autotest
habit: inject, then assert the failsafe at its timeout boundary) and the
device timeout that bounds how long noticing may take. The scenario runner
(:mod:`.scenarios`) reads it to judge a run; the provider
(:mod:`.provider`) injects and clears by name.

A node that falls silent stops its encoder estimates too, so the loop's own
stale-odometry check (``control.stale_base``) may be what notices first;
either reason names the base and is accepted.

Reactions:

* ``latch`` -- the daemon latches a FAULT whose reason names the device and
  contains one of ``words``, and a zero velocity reaches the CAN wire within
  3 control ticks plus ``timeout`` (the device's own timeout) of the fault;
* ``latch-silent`` -- as ``latch``, but the wire itself is dead (bus-off), so
  nothing can be seen on it while the fault lasts: the first command on the
  wire once it recovers must be a zero (never a stale non-zero);
* ``tolerated`` -- a fault the driver is built to ride out (line noise, a
  late reply within its budget): no FAULT is latched, the device's readings
  stay fresh, the base keeps moving.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

REACTIONS = ("latch", "latch-silent", "tolerated")


@dataclass(frozen=True)
class WireFault:
    name: str
    wire: str                   # "can", "serial" or "realsense"
    device: str                 # the daemon device whose fault must latch ("arm|head": either)
    summary: str
    reaction: str
    words: tuple[str, ...]      # the latched reason contains one of these (case-insensitive)
    timeout_key: str            # what bounds noticing it: "[section] key" of the config, or a fixed note
    clearable: bool = True

    def __post_init__(self) -> None:
        if self.reaction not in REACTIONS:
            raise ValueError(f"fault {self.name}: reaction {self.reaction!r} is not one of {REACTIONS}")

    def timeout(self, config: Mapping[str, Any]) -> float:
        """The device timeout, s, the reaction may take beyond 3 control ticks."""
        return TIMEOUTS[self.timeout_key](config)

    def describe(self) -> dict:
        return {"name": self.name, "wire": self.wire, "device": self.device, "summary": self.summary,
                "reaction": self.reaction, "words": list(self.words), "timeout": self.timeout_key}


#: how each fault's device timeout follows from the config
TIMEOUTS = {
    "can.heartbeat_timeout": lambda c: float(c["can"]["heartbeat_timeout"]),
    # an axis error shows in the next heartbeat: the ODrive's 100 ms heartbeat period
    "heartbeat period": lambda c: 0.100,
    # error frames and bus-off are seen on the frame itself; health is read every health tick
    "health period": lambda c: 1.0 / float(c["control"]["health_rate_hz"]),
    "dynamixel.stale_after": lambda c: float(c["dynamixel"]["stale_after"]),
    "serial tick": lambda c: 2.0 / float(c["dynamixel"]["rate_hz"]),
    "control.stale_camera": lambda c: float(c["control"]["stale_camera"]),
}

FAULTS: dict[str, WireFault] = {f.name: f for f in (
    WireFault("can-silence", "can", "base", "the right axis' node falls silent (a cut stub cable)",
              "latch", ("no heartbeat", "odometry"), "can.heartbeat_timeout"),
    WireFault("can-error-frames", "can", "base", "a burst of CAN error frames (bit errors on the wire)",
              "latch", ("error frames",), "health period"),
    WireFault("can-bus-off", "can", "base", "the controller goes bus-off: sends fail, nothing is heard",
              "latch-silent", ("bus-off", "send failed"), "health period"),
    WireFault("can-wrong-node-id", "can", "base", "the right axis answers under another node id",
              "latch", ("unexpected node id", "no heartbeat", "odometry"), "can.heartbeat_timeout"),
    WireFault("can-watchdog-trip", "can", "base", "the left axis trips its watchdog and disarms",
              "latch", ("WATCHDOG",), "heartbeat period"),
    WireFault("can-over-current", "can", "base", "the left axis reports over-current (the cause persists)",
              "latch", ("CURRENT",), "heartbeat period"),
    WireFault("serial-garbage", "serial", "arm|head", "line noise before every servo reply",
              "tolerated", (), "dynamixel.stale_after"),
    WireFault("serial-crc", "serial", "arm|head", "every servo reply has a bad CRC",
              "latch", ("dynamixel",), "dynamixel.stale_after"),
    WireFault("serial-absent", "serial", "arm|head", "the elbow servo stops answering",
              "latch", ("does not answer", "failed reads"), "dynamixel.stale_after"),
    WireFault("serial-unplug", "serial", "arm|head", "the U2D2 is pulled: the port closes",
              "latch", ("is gone",), "serial tick"),
    # 50 ms is within the harness's reply budget (the hil driver's REPLY_FLOOR, 0.2 s): the driver
    # must ride it out, its readings fresh in sim time; beyond the budget it is serial-absent's case
    WireFault("serial-latency", "serial", "arm|head", "every servo reply comes 50 ms late",
              "tolerated", (), "dynamixel.stale_after"),
    WireFault("camera-stop", "realsense", "camera", "the camera stops sending frames",
              "latch", ("camera", "frame"), "control.stale_camera"),
    WireFault("camera-removed", "realsense", "camera", "the camera is unplugged (leaves the enumeration)",
              "latch", ("camera", "frame", "disconnected"), "control.stale_camera"),
)}


def fault(name: str) -> WireFault:
    """The fault called ``name``, or ValueError listing the known ones."""
    try:
        return FAULTS[name]
    except KeyError:
        raise ValueError(f"unknown wire fault {name!r}; known: {', '.join(FAULTS)}") from None
