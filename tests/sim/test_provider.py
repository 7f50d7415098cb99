"""The sim driver through the registry and config, and the sim_truth socket method."""

from __future__ import annotations

import pytest

from fetchd import config
from fetchd.clock import ManualClock
from fetchd.drivers.registry import DriverSet
from fetchd.errors import ConfigError, DriverUnavailable
from fetchd.sim_driver.sim_clock import SimClock

from .helpers import SMALL, provider


def test_drivers_default_sim_builds_all_four_devices_on_the_sim_clock():
    cfg = config.merge(config.defaults(), {"drivers": {"default": "sim"}, "sim": SMALL})
    drivers = DriverSet(cfg)
    try:
        assert isinstance(drivers.clock, SimClock)
        drivers.open()
        base = drivers["base"]
        base.set_velocity(0.2, 0.0, drivers.clock.now() + 0.5)
        drivers.clock.sleep_until(1.0)
        assert base.odometry().pose.x > 0.05
        truth = drivers.rpc_methods()["sim_truth"]({})
        assert set(truth) >= {"robot", "objects", "held"}
        assert set(truth["robot"]) == {"x", "y", "theta"}
        assert truth["held"] is None
        assert {o["class"] for o in truth["objects"]} >= {"cup", "banana", "bowl", "bottle"}
        assert all(set(o) >= {"name", "class", "x", "y", "z"} for o in truth["objects"])
    finally:
        drivers.close()


def test_a_foreign_clock_is_refused_with_a_reason():
    p = provider()
    try:
        with pytest.raises(DriverUnavailable, match="lockstep clock"):
            p.create("base", ManualClock())
    finally:
        p.close()


def test_truth_is_json_serialisable():
    import json
    p = provider()
    try:
        p.clock()
        json.dumps(p.rpc_methods()["sim_truth"]({}))
    finally:
        p.close()


@pytest.mark.parametrize("key,value,expect", [
    ("world", "mars", "home-1"), ("seed", -1, "integer"), ("camera_rate_hz", 0, "number"),
    ("wheel_slip", 1.5, r"\[0.0, 0.9\]"), ("tag_ids", [0, -2], "integers"), ("gui", "yes", "true or false"),
])
def test_bad_sim_config_values_are_refused_naming_the_key(key, value, expect):
    with pytest.raises(ConfigError, match=rf"sim\.{key} = .*{expect}"):
        config.merge(config.defaults(), {"sim": {key: value}})


def test_a_missing_photo_package_names_the_sim_extra(monkeypatch):
    from fetchd.sim_driver import textures
    monkeypatch.setattr(textures, "_package_file", lambda package, *parts: None)
    textures._photo.cache_clear()
    p = provider()
    try:
        with pytest.raises(DriverUnavailable, match=r"fetchd\[sim\]"):
            p.clock()
    finally:
        p.close()
        monkeypatch.undo()
        textures._photo.cache_clear()


def test_describe_reports_world_and_active_faults():
    p = provider(wheel_slip=0.1, camera_latency_ms=50.0)
    assert p.describe()["faults"] == ["camera_latency_ms", "wheel_slip"]
    assert p.describe()["world"] == "home-1"
