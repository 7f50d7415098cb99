"""The ``hil`` driver: the three real drivers over emulated wires to one pybullet world.

In-process (no daemon): the registry finds it, the world moves only through
the CAN emulator (Set_Input_Vel frames logged, ground truth moving), the
serial bus moves the sim head, the camera path delivers sim frames, the
socket methods validate their params, and the shared conformance suite
passes (slow: a world per test).
"""

from __future__ import annotations

import math
import types

import pytest

from fetchd import config as config_mod
from fetchd.drivers.registry import DriverSet, load_provider_class
from fetchd.errors import CommandRejected
from fetchd.hil.faults import FAULTS
from fetchd.hil.provider import HilProvider, can_wire
from fetchd.testing.conformance import DriverConformance
from fetchd.testing.driver_rig import registered_rig

SMALL = {"sim": {"camera_width": 160, "camera_height": 120}}


@pytest.fixture(scope="module")
def drivers():
    cfg = config_mod.load(None, {"drivers": {"default": "hil"}, **SMALL})
    ds = DriverSet(cfg)
    ds.open()
    yield ds
    ds.close()


def test_the_registry_names_the_hil_provider():
    assert load_provider_class("hil") is HilProvider


def test_the_robots_can_wire_is_never_the_harness():
    s = types.SimpleNamespace
    interface, channel = can_wire(s(interface="socketcan", channel="can0"))
    assert interface == "virtual" and channel.startswith("fetchd-hil-")
    assert can_wire(s(interface="udp_multicast", channel="239.74.163.2")) == ("udp_multicast", "239.74.163.2")
    assert can_wire(s(interface="socketcan", channel="vcan0")) == ("socketcan", "vcan0")


def test_driving_moves_the_sim_base_through_the_can_emulator(drivers):
    provider, clock, base = drivers.providers["hil"], drivers.clock, drivers["base"]
    assert drivers.clock is provider.sim.clock and not clock.realtime
    before = provider.odrive.received_by_cmd[0x0D]
    x0, y0, _ = provider.truth.robot_pose()
    end = clock.now() + 1.0
    while clock.now() < end:
        base.set_velocity(0.2, 0.0, clock.now() + 0.1)
        clock.sleep_until(clock.now() + 0.02)
    base.stop()
    clock.sleep_until(clock.now() + 0.3)
    x1, y1, _ = provider.truth.robot_pose()
    moved = math.hypot(x1 - x0, y1 - y0)
    assert 0.1 < moved < 0.25, moved
    assert provider.odrive.received_by_cmd[0x0D] - before > 50, "Set_Input_Vel frames on the wire"
    assert abs(base.odometry().pose.x - moved) < 0.03 or base.odometry().pose.x > 0.1
    assert base.health().state.value == "ok", base.health()


def test_the_head_moves_the_sim_joints_over_the_serial_wire(drivers):
    head, clock, provider = drivers["head"], drivers.clock, drivers.providers["hil"]
    end = clock.now() + 2.0
    while clock.now() < end and abs(head.state().pan - 0.4) > 0.01:
        head.set_target(0.4, -0.2, clock.now() + 0.1)
        clock.sleep_until(clock.now() + 0.02)
    truth = provider.far["head"].state()
    assert abs(head.state().pan - 0.4) < 0.02 and abs(truth.pan - 0.4) < 0.02
    assert abs(truth.tilt + 0.2) < 0.02


def test_camera_frames_come_through_the_realsense_path(drivers):
    camera, clock = drivers["camera"], drivers.clock
    frame = camera.read(2.0)
    assert frame.color.shape == (120, 160, 3)
    assert abs(frame.stamp - clock.now()) < 0.5
    assert camera.intrinsics.width == 160


def test_the_socket_methods_refuse_bad_params(drivers):
    methods = drivers.rpc_methods()
    assert {"sim_truth", "hil_fault", "hil_wire"} <= set(methods)
    with pytest.raises(CommandRejected, match="name must be one of"):
        methods["hil_fault"]({"name": "can-meltdown"})
    with pytest.raises(CommandRejected, match="unknown param"):
        methods["hil_fault"]({"name": "can-silence", "when": 3})
    with pytest.raises(CommandRejected, match="is not injected"):
        methods["hil_fault"]({"action": "clear", "name": "can-silence"})
    with pytest.raises(CommandRejected, match="cmd must be"):
        methods["hil_wire"]({"cmd": "Set_Everything"})
    listed = methods["hil_fault"]({"action": "list"})
    assert {f["name"] for f in listed["faults"]} == set(FAULTS)
    wire = methods["hil_wire"]({"cmd": "Set_Input_Vel", "limit": 5})
    assert len(wire["can"]["frames"]) <= 5 and all(f["cmd"] == "SET_INPUT_VEL" for f in wire["can"]["frames"])
    assert set(wire["joints"]["driver"]) >= {"pan", "tilt", "elbow", "aperture"}


@pytest.mark.slow
class TestHilConformance(DriverConformance):
    factory = staticmethod(registered_rig("hil", overrides=SMALL))
    # the sim's physics behind the wires: the sim suite's own loosening (tests/sim) applies
    position_tol = 0.05
