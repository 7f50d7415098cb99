"""The ``[dynamixel]`` config section, owned by the ``dynamixel`` driver (no SDK import here)."""

from __future__ import annotations

from ...config import Field, int_list, integer, number, string, register_section

SECTION = "dynamixel"
FIELDS: dict[str, Field] = {
    "port": Field("/dev/ttyUSB0", string(False), "serial port of the U2D2 (or the harness's pseudo-terminal)"),
    "baudrate": Field(1000000, integer(9600, 4500000), "bus baud rate, bit/s (must match the servos)"),
    "arm_ids": Field([1, 2, 3, 4, 5], int_list(0), "servo ids of the arm joints, base to tip, in the "
                     "order of the robot description's arm joints"),
    "gripper_id": Field(6, integer(0, 252), "servo id of the gripper"),
    "pan_id": Field(7, integer(0, 252), "servo id of the head pan"),
    "tilt_id": Field(8, integer(0, 252), "servo id of the head tilt"),
    "gripper_closed_deg": Field(-40.0, number(-180.0, 180.0), "gripper servo angle, deg, at the "
                                "description's smallest aperture (fingers closed)"),
    "gripper_open_deg": Field(40.0, number(-180.0, 180.0), "gripper servo angle, deg, at the "
                              "description's largest aperture (fingers open)"),
    "rate_hz": Field(100.0, number(5.0, 500.0), "bus I/O ticks per second: one goal sync write and "
                     "one state sync read each"),
    "accel_time": Field(0.1, number(0.01, 2.0), "time, s, a joint takes to reach its top speed from "
                        "rest: sets each servo's Profile Acceleration from its velocity limit"),
    "read_timeout": Field(0.034, number(0.002, 1.0), "a reply that has not arrived this long, s, after "
                          "its bytes could have, failed (the SDK's own budget is 0.034)"),
    "stale_after": Field(0.25, number(0.02, 5.0), "joint state older than this, s, is a FAULT"),
}

register_section(SECTION, FIELDS, __name__)
