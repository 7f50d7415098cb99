"""RealSenseProvider: the ``realsense`` driver, building the camera from ``[realsense]`` config.

The one seam between the robot and the hardware-in-the-loop harness is where
the librealsense context comes from: on the robot ``rs.context()`` (the USB
cameras), in the harness a context holding the emulator's software device
(:mod:`fetchd.hil.realsense_emulator`). Everything after it -- enumeration by
serial, pipeline, config, align, the frame queue, unplug handling -- is the
same code on both.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np
import pyrealsense2 as rs

from ... import settings
from ...clock import Clock
from ...description import camera_in_base
from ...description import from_config as description_from_config
from ..interfaces import Device
from ..registry import DriverProvider
from .camera import ContextFactory, PoseSource, RealSenseCamera


def fixed_mount_pose(config: Mapping[str, Any]) -> PoseSource:
    """The camera's pose with the head at rest (pan = tilt = 0), whatever the stamp.

    Right for a camera on a fixed mount; a camera on a pan/tilt head needs the
    head's measured angles at capture (:meth:`RealSenseCamera.set_pose_source`).
    """
    pose = camera_in_base(description_from_config(config).head, 0.0, 0.0)
    pose.setflags(write=False)

    def at(stamp: float) -> np.ndarray:
        return pose

    return at


class RealSenseProvider(DriverProvider):
    """Builds :class:`RealSenseCamera` (only a camera).

    ``context_factory`` (default ``rs.context``) is called at every ``open()``;
    ``on_close`` runs when the provider closes (the harness stops its emulator there).
    """

    devices = frozenset({"camera"})

    def __init__(self, config: Mapping[str, Any], context_factory: ContextFactory | None = None,
                 on_close: Callable[[], None] | None = None) -> None:
        super().__init__(config)
        self.settings = settings.section(config.get("realsense", {}) or {}, "realsense")
        self._context_factory = context_factory or rs.context
        self._on_close = on_close
        self._pose = fixed_mount_pose(config)

    def create(self, kind: str, clock: Clock) -> Device:
        if kind not in self.devices:
            raise ValueError(f"the realsense driver has no device '{kind}'; it provides: camera")
        return RealSenseCamera(clock, self.settings, self._context_factory, self._pose)

    def close(self) -> None:
        if self._on_close is not None:
            on_close, self._on_close = self._on_close, None
            on_close()
