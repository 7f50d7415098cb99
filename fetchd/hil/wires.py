"""The three emulated wires of a running harness: injecting and clearing faults by name, and what crossed them.

Why one object: the socket methods ``hil_fault`` and ``hil_wire`` and the
scenario runner all need the same handles -- the ODrive emulator, the
Dynamixel emulator (replaced on a replug), the RealSense emulator -- and the
same record of which fault went in when (sim time, so a scenario can measure
the reaction on the wire against it). The provider builds the emulators and
hands them here; nothing here builds or steps anything.

The serial port the driver opens is a symlink to the emulator's pty, as
udev's ``/dev/ttyDXL``-style names are on a robot: pulling the U2D2 closes
the pty, and plugging it back is a fresh emulator whose pty the link then
points to, which the driver finds by reopening the same path.
"""

from __future__ import annotations

import math
import os
import threading
from typing import Any, Callable

from ..clock import Clock
from ..drivers.can.protocol import AxisError, Cmd
from ..errors import CommandRejected
from .dynamixel_emulator import DynamixelEmulator
from .faults import FAULTS, WireFault, fault
from .odrive_emulator import HOST_COMMANDS, OVER_CURRENT, OdriveEmulator
from .realsense_emulator import RealSenseEmulator

#: the servo the serial-absent fault silences (the elbow: in the middle of the sync read)
ABSENT_JOINT = "elbow"
#: how far the wrong-node-id fault moves the right axis' id
WRONG_ID_OFFSET = 10
#: frames ``hil_wire`` returns at most
MAX_FRAMES = 2000


