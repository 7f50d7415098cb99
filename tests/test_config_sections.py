"""Driver-owned config sections: built-in drivers bring theirs, a plug-in can add one."""

import subprocess
import sys

import pytest

from fetchd import config as fconfig
from fetchd.errors import ConfigError


def test_builtin_driver_sections_are_owned_by_their_drivers():
    assert fconfig._OWNERS["fake"] == "fetchd.drivers.fake.schema"
    assert fconfig._OWNERS["sim"] == "fetchd.sim_driver.schema"
    assert fconfig._OWNERS["can"] == "fetchd.drivers.can.schema"
    # driver sections come after the core ones, in BUILTIN_SECTIONS order
    assert list(fconfig.SCHEMA)[-5:] == ["fake", "sim", "realsense", "can", "dynamixel"]


def test_the_schema_is_complete_without_importing_pybullet():
    code = ("import sys, fetchd.config as c; assert 'sim' in c.SCHEMA and 'fake' in c.SCHEMA; "
            "assert 'pybullet' not in sys.modules, 'pybullet imported'")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_a_plugin_section_is_validated_and_a_clash_is_refused(monkeypatch):
    monkeypatch.setattr(fconfig, "SCHEMA", dict(fconfig.SCHEMA))
    monkeypatch.setattr(fconfig, "_OWNERS", dict(fconfig._OWNERS))
    fconfig.register_section("acme", {"port": fconfig.Field("/dev/ttyACM0", fconfig.abs_path, "serial port")},
                             "plug-in acme")
    assert fconfig.defaults()["acme"] == {"port": "/dev/ttyACM0"}
    with pytest.raises(ConfigError, match=r"acme.port = 'COM1': must be an absolute path"):
        fconfig.merge(fconfig.defaults(), {"acme": {"port": "COM1"}})
    with pytest.raises(ConfigError, match=r"\[acme\] of plug-in other is already defined by plug-in acme"):
        fconfig.register_section("acme", {}, "plug-in other")
    with pytest.raises(ConfigError, match="every value must be a fetchd.config.Field"):
        fconfig.register_section("bad", {"x": 1}, "plug-in bad")
