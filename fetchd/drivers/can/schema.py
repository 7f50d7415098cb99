"""The ``[can]`` config section, owned by the ``can`` base driver (no python-can import here)."""

from __future__ import annotations

from ...config import Field, integer, number, one_of, string, register_section

#: ODrive firmware lines whose CANSimple dialect the driver speaks (the DBC it loads)
FIRMWARE = ("0.6",)


def sign(v) -> str | None:
    """A wheel's sense: exactly +1 or -1 (0 would drive nothing and make odometry lie)."""
    if isinstance(v, bool) or v not in (1, -1):
        return "must be 1 or -1"
    return None


SECTION = "can"
FIELDS: dict[str, Field] = {
    "interface": Field("socketcan", string(False), "python-can interface: socketcan on the robot; "
                       "virtual or udp_multicast for the hardware-in-the-loop harness"),
    "channel": Field("can0", string(False), "python-can channel (socketcan: the netdev, e.g. can0)"),
    "bitrate": Field(500000, integer(10000, 1000000), "bus bitrate, bit/s (must match the ODrives)"),
    "left_node": Field(0, integer(0, 63), "CANSimple node id of the left wheel's axis"),
    "right_node": Field(1, integer(0, 63), "CANSimple node id of the right wheel's axis"),
    "left_sign": Field(1, sign, "+1 or -1: the left axis turns forward for positive velocity"),
    "right_sign": Field(-1, sign, "+1 or -1: the right axis (mirror-mounted) turns forward for positive velocity"),
    "firmware": Field("0.6", one_of(*FIRMWARE), "ODrive firmware line the CANSimple messages follow"),
    # CANSimple 0.6 cannot set the ODrive's watchdog (see fetchd.drivers.can.base): this is the value
    # configured on the ODrive (axis.config.watchdog_timeout); the driver resends setpoints 5x as often
    "watchdog_timeout": Field(0.5, number(0.05, 5.0), "the ODrive's own watchdog, s: it idles the axis when "
                              "no setpoint arrives for this long (so the wheels stop if fetchd dies)"),
    "heartbeat_timeout": Field(0.3, number(0.02, 5.0), "silence from a node for this long, s, is a FAULT"),
}

register_section(SECTION, FIELDS, __name__)
