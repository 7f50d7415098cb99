"""Which RealSense cameras are connected, and word when that changes (unplug and replug).

Why a module of its own: the camera's reader thread must learn of an unplug
at once, not a frame timeout later, and must find the camera again when it
comes back. librealsense says both through one callback per context
(``ctx.set_devices_changed_callback``), called on its own thread; this keeps
the callback's work to setting a flag and waking the reader, and answers
"is serial S there?" from ``ctx.query_devices()``, the enumeration that a
callback missed or a device that vanished without one (an emulated device)
cannot fool.
"""

from __future__ import annotations

import threading

import pyrealsense2 as rs

from ...errors import DriverError


def device_serial(device: "rs.device") -> str:
    return device.get_info(rs.camera_info.serial_number)


def device_name(device: "rs.device") -> str:
    if device.supports(rs.camera_info.name):
        return device.get_info(rs.camera_info.name)
    return "RealSense"


class DeviceWatch:
    """Enumeration plus the devices-changed callback of one librealsense context."""

    def __init__(self, ctx: "rs.context") -> None:
        self._ctx = ctx
        self._cond = threading.Condition()
        self._watched: "rs.device | None" = None
        self._removed = False
        self._changes = 0
        self._closed = False
        ctx.set_devices_changed_callback(self._on_change)

    # -- enumeration -------------------------------------------------------------------------

    def connected(self) -> dict[str, "rs.device"]:
        """The cameras there now, by serial number."""
        found: dict[str, rs.device] = {}
        for device in self._ctx.query_devices():
            try:
                found[device_serial(device)] = device
            except RuntimeError:      # unplugged while we were listing it
                continue
        return found

    def find(self, serial: str) -> "rs.device":
        """The camera with ``serial`` (the first one if empty), or DriverError naming what is there."""
        found = self.connected()
        if serial and serial in found:
            return found[serial]
        if not serial and found:
            return found[sorted(found)[0]]
        there = ", ".join(f"{s} ({device_name(d)})" for s, d in sorted(found.items())) or "none"
        wanted = f"RealSense camera with serial {serial!r} is not connected" if serial \
            else "no RealSense camera is connected"
        raise DriverError(f"{wanted}; connected cameras: {there}")

    def present(self, serial: str) -> bool:
        return serial in self.connected()

    # -- change notification -----------------------------------------------------------------

    def watch(self, device: "rs.device | None") -> None:
        """Report the removal of ``device`` from now on (None: stop watching)."""
        with self._cond:
            self._watched = device
            self._removed = False

    def take_removed(self) -> bool:
        """True once after the watched device was reported removed."""
        with self._cond:
            removed, self._removed = self._removed, False
            return removed

    @property
    def changes(self) -> int:
        """How many devices-changed callbacks have come (a counter to wait on)."""
        with self._cond:
            return self._changes

    def wait_for_change(self, since: int, timeout: float) -> bool:
        """Block until a callback newer than ``since`` came (True) or ``timeout`` s passed."""
        with self._cond:
            return self._cond.wait_for(lambda: self._changes > since or self._closed, timeout)

    def _on_change(self, info: "rs.event_information") -> None:
        # librealsense's thread: only flags, never a call back into the library that could block
        with self._cond:
            if self._closed:
                return
            if self._watched is not None:
                try:
                    if info.was_removed(self._watched):
                        self._removed = True
                except RuntimeError:
                    self._removed = True
            self._changes += 1
            self._cond.notify_all()

    def close(self) -> None:
        """Stop listening (a callback still in flight is ignored) and wake any waiter."""
        with self._cond:
            self._closed = True
            self._watched = None
            self._cond.notify_all()
        try:
            self._ctx.set_devices_changed_callback(_ignore)
        except RuntimeError:
            pass


def _ignore(info) -> None:
    return None
