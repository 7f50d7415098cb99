"""Odometry calibration: the wheels' systematic error learnt from matched steps, and what it buys.

Why: the sim's drift knobs (and a real base's wheels) err by a bias, 3 % on every distance and
turn and 2 degrees of heading per metre; a pose graph that models odometry as zero-mean noise
corrects a bias only as fast as matches pull against it. With the calibration the synthetic
drives' corrected ATE fell from 0.13-0.17 m to 0.05-0.07 m (bench/localisation.py).
"""

import math

import numpy as np
import pytest

from fetchd.drivers.types import Pose2D, wrap_angle
from fetchd.localisation.calibration import Calibration, OdometryCalibrator
from fetchd.localisation.localiser import Localiser

from .synthetic import ate, drifted_odometry, drive, furnished_room, square_path


def _steps(rng, n, scale=0.03, drift_deg=2.0, noise_xy=0.003, noise_th=math.radians(0.2)):
    """(odometry step, matched step) pairs of a drive: straight steps and turns in place, odometry with
    the sim's fault model, matches with noise."""
    out = []
    for k in range(n):
        if k % 3 == 2:
            true = Pose2D(0.0, 0.0, math.radians(15.0) * (1 if k % 2 else -1))
        else:
            true = Pose2D(0.25, rng.normal(0, 0.01), rng.normal(0, 0.02))
        dist = math.hypot(true.x, true.y)
        odom = Pose2D(true.x * (1 + scale), true.y * (1 + scale),
                      wrap_angle(true.theta * (1 + scale) + math.radians(drift_deg) * dist))
        matched = Pose2D(true.x + rng.normal(0, noise_xy), true.y + rng.normal(0, noise_xy),
                         true.theta + rng.normal(0, noise_th))
        out.append((odom, matched))
    return out


def test_the_calibration_recovers_scale_turn_and_drift():
    cal = OdometryCalibrator()
    for odom, matched in _steps(np.random.default_rng(1), 150):
        cal.observe(odom, matched)
    c = cal.current
    assert c.scale == pytest.approx(1 / 1.03, abs=0.006)
    assert c.turn == pytest.approx(1 / 1.03, abs=0.01)
    assert math.degrees(c.drift) == pytest.approx(-2.0 / 1.03, abs=0.4)
    # and applied, it undoes the fault model
    odom, _ = _steps(np.random.default_rng(2), 1, noise_xy=0.0, noise_th=0.0)[0]
    fixed = c.apply(odom)
    assert fixed.x == pytest.approx(0.25, abs=0.002) and abs(fixed.theta) < math.radians(0.3) + 0.04


def test_exact_odometry_leaves_the_calibration_at_identity():
    cal = OdometryCalibrator()
    for odom, matched in _steps(np.random.default_rng(3), 150, scale=0.0, drift_deg=0.0):
        cal.observe(odom, matched)
    c = cal.current
    assert abs(c.scale - 1) < 0.005 and abs(c.turn - 1) < 0.01 and abs(math.degrees(c.drift)) < 0.3


def test_a_few_steps_barely_move_it():
    cal = OdometryCalibrator()
    assert cal.observe(Pose2D(0.25, 0.0, 0.0), Pose2D(0.27, 0.0, 0.0))
    assert 1.0 < cal.current.scale < 1.02             # one step of 8 % against a prior of 8 steps


def test_a_step_no_wheel_bias_explains_is_not_learnt():
    """A slip, a shove or a wrong match: 0.25 m of odometry, 0.5 m and 30 degrees by the match."""
    cal = OdometryCalibrator()
    assert not cal.observe(Pose2D(0.25, 0.0, 0.0), Pose2D(0.5, 0.0, 0.5))
    assert not cal.observe(Pose2D(0.25, 0.0, 0.0), Pose2D(0.0, 0.0, 0.0))       # wheels spun, stuck
    assert cal.current == Calibration() and (cal.observations, cal.refused) == (0, 2)


def test_the_estimate_is_clamped_to_the_limits():
    cal = OdometryCalibrator(max_scale_error=0.05, max_drift_deg_per_m=1.0)
    for _ in range(300):
        cal.observe(Pose2D(0.25, 0.0, 0.0), Pose2D(0.28, 0.0, math.radians(1.0)))
    c = cal.current
    assert c.scale == pytest.approx(1.05) and math.degrees(c.drift) == pytest.approx(1.0)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="forgetting"):
        OdometryCalibrator(forgetting=0.0)
    with pytest.raises(ValueError, match="prior_weight"):
        OdometryCalibrator(prior_weight=-1.0)


def test_identity_changes_nothing():
    step = Pose2D(0.3, -0.02, 0.1)
    got = Calibration().apply(step)
    assert (got.x, got.y, got.theta) == pytest.approx((step.x, step.y, step.theta), abs=1e-12)


def test_the_localiser_learns_the_drift_and_corrects_the_drive():
    """One lap with the sim's drift knobs: the calibration the localiser reports is near the fault
    model's inverse, and the corrected pose stays within 0.1 m RMSE (odometry alone: over 1 m)."""
    truth = square_path(laps=1)
    odom = drifted_odometry(truth)
    loc = Localiser({}, odom[0])
    _, online = drive(loc, truth, odom, furnished_room(), fov_deg=70.0, rays=160, seed=2)
    cal = loc.stats()["calibration"]
    assert cal["scale"] == pytest.approx(1 / 1.03, abs=0.015)
    assert cal["drift_deg_per_m"] == pytest.approx(-2.0 / 1.03, abs=1.0)
    assert ate(online, truth)[0] < 0.1 < ate(odom, truth)[0]
