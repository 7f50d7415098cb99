"""The harness's CAN wire: opening each interface, or a clear error; bus-off on a virtual wire.

Nothing here opens udp_multicast for real: that would send to a multicast
group off this machine's loopback, which tests must not do.
"""

from __future__ import annotations

import importlib.util

import can
import pytest

from fetchd.hil.can_wire import FaultableBus, WireError, open_bus, wire_state


def test_virtual_buses_on_one_channel_talk_and_share_bus_off(request):
    channel = f"wire-{request.node.name}"
    a, b = open_bus("virtual", channel), open_bus("virtual", channel)
    try:
        assert isinstance(a, FaultableBus)
        a.send(can.Message(arbitration_id=0x21, data=b"\x01", is_extended_id=False))
        assert b.recv(1.0).data == b"\x01"
        wire_state(channel).set_bus_off(True)
        with pytest.raises(can.CanOperationError, match="bus-off"):
            a.send(can.Message(arbitration_id=0x21, data=b"", is_extended_id=False))
        b.inner.send(can.Message(arbitration_id=0x22, data=b"", is_extended_id=False))
        b.inner.send(can.Message(arbitration_id=0x40, is_error_frame=True, data=bytes(8)))
        got = a.recv(0.2)
        assert got is not None and got.is_error_frame, "only the error report gets through bus-off"
        assert a.recv(0.0) is None
        wire_state(channel).set_bus_off(False)
        a.send(can.Message(arbitration_id=0x23, data=b"", is_extended_id=False))
        assert b.recv(1.0).arbitration_id == 0x23
    finally:
        wire_state(channel).set_bus_off(False)
        a.shutdown()
        b.shutdown()


def test_unknown_interface_names_the_allowed_ones():
    with pytest.raises(WireError, match=r"'pcan' is not one the harness opens; allowed: virtual, "
                                        r"udp_multicast, socketcan"):
        open_bus("pcan", "PCAN_USBBUS1")


def test_virtual_needs_a_channel_name():
    with pytest.raises(WireError, match="needs a channel name"):
        open_bus("virtual", "")


def test_socketcan_without_the_netdev_is_a_wire_error():
    try:
        bus = open_bus("socketcan", "fetchd-no-such-can")
    except WireError as exc:
        assert "'socketcan' channel 'fetchd-no-such-can'" in str(exc)
    else:       # a kernel with AF_CAN still has no such netdev: binding must have failed
        bus.shutdown()
        pytest.fail("opened a socketcan netdev that does not exist")


@pytest.mark.skipif(importlib.util.find_spec("msgpack") is not None,
                    reason="msgpack is installed: udp_multicast would open (not done in tests)")
def test_udp_multicast_without_msgpack_says_what_to_install():
    with pytest.raises(WireError, match=r"msgpack.*python-can\[multicast\]"):
        open_bus("udp_multicast", "")
