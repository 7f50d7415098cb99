"""The localiser's contract: keyframe spacing, odometry-only fallbacks, the off switch, thread-safe reads."""

import math
import threading

import numpy as np
import pytest

from fetchd.drivers.types import Pose2D
from fetchd.errors import ConfigError
from fetchd.localisation.localiser import Localiser
from fetchd.localisation.se2 import IDENTITY, compose

from .synthetic import furnished_room, pose_error, scan

ROOM = furnished_room()


class Ticker:
    """An injected timer: each call moves 2 ms on, so reported times are exact."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        self.t += 0.002
        return self.t


def view(pose: Pose2D, seed: int = 0) -> np.ndarray:
    return scan(ROOM, pose, 70.0, 160, rng=np.random.default_rng(seed))


def test_the_first_update_is_keyframe_zero_at_the_odometry_pose():
    loc = Localiser({}, Pose2D(1.0, 1.0, 0.2))
    start = Pose2D(1.0, 1.0, 0.2)
    u = loc.update(start, view(start), 0.0)
    assert u.keyframe is not None and u.keyframe.id == 0 and u.match is None and not u.loop_closed
    assert u.pose == start and pose_error(loc.correction, IDENTITY)[0] < 1e-9 and loc.generation == 0
    assert loc.start_odom == start


def test_small_moves_make_no_keyframe_and_return_to_map_of_odometry():
    loc = Localiser({}, Pose2D())
    loc.update(Pose2D(), view(Pose2D()), 0.0)
    for k, pose in enumerate([Pose2D(0.1, 0.0, 0.0), Pose2D(0.2, 0.02, math.radians(10.0))], start=1):
        u = loc.update(pose, view(pose), k * 0.2)
        assert u.keyframe is None and u.match is None
        assert u.pose == loc.to_map(pose)
    assert len(loc.keyframes) == 1


@pytest.mark.parametrize("moved", [Pose2D(0.26, 0.0, 0.0), Pose2D(0.0, 0.0, math.radians(16.0))],
                         ids=["driven", "turned"])
def test_driving_or_turning_far_enough_makes_a_keyframe_that_is_matched(moved):
    loc = Localiser({}, Pose2D(1.0, 1.0, 0.3))
    start = Pose2D(1.0, 1.0, 0.3)
    loc.update(start, view(start), 0.0)
    truth = compose(start, moved)
    u = loc.update(truth, view(truth, seed=1), 0.2)
    assert u.keyframe is not None and u.keyframe.id == 1 and u.match is not None
    assert pose_error(u.pose, truth)[0] < 0.03


def test_a_match_corrects_odometry_that_read_long():
    """The robot drove 0.30 m but odometry says 0.36 m: the matched keyframe lands near the truth."""
    start = Pose2D(1.5, 1.0, 0.3)
    truth = compose(start, Pose2D(0.30, 0.0, 0.0))
    odom = compose(start, Pose2D(0.36, 0.0, math.radians(1.0)))
    loc = Localiser({}, start)
    loc.update(start, view(start), 0.0)
    u = loc.update(odom, view(truth, seed=1), 0.2)
    assert u.match is not None and (u.match.ok or u.match.partial), u.match.reason
    assert pose_error(u.match.pose, truth)[0] < 0.015
    # the graph fuses the match with the odometry edge: most of the error is gone
    assert pose_error(u.pose, truth)[0] < 0.5 * pose_error(odom, truth)[0]
    # and the correction carries over to the next odometry poses
    assert pose_error(loc.to_map(odom), u.pose)[0] < 1e-9


def test_nothing_in_view_means_odometry_only():
    loc = Localiser({}, Pose2D())
    empty = np.zeros((0, 2))
    poses = [Pose2D(0.3 * k, 0.0, 0.0) for k in range(4)]
    for k, pose in enumerate(poses):
        u = loc.update(pose, empty, k * 0.2)
        assert u.keyframe is not None and u.match is None
        assert pose_error(u.pose, pose)[0] < 1e-6
    st = loc.stats()
    assert st["keyframes"] == 4 and st["unmatched"] == 3 and st["matches_ok"] == 0


def test_a_few_points_are_not_matched():
    loc = Localiser({"min_points": 20}, Pose2D())
    loc.update(Pose2D(), view(Pose2D()), 0.0)
    u = loc.update(Pose2D(0.3, 0.0, 0.0), view(Pose2D(0.3, 0.0, 0.0))[:5], 0.2)
    assert u.keyframe is not None and u.match is None and loc.stats()["unmatched"] == 1


def test_disabled_is_odometry_only():
    loc = Localiser({"enabled": False}, Pose2D())
    for k in range(5):
        pose = Pose2D(0.3 * k, 0.1 * k, 0.2 * k)
        u = loc.update(pose, view(pose), k * 0.2)
        assert u.pose == pose and u.keyframe is None and u.match is None
        assert loc.to_map(pose) == pose
    assert loc.keyframes == [] and loc.correction == IDENTITY and not loc.stats()["enabled"]


def test_update_reports_its_time_from_the_injected_timer():
    loc = Localiser({}, Pose2D(), timer=Ticker())
    u = loc.update(Pose2D(), view(Pose2D()), 0.0)
    assert u.ms == pytest.approx(2.0)
    assert loc.stats()["ms_per_keyframe"]["max"] == pytest.approx(2.0)


@pytest.mark.parametrize("call, message", [
    (lambda loc: loc.update(Pose2D(math.nan, 0.0, 0.0), np.zeros((0, 2)), 0.0), "odom must be finite"),
    (lambda loc: loc.update(Pose2D(), np.zeros((5, 3)), 0.0), r"must be an \(N, 2\) array"),
    (lambda loc: loc.update(Pose2D(), np.array([[1.0, math.inf]]), 0.0), "must be finite"),
    (lambda loc: loc.update(Pose2D(), np.zeros((0, 2)), math.nan), "stamp must be finite"),
    (lambda loc: loc.update((0.0, 0.0, 0.0), np.zeros((0, 2)), 0.0), "must be a Pose2D"),
])
def test_bad_input_is_a_clear_error(call, message):
    with pytest.raises(ValueError, match=message):
        call(Localiser({}, Pose2D()))


def test_a_bad_setting_is_a_config_error():
    with pytest.raises(ConfigError, match="keyframe_distance"):
        Localiser({"keyframe_distance": -1.0}, Pose2D())


def test_to_map_is_safe_to_call_while_updates_run():
    """A reader thread applies the correction throughout a drive; every answer is a finite pose."""
    loc = Localiser({}, Pose2D(1.0, 1.0, 0.0))
    stop = threading.Event()
    answers: list[Pose2D] = []
    errors: list[BaseException] = []

    def reader() -> None:
        try:
            while not stop.is_set():
                answers.append(loc.to_map(Pose2D(1.0, 1.0, 0.0)))
                loc.keyframes, loc.generation, loc.stats()
        except BaseException as exc:    # surfaced below
            errors.append(exc)

    thread = threading.Thread(target=reader)
    thread.start()
    try:
        for k in range(12):
            pose = Pose2D(1.0 + 0.1 * k, 1.0, 0.05 * k)
            loc.update(pose, view(pose, seed=k), k * 0.2)
    finally:
        stop.set()
        thread.join(timeout=10.0)
    assert not thread.is_alive() and not errors
    assert answers and all(math.isfinite(p.x) and math.isfinite(p.theta) for p in answers)
