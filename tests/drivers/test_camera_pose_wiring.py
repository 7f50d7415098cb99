"""A camera that cannot know where it looks gets its pose from the head's measured angles."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from fetchd import config as config_mod
from fetchd.description import camera_in_base
from fetchd.drivers.registry import DriverSet
from fetchd.drivers.types import HeadState


def test_wire_camera_pose_follows_the_head():
    drivers = DriverSet(config_mod.load(overrides={"drivers": {"default": "fake"}}))
    got = {}
    camera = SimpleNamespace(set_pose_source=lambda fn: got.setdefault("fn", fn))
    head = SimpleNamespace(state=lambda: HeadState(0.3, -0.5, 1.0))
    drivers.devices = {"camera": camera, "head": head}
    drivers.wire_camera_pose()
    want = camera_in_base(drivers.description.head, 0.3, -0.5)
    assert np.allclose(got["fn"](1.0), want)
    # looking down by 0.5 rad: the optical axis (z) points forward and down in the base frame
    z = want[:3, 2]
    assert z[0] > 0 and math.isclose(math.atan2(-z[2], math.hypot(z[0], z[1])), 0.5, abs_tol=1e-6)


def test_a_camera_that_knows_its_pose_is_left_alone():
    drivers = DriverSet(config_mod.load(overrides={"drivers": {"default": "fake"}}))
    drivers.wire_camera_pose()        # the fake camera has no set_pose_source: nothing to do, no error
