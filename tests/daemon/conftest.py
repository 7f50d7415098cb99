"""Fixtures for the socket tests (helpers live in rpc_helpers.py so tests can import them)."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest

from rpc_helpers import RobotDouble, add_test_methods, start_server


@pytest.fixture
def sockdir():
    d = tempfile.mkdtemp(prefix="fd", dir="/tmp")
    yield Path(d)
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture
def robot():
    return RobotDouble()


@pytest.fixture
def server(robot, sockdir):
    srv = start_server(robot, str(sockdir / "s.sock"), extra=add_test_methods)
    yield srv
    srv.stop()