class HilWires:
    """Fault injection and wire records over the harness's emulators."""

    def __init__(self, clock: Clock, odrive: OdriveEmulator, nodes: tuple[int, int],
                 make_serial: Callable[[], DynamixelEmulator], port_link: str,
                 realsense: RealSenseEmulator, absent_id: int) -> None:
        self.clock = clock
        self.odrive = odrive
        self.nodes = nodes
        self._make_serial = make_serial
        self.port_link = port_link
        self.serial = make_serial()
        self._point_link()
        self.realsense = realsense
        self.absent_id = absent_id
        self._lock = threading.Lock()
        self.active: dict[str, float] = {}          # fault name -> sim time it went in
        self.history: list[dict] = []

    def _point_link(self) -> None:
        tmp = f"{self.port_link}.new"
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(self.serial.port, tmp)
        os.replace(tmp, self.port_link)

    # -- faults --------------------------------------------------------------------------------

    def inject(self, name: str) -> dict:
        f = fault(name)
        with self._lock:
            if name in self.active:
                raise CommandRejected(f"hil_fault: {name} is already injected (at t={self.active[name]:.3f})")
            left, right = self.nodes
            if name == "can-silence":
                self.odrive.silence(right)
            elif name == "can-error-frames":
                self.odrive.send_error_frames(8)
            elif name == "can-bus-off":
                self.odrive.bus_off(True)
            elif name == "can-wrong-node-id":
                self.odrive.wrong_node_id(right, (right + WRONG_ID_OFFSET) % 64)
            elif name == "can-watchdog-trip":
                self.odrive.inject_axis_error(left, AxisError.WATCHDOG_TIMER_EXPIRED)
            elif name == "can-over-current":
                self.odrive.inject_axis_error(left, OVER_CURRENT, persistent=True)
            elif name == "serial-garbage":
                self.serial.set_faults(self.serial.faults, garbage_rate=1.0)
            elif name == "serial-crc":
                self.serial.set_faults(self.serial.faults, crc_error_rate=1.0)
            elif name == "serial-absent":
                self.serial.set_faults(self.serial.faults, absent=self.serial.faults.absent | {self.absent_id})
            elif name == "serial-latency":
                self.serial.set_faults(self.serial.faults, latency=0.050)
            elif name == "serial-unplug":
                self.serial.unplug()
            elif name == "camera-stop":
                self.realsense.pause()
            elif name == "camera-removed":
                self.realsense.unplug()
            t = self.clock.now()
            self.active[name] = t
            self.history.append({"fault": name, "action": "inject", "t": t})
        return {"fault": name, "action": "inject", "t": t, "expect": f.describe()}

    def clear(self, name: str) -> dict:
        fault(name)
        with self._lock:
            if name not in self.active:
                raise CommandRejected(f"hil_fault: {name} is not injected; active: "
                                      f"{', '.join(self.active) or 'none'}")
            if name.startswith("can-"):
                self.odrive.clear_faults()
            elif name == "serial-unplug":
                self.serial = self._make_serial()       # plugged back in: a fresh bus of servos
                self._point_link()
            elif name.startswith("serial-"):
                healed = {"serial-garbage": {"garbage_rate": 0.0}, "serial-crc": {"crc_error_rate": 0.0},
                          "serial-latency": {"latency": 0.0},
                          "serial-absent": {"absent": self.serial.faults.absent - {self.absent_id}}}[name]
                self.serial.set_faults(self.serial.faults, **healed)
            elif name == "camera-stop":
                self.realsense.resume()
            elif name == "camera-removed":
                self.realsense.replug()
            del self.active[name]
            t = self.clock.now()
            self.history.append({"fault": name, "action": "clear", "t": t})
        return {"fault": name, "action": "clear", "t": t}

    def rpc_fault(self, params: dict | None = None) -> dict:
        """``hil_fault {action: inject|clear|list, name}``."""
        params = dict(params or {})
        action = params.pop("action", "inject")
        name = params.pop("name", None)
        if params:
            raise CommandRejected(f"hil_fault: unknown param(s) {', '.join(map(repr, params))}; "
                                  f"allowed: action, name")
        if action == "list":
            return {"faults": [f.describe() for f in FAULTS.values()], "active": dict(self.active)}
        if action not in ("inject", "clear"):
            raise CommandRejected(f"hil_fault: action must be inject, clear or list, got {action!r}")
        if not isinstance(name, str) or name not in FAULTS:
            raise CommandRejected(f"hil_fault: name must be one of {', '.join(FAULTS)}, got {name!r}")
        return self.inject(name) if action == "inject" else self.clear(name)

    # -- records -------------------------------------------------------------------------------

    def rpc_wire(self, params: dict | None = None) -> dict:
        """``hil_wire {since, cmd, limit}``: host frames the ODrive emulator took since sim time
        ``since`` (of one CANSimple command, e.g. ``Set_Input_Vel``), and every wire's counters."""
        params = dict(params or {})
        since = params.pop("since", -math.inf)
        cmd = params.pop("cmd", None)
        limit = params.pop("limit", MAX_FRAMES)
        if params:
            raise CommandRejected(f"hil_wire: unknown param(s) {', '.join(map(repr, params))}; "
                                  f"allowed: since, cmd, limit")
        if isinstance(since, bool) or not isinstance(since, (int, float)) or math.isnan(since):
            raise CommandRejected(f"hil_wire: since must be a sim time in seconds, got {since!r}")
        if not (isinstance(limit, int) and not isinstance(limit, bool) and 1 <= limit <= MAX_FRAMES):
            raise CommandRejected(f"hil_wire: limit must be an integer 1..{MAX_FRAMES}, got {limit!r}")
        want = None
        if cmd is not None:
            names = {c.name.lower(): c for c in Cmd}
            want = names.get(str(cmd).lower())
            if want is None:
                raise CommandRejected(f"hil_wire: cmd must be a CANSimple command name "
                                      f"({', '.join(c.name for c in Cmd)}), got {cmd!r}")
        cmds = [want] if want is not None else list(HOST_COMMANDS)
        frames = sorted((r for c in cmds for r in self.odrive.frames(c) if r.stamp >= since),
                        key=lambda r: r.stamp)
        return {
            "t": self.clock.now(),
            "faults": {"active": dict(self.active), "history": list(self.history)},
            "can": {"frames": [{"t": r.stamp, "node": r.node, "cmd": Cmd(r.cmd).name,
                                "signals": r.signals} for r in frames[-limit:]],
                    "received_by_cmd": {Cmd(k).name: v for k, v in self.odrive.received_by_cmd.items()},
                    "dropped": dict(self.odrive.dropped), "sent": self.odrive.sent},
            "serial": {"port": self.port_link, "pty": self.serial.port, **vars(self.serial.stats),
                       "faults": _faults_dict(self.serial.faults)},
            "realsense": {"serial": self.realsense.serial, "injected": self.realsense.injected,
                          "plugged": self.realsense.plugged},
        }

    def close(self) -> None:
        self.serial.close()
        try:
            os.unlink(self.port_link)
        except OSError:
            pass


def _faults_dict(f) -> dict[str, Any]:
    return {"garbage_rate": f.garbage_rate, "crc_error_rate": f.crc_error_rate,
            "absent": sorted(f.absent), "latency": f.latency}


__all__ = ["HilWires", "WireFault"]
