"""The driver's end of the CAN wire: opening a python-can bus and sending without blocking.

Why a wrapper: python-can's ``send`` may block while the transmit queue is
full (a bus-off controller, an unplugged cable) or raise; the control loop
must never wait on the wire, and a failed send is a *health* fact, not an
exception in the loop's face. :class:`BusPort` sends with a short timeout,
serialises senders (the loop, ``stop()`` from any thread, the resend thread)
and remembers the last failure until a send succeeds again.

The bus itself comes from a zero-argument ``open_bus`` callable so the
hardware-in-the-loop harness can hand the driver its own wire
(:mod:`fetchd.hil.can_wire`); on the robot it is :func:`open_python_can`.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

import can

from ...clock import Clock
from ...errors import DriverError

#: longest a send may wait for room in the transmit queue, s (a few frame times at 500 kbit/s)
SEND_TIMEOUT = 0.002

#: a frame's own timestamp is trusted when it is at most this old, s
MAX_FRAME_AGE = 1.0

BusOpener = Callable[[], can.BusABC]


def reception_stamp(msg: can.Message, clock: Clock) -> float:
    """When ``msg`` came off the wire, on ``clock``: ``now`` less the frame's age.

    python-can stamps each frame on the host's wall clock (``time.time()``) where
    it enters the host: the kernel's receive time on SocketCAN, the sender's
    send time on a virtual wire. A thread that takes it off the queue late (a
    busy machine) then still dates it right, so odometry is stamped when the
    wheels were where it says, and an emulator does not see a frame that was on
    time as late. On a clock that is not the wall's (a manual or lockstep clock),
    or for a stamp that is missing, in the future or older than
    :data:`MAX_FRAME_AGE` (a wall-clock step), it is ``now``.
    """
    now = clock.now()
    if not clock.realtime or not msg.timestamp:
        return now
    age = time.time() - msg.timestamp
    return now - age if 0.0 <= age <= MAX_FRAME_AGE else now


def open_python_can(interface: str, channel: str, bitrate: int) -> can.BusABC:
    """``can.Bus`` for the config's interface, or DriverError naming what could not open."""
    kwargs = {} if interface in ("virtual", "udp_multicast") else {"bitrate": bitrate}
    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
        raise DriverError(f"can base: cannot open CAN interface {interface!r} channel {channel!r} "
                          f"at {bitrate} bit/s: {exc}") from exc


class BusPort:
    """Non-blocking, serialised sends on one bus, with the last failure kept for ``health()``."""

    def __init__(self, bus: can.BusABC, stamp: Callable[[], float]) -> None:
        self.bus = bus
        self._stamp = stamp
        self._lock = threading.Lock()
        self.failure: tuple[float, str] | None = None   # (stamp, text) of the newest failed send
        self.sent = 0
        self.failed = 0

    def send(self, arb_id: int, data: bytes, remote: bool = False, dlc: int | None = None) -> bool:
        """Send one standard frame; False (and ``failure`` set) if the bus refused it."""
        msg = can.Message(arbitration_id=arb_id, data=data, is_extended_id=False,
                          is_remote_frame=remote, dlc=len(data) if dlc is None else dlc)
        with self._lock:
            try:
                self.bus.send(msg, timeout=SEND_TIMEOUT)
            except (can.CanError, OSError, ValueError) as exc:
                self.failed += 1
                self.failure = (self._stamp(), f"CAN send failed: {exc}")
                return False
            self.sent += 1
            self.failure = None
            return True

    def recv(self, timeout: float) -> can.Message | None:
        """The next frame, or None after ``timeout`` s; a bus that errors reads as silence."""
        try:
            return self.bus.recv(timeout)
        except (can.CanError, OSError, ValueError) as exc:
            self.failure = (self._stamp(), f"CAN receive failed: {exc}")
            return None

    def shutdown(self) -> None:
        try:
            self.bus.shutdown()
        except Exception:   # closing must never raise (interfaces.Device.close)
            pass
