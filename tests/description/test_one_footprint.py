"""The sim's body and navigation's clearance come from one number: the description's footprint.

A description file with a wider base, named by ``robot.description``, must
widen the body pybullet simulates *and* the radius navigation inflates
obstacles by; nothing else is edited.
"""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pybullet as p
import pytest

from fetchd import config
from fetchd.description import DEFAULT
from fetchd.drivers.registry import DriverSet
from fetchd.control.map_frame import MapFrame
from fetchd.drivers.types import Pose2D
from fetchd.events import EventBus
from fetchd.navigation.navigator import Navigator
from fetchd.navigation.params import navigation_config
from fetchd.sim_driver.base import SimBase
from fetchd.sim_driver.engine import Simulation
from fetchd.sim_driver.params import SimParams
from sim.helpers import SMALL, drive, lab


def body_radius(sim) -> float:
    """The simulated body's radius, measured with horizontal rays at mid-body height from 8 sides."""
    centre = sim.robot_world()[:3, 3]
    b = sim.description.base
    z = centre[2] + b.ground_clearance + b.body_height / 2
    radii = []
    with sim.lock:
        for a in np.linspace(0.0, 2 * math.pi, 8, endpoint=False):
            start = [centre[0] + math.cos(a), centre[1] + math.sin(a), z]
            hit = p.rayTest(start, [centre[0], centre[1], z], physicsClientId=sim.cid)[0]
            assert hit[0] == sim.robot and hit[1] == -1, "the ray should hit the base link"
            radii.append(math.hypot(hit[3][0] - centre[0], hit[3][1] - centre[1]))
    return float(np.mean(radii))


def stub_navigator(cfg, description, tmp_path) -> Navigator:
    robot = SimpleNamespace(clock=None, odometry=SimpleNamespace(pose=Pose2D()), pose=Pose2D(),
                            map_frame=MapFrame())
    perception = SimpleNamespace(add_listener=lambda fn: None)
    return Navigator(cfg, robot, perception, None, EventBus(), tmp_path, description=description)


def test_default_clearance_is_the_old_radius():
    assert navigation_config()["robot_radius"] == 0.2          # exactly: 0.175 + 0.025, rounded
    assert DEFAULT.base.footprint_radius == 0.175


def test_a_wider_footprint_widens_the_sim_body_and_the_navigation_clearance(tmp_path):
    desc_file = tmp_path / "wide.toml"
    desc_file.write_text("[base]\nfootprint_radius = 0.25\n")
    cfg = config.load(overrides={"drivers": {"default": "sim"}, "sim": SMALL,
                                 "robot": {"description": str(desc_file)}})
    drivers = DriverSet(cfg)
    try:
        desc = drivers.description
        assert desc.base.footprint_radius == 0.25
        sim = drivers.providers["sim"].sim
        assert body_radius(sim) == pytest.approx(0.25, abs=0.002)
        nav = stub_navigator(cfg, desc, tmp_path)
        assert nav.cfg.robot_radius == nav.grid.cfg.robot_radius == pytest.approx(0.275)
        assert "robot_radius" not in cfg["navigation"], "the daemon's config is not edited in place"
    finally:
        drivers.close()


def test_the_same_description_in_code_moves_both(tmp_path):
    narrow = replace(DEFAULT, base=replace(DEFAULT.base, footprint_radius=0.16))
    sim = Simulation(SimParams.with_overrides(**SMALL), lab(), description=narrow)
    try:
        assert body_radius(sim) == pytest.approx(0.16, abs=0.002)
    finally:
        sim.close()
    assert navigation_config(narrow, footprint_margin=0.04)["robot_radius"] == 0.2
    assert stub_navigator(config.load(), narrow, tmp_path).cfg.robot_radius == 0.185


def test_wheels_and_odometry_follow_the_description():
    """Wheel joints sit where the description says, and odometry reads the same wheels: with
    wheels 14% larger than the default, odometry still matches the true distance driven."""
    moved = replace(DEFAULT, base=replace(DEFAULT.base, wheel_separation=0.26, wheel_radius=0.04))
    sim = Simulation(SimParams.with_overrides(**SMALL), lab(), description=moved)
    try:
        with sim.lock:
            origins = {n: p.getJointInfo(sim.robot, sim.joints[n], physicsClientId=sim.cid)[14]
                       for n in ("wheel_left_joint", "wheel_right_joint")}
        assert origins["wheel_left_joint"][1] - origins["wheel_right_joint"][1] == pytest.approx(0.26)
        base = SimBase(sim, sim.clock)
        base.open()
        start = sim.robot_pose2d()
        drive(sim.clock, base, 0.2, 0.0, 2.0)
        end = sim.robot_pose2d()
        true_dist = math.hypot(end[0] - start[0], end[1] - start[1])
        assert true_dist > 0.3
        assert base.odometry().pose.x == pytest.approx(true_dist, rel=0.03)
    finally:
        sim.close()


def test_the_old_key_is_refused_with_what_replaced_it():
    with pytest.raises(config.ConfigError, match=r"navigation\.robot_radius is no longer a setting.*"
                                                 r"footprint_margin"):
        config.load(overrides={"navigation": {"robot_radius": 0.2}})
