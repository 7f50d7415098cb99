"""The ``[realsense]`` config section, owned by the ``realsense`` camera driver (no pyrealsense2 here)."""

from __future__ import annotations

from ...config import Field, integer, number, string, register_section

SECTION = "realsense"
FIELDS: dict[str, Field] = {
    "serial": Field("", string(True), "serial number of the camera to open (empty: the first one found)"),
    "width": Field(640, integer(160, 1920), "colour and depth width, px"),
    "height": Field(480, integer(120, 1080), "colour and depth height, px"),
    "fps": Field(15, integer(1, 90), "stream rate, frames per second"),
    "frame_timeout": Field(1.0, number(0.05, 10.0), "no frame for this long, s, is a FAULT"),
    "queue": Field(2, integer(1, 16), "frames held for the reader (the oldest is dropped when full)"),
}

register_section(SECTION, FIELDS, __name__)
