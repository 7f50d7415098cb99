"""The harness's CAN wire: a python-can bus from (interface, channel, bitrate), fault-capable in-process.

Why pluggable: this kernel has no ``vcan`` (no AF_CAN at all), so the
hardware-in-the-loop harness runs the ODrive emulator and the driver on
python-can's ``virtual`` interface in one process; an emulator in another
process needs ``udp_multicast`` (python-can's ``multicast`` extra, msgpack);
a machine with SocketCAN can use a real ``vcan0``. Callers name the wire the
same way the ``[can]`` section does and get a bus or a :class:`WireError`
saying which interface could not open and why.

``virtual`` buses opened here are wrapped in :class:`FaultableBus`: every bus
on one channel shares a :class:`WireState`, so the emulator can put the whole
wire into bus-off (sends raise, nothing is received) the way a real controller
goes bus-off — a fault an in-process emulator could not otherwise inflict on
the driver's end.
"""

from __future__ import annotations

import threading
from typing import Any

import can

#: interfaces the harness knows how to open
INTERFACES = ("virtual", "udp_multicast", "socketcan")


class WireError(RuntimeError):
    """A CAN wire could not be opened (names the interface, the channel and the cause)."""


class WireState:
    """What every bus on one in-process channel shares: whether the wire is bus-off."""

    def __init__(self, channel: str) -> None:
        self.channel = channel
        self._bus_off = threading.Event()

    @property
    def bus_off(self) -> bool:
        return self._bus_off.is_set()

    def set_bus_off(self, on: bool) -> None:
        if on:
            self._bus_off.set()
        else:
            self._bus_off.clear()


_STATES: dict[str, WireState] = {}
_STATES_LOCK = threading.Lock()


def wire_state(channel: str) -> WireState:
    """The shared state of in-process channel ``channel`` (made on first use)."""
    with _STATES_LOCK:
        return _STATES.setdefault(channel, WireState(channel))


class FaultableBus(can.BusABC):
    """A python-can bus that fails like a bus-off controller while its wire is bus-off."""

    def __init__(self, inner: can.BusABC, state: WireState, **kwargs: Any) -> None:
        self.inner = inner
        self.wire = state
        self.channel_info = f"{getattr(inner, 'channel_info', 'virtual')} (fault-capable)"
        super().__init__(channel=state.channel, **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.wire.bus_off:
            raise can.CanOperationError(f"CAN controller on {self.wire.channel!r} is bus-off")
        self.inner.send(msg, timeout)

    def _recv_internal(self, timeout: float | None):
        msg = self.inner.recv(timeout)
        if msg is not None and self.wire.bus_off and not msg.is_error_frame:
            return None, False      # a bus-off controller hears nothing but its own error report
        return msg, False

    def shutdown(self) -> None:
        try:
            self.inner.shutdown()
        finally:
            super().shutdown()


def open_bus(interface: str, channel: str, bitrate: int = 500000, **kwargs: Any) -> can.BusABC:
    """A bus on the named wire, or WireError naming it and why it cannot open.

    ``virtual``: in-process, fault-capable (:class:`FaultableBus`); ``channel``
    names the wire. ``udp_multicast``: ``channel`` is the multicast group (python-can's
    default group when empty). ``socketcan``: ``channel`` is the netdev (``can0``,
    ``vcan0``); ``bitrate`` is set by the system (``ip link``), not here.
    """
    if interface not in INTERFACES:
        raise WireError(f"CAN interface {interface!r} is not one the harness opens; "
                        f"allowed: {', '.join(INTERFACES)}")
    if not isinstance(channel, str):
        raise WireError(f"CAN channel must be a string, got {channel!r}")
    try:
        if interface == "virtual":
            if not channel:
                raise WireError("a virtual CAN wire needs a channel name")
            inner = can.Bus(interface="virtual", channel=channel, **kwargs)
            return FaultableBus(inner, wire_state(channel))
        if interface == "udp_multicast":
            try:
                import msgpack  # noqa: F401  (python-can imports it lazily, failing later)
            except ImportError as exc:
                raise WireError("CAN interface 'udp_multicast' needs the msgpack package "
                                "(pip install 'python-can[multicast]')") from exc
            group = {"channel": channel} if channel else {}
            return can.Bus(interface="udp_multicast", **group, **kwargs)
        return can.Bus(interface="socketcan", channel=channel, **kwargs)
    except WireError:
        raise
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
        raise WireError(f"cannot open CAN interface {interface!r} channel {channel!r} "
                        f"({bitrate} bit/s): {exc}") from exc
