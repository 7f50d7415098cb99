"""Online odometry calibration: the wheels' systematic error, learnt from scan matches as the robot goes.

Why: a differential base's odometry errs systematically, not at random. A mean
wheel radius a few per cent off scales every distance and turn; unequal left
and right radii turn the heading a little with every metre driven. The pose
graph models odometry as zero-mean noise, so a bias is corrected only as fast
as matches pull against it, and wherever matches are weak or ambiguous (a lone
wall, a bare corridor) it runs on unchecked. Estimating the bias removes it at
the source: the prediction every match starts from is closer, and the
odometry edges stop pulling the graph the wrong way. This is the classic
calibration of a differential drive from an exteroceptive sensor (Censi et
al., "Simultaneous calibration of odometry and sensor parameters for mobile
robots", IEEE T-RO 2013), reduced to the three parameters that matter here:

* ``scale``: true distance per odometry metre (both axes);
* ``turn``: true heading change per odometry radian turned;
* ``drift``: heading change per metre driven (rad/m) odometry did not see.

Each is a weighted least-squares fit over the keyframe steps whose scan match
was fully constrained and unambiguous, with exponential forgetting (a bias can
change: a load on the base, a floor's grip) and a prior at "odometry is right"
worth ``prior_weight`` steps, so with good odometry (or few matches) the
calibration stays at the identity. Estimates are clamped to ``limits``: a
calibration that wants more is a sign of wrong matches, not of wheels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..drivers.types import Pose2D, wrap_angle


@dataclass(frozen=True)
class Calibration:
    """The current estimate: true step = (scale * (fwd, side), turn * dθ + drift * distance)."""

    scale: float = 1.0
    turn: float = 1.0
    drift: float = 0.0          # rad per metre

    def apply(self, step: Pose2D) -> Pose2D:
        """An odometry step (robot frame) corrected by this calibration."""
        dist = math.hypot(step.x, step.y)
        return Pose2D(step.x * self.scale, step.y * self.scale,
                      wrap_angle(step.theta * self.turn + self.drift * dist))


class OdometryCalibrator:
    """Accumulates (odometry step, matched step) pairs; :attr:`current` is the fitted calibration."""

    def __init__(self, forgetting: float = 0.99, prior_weight: float = 8.0, *,
                 max_scale_error: float = 0.15, max_drift_deg_per_m: float = 10.0) -> None:
        if not 0.0 < forgetting <= 1.0 or prior_weight <= 0.0:
            raise ValueError(f"need 0 < forgetting <= 1 and prior_weight > 0, got {forgetting}, {prior_weight}")
        self.forgetting = forgetting
        self.prior_weight = prior_weight
        self.max_scale_error = max_scale_error
        self.max_drift = math.radians(max_drift_deg_per_m)
        # translation: sum of o.t and of o.o (metres^2); heading: normal equations of t_th ~ [o_th, dist]
        self._st = 0.0
        self._oo = 0.0
        self._hh = np.zeros((2, 2))
        self._ht = np.zeros(2)
        self.observations = 0
        self.refused = 0
        self.current = Calibration()

    #: what one step of prior weighs: a typical keyframe step (0.25 m, 15 degrees)
    TYPICAL_DISTANCE = 0.25
    TYPICAL_TURN = math.radians(15.0)

    #: a step whose match disagrees with the calibrated odometry by more than this (m + fraction of the
    #: distance; rad + fraction of the turn) is not a wheel bias but an event: a slip, a shove, a
    #: stall against an obstacle, or a wrong match; it is not learnt from
    GATE_XY = (0.02, 0.10)
    GATE_THETA = (math.radians(1.5), 0.10)

    def observe(self, odom_step: Pose2D, matched_step: Pose2D) -> bool:
        """Add one keyframe step: what odometry said (uncorrected) and what the scan match says.
        False (and nothing learnt) when they disagree by more than a bias could (:data:`GATE_XY`)."""
        predicted = self.current.apply(odom_step)
        dist = math.hypot(odom_step.x, odom_step.y)
        off_xy = math.hypot(matched_step.x - predicted.x, matched_step.y - predicted.y)
        off_theta = abs(wrap_angle(matched_step.theta - predicted.theta))
        if (off_xy > self.GATE_XY[0] + self.GATE_XY[1] * dist
                or off_theta > self.GATE_THETA[0] + self.GATE_THETA[1] * abs(odom_step.theta)):
            self.refused += 1
            return False
        lam = self.forgetting
        o = np.array([odom_step.x, odom_step.y])
        t = np.array([matched_step.x, matched_step.y])
        dist = float(np.hypot(*o))
        self._st = lam * self._st + float(o @ t)
        self._oo = lam * self._oo + float(o @ o)
        h = np.array([odom_step.theta, dist])
        self._hh = lam * self._hh + np.outer(h, h)
        self._ht = lam * self._ht + h * matched_step.theta
        self.observations += 1
        self.current = self._fit()
        return True

    def _fit(self) -> Calibration:
        w = self.prior_weight
        d2 = w * self.TYPICAL_DISTANCE ** 2
        scale = (self._st + d2) / (self._oo + d2)
        prior = np.diag([w * self.TYPICAL_TURN ** 2, w * self.TYPICAL_DISTANCE ** 2])
        turn, drift = np.linalg.solve(self._hh + prior, self._ht + prior @ np.array([1.0, 0.0]))
        lim = self.max_scale_error
        return Calibration(float(np.clip(scale, 1 - lim, 1 + lim)), float(np.clip(turn, 1 - lim, 1 + lim)),
                           float(np.clip(drift, -self.max_drift, self.max_drift)))
