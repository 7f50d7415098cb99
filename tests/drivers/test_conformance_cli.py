"""``python -m fetchd.testing.conformance DRIVER``: a pass is exit 0, a failing check or a driver
that cannot load is not, as a CI job or the hardware-in-the-loop harness needs."""

from __future__ import annotations

import subprocess
import sys

import pytest

from fetchd.config import parse_override

#: two checks are enough to show the runner works; the whole suite runs in test_fake_conformance
FEW = ["-k", "base_drives_one_metre or test_health_ok_when_healthy"]


def conformance(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fetchd.testing.conformance", *args],
                          capture_output=True, text=True, timeout=120, cwd=cwd)


def test_the_fake_driver_passes_and_each_check_is_reported(tmp_path):
    run = conformance("fake", *FEW, cwd=tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "fetchd driver under test: fake" in run.stdout
    assert "TestRegisteredDriver::test_base_drives_one_metre_straight PASSED" in run.stdout
    assert "5 passed" in run.stdout


def test_a_failing_check_fails_the_run(tmp_path):
    """A base that ignores its commands (the fake's 'stuck' fault) must not pass."""
    run = conformance("fake", "--set", "fake.faults_enabled=true", "--set", "fake.base_fault=stuck",
                      *FEW, cwd=tmp_path)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "test_base_drives_one_metre_straight FAILED" in run.stdout


@pytest.mark.parametrize("args,message", [
    (["warp_drive"], "unknown driver 'warp_drive'; known drivers: can, dynamixel, fake, hil, realsense, sim"),
    (["fake", "--set", "fake.no_such_key=1"], "unknown key 'fake.no_such_key'"),
    (["fake", "--set", "nonsense"], "expected SECTION.KEY=VALUE"),
])
def test_a_driver_that_cannot_load_is_one_clear_error(tmp_path, args, message):
    run = conformance(*args, cwd=tmp_path)
    assert run.returncode == 4, run.stdout + run.stderr
    assert message in run.stdout + run.stderr
    assert "passed" not in run.stdout


def test_overrides_are_toml_values_or_bare_words():
    assert parse_override("sim.camera_width=160") == {"sim": {"camera_width": 160}}
    assert parse_override("fake.faults_enabled = true") == {"fake": {"faults_enabled": True}}
    assert parse_override("sim.world=random") == {"sim": {"world": "random"}}
    assert parse_override('sim.world="home-1"') == {"sim": {"world": "home-1"}}
    with pytest.raises(ValueError, match="SECTION.KEY=VALUE"):
        parse_override("camera_width=160")
