"""Property tests: random bytes and random JSON never crash the server, every
reply is well-formed JSON-RPC, and nothing malformed reaches the robot's drive."""

from __future__ import annotations

import json
import math
import shutil
import tempfile

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fetchd.daemon import rpc
from fetchd.daemon.client import RpcClient
from rpc_helpers import RobotDouble, add_test_methods, start_server

FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@pytest.fixture(scope="module")
def rig():
    d = tempfile.mkdtemp(prefix="fz", dir="/tmp")
    robot = RobotDouble()
    srv = start_server(robot, f"{d}/s.sock", extra=add_test_methods)
    client = RpcClient.connect(srv.address, timeout=10)
    yield srv, robot, client
    client.close()
    srv.stop()
    shutil.rmtree(d, ignore_errors=True)


def check_response(r):
    assert isinstance(r, dict) and r.get("jsonrpc") == "2.0", r
    assert "id" in r and (("result" in r) != ("error" in r)), r
    if "error" in r:
        err = r["error"]
        assert isinstance(err["code"], int) and isinstance(err["message"], str) and err["message"]


_sentinel = iter(range(10**9))


def exchange(client, line: bytes) -> list:
    """Send ``line`` then a ping; return every reply that came before the ping's."""
    marker = f"sentinel-{next(_sentinel)}"
    client.send_raw(line + b"\n" + rpc.encode({"jsonrpc": "2.0", "id": marker,
                                                "method": "ping"}))
    replies = []
    while True:
        msg = client.read_message(timeout=10)
        if isinstance(msg, dict) and "method" in msg and "id" not in msg:
            continue  # an event notification (the fuzz may have subscribed)
        if isinstance(msg, dict) and msg.get("id") == marker:
            check_response(msg)
            return replies
        if isinstance(msg, list):
            assert msg, "an empty batch reply is never sent"
            for r in msg:
                check_response(r)
        else:
            check_response(msg)
        replies.append(msg)


def assert_drive_calls_were_well_formed(robot):
    for linear, angular, duration in robot.drive_calls:
        assert isinstance(linear, float) and math.isfinite(linear)
        assert isinstance(angular, float) and math.isfinite(angular)
        assert duration is None or (isinstance(duration, float) and math.isfinite(duration)
                                    and duration > 0)


@FUZZ
@given(st.binary(max_size=400))
def test_random_bytes(rig, data):
    srv, robot, client = rig
    before = len(robot.motions)
    exchange(client, data)               # embedded newlines just make several lines
    assert len(robot.motions) == before   # random bytes never form a valid drive


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**20, 10**20)
    | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=20),
    lambda children: st.lists(children, max_size=5)
    | st.dictionaries(st.text(max_size=10), children, max_size=5),
    max_leaves=20)

METHODS = ["status", "drive", "stop", "estop", "reset_estop", "ping", "subscribe",
           "unsubscribe", "methods", "boom", "nope"]

request_like = st.fixed_dictionaries(
    {"jsonrpc": st.sampled_from(["2.0", "2.0", "2.0", "1.0", 2])},
    optional={
        "id": st.none() | st.integers() | st.text(max_size=8) | json_values,
        "method": st.sampled_from(METHODS) | json_values,
        "params": st.fixed_dictionaries({}, optional={
            "linear": json_values | st.floats(-2, 2),
            "angular": json_values | st.floats(-2, 2),
            "duration": json_values | st.floats(-1, 1),
            "reason": json_values, "kinds": json_values}) | st.lists(json_values, max_size=4)
        | json_values,
    })


@FUZZ
@given(st.one_of(json_values, request_like, st.lists(request_like, max_size=6)))
def test_random_json(rig, value):
    srv, robot, client = rig
    replies = exchange(client, json.dumps(value).encode())
    assert_drive_calls_were_well_formed(robot)
    for r in replies:
        for one in (r if isinstance(r, list) else [r]):
            if "error" in one:
                assert one["error"]["code"] in (
                    rpc.PARSE_ERROR, rpc.INVALID_REQUEST, rpc.METHOD_NOT_FOUND,
                    rpc.INVALID_PARAMS, rpc.INTERNAL_ERROR, rpc.COMMAND_REJECTED)
    assert srv.client_count >= 1
