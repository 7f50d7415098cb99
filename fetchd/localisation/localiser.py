"""The localiser: odometry and scans in, the corrected pose and the map <- odom correction out.

Why this shape: every consumer of poses (the grid, the planner, perception's
pose buffer, ``status.pose``) needs one thing, the correction that takes an
odometry pose into the map frame, and it must be readable from any thread while
the navigator feeds frames. :class:`Localiser` owns the keyframes and the pose
graph; :meth:`Localiser.update` is called for every camera frame with the
odometry pose at the frame's capture, and does work only when the robot has
moved a keyframe's worth since the last one:

1. predict the new keyframe's map pose by odometry from the last keyframe, the
   odometry step first corrected by the calibration learnt so far
   (:mod:`.calibration`: distance scale, turn scale, heading drift per metre);
2. match its scan against the likelihood field of the last ``submap_keyframes``
   keyframes plus the older ones near its predicted pose (map frame); a weak or empty scan is not matched and odometry
   alone carries the pose; a degenerate one (a lone wall) is used only along
   what it constrains (its covariance is "unknown" along the wall); a match
   further from the prediction than ``match_gate`` standard deviations is
   refused (a jump while turning in place is a wrong match, however well it
   scores) — unless it says the wheels over-read a turn in place, turning the
   same way but less, as a base pressed against furniture does (a sure match
   is then believed and the odometry edge's heading noise widened to the
   shortfall: a *turn slip*); a match whose scan fits nearly as well elsewhere in the window
   carries that spread in its covariance (:attr:`ScanMatch.ambiguity`), so it
   weighs little against odometry; only an unambiguous one teaches the
   calibration; but first, a scan that lies point for point on the last
   keyframe's where the robot was, and not where the wheels say it went, is a
   *slip* (:mod:`.stillness`: a wedged base, spinning wheels): the keyframe
   stays where the last one was, unmatched, and the update says so;
3. add the keyframe to the pose graph with an odometry edge and, if the match
   was accepted, a robust match edge; optimise (ISAM2, incremental);
4. if it is near keyframes far back in the sequence, try a loop closure: the
   recent submap, as seen from the new keyframe, matched against the old
   keyframes around there with a wider window and stricter thresholds; an
   accepted one adds an edge, re-optimises the whole graph and bumps
   :attr:`Localiser.generation` so the navigator re-renders its grid.

The map frame is the odometry frame at start (the correction starts as the
identity). With ``enabled = false`` the localiser is a pass-through: the
correction stays identity and no keyframes are kept, so an A/B comparison with
odometry only is one config switch.

Thread-safety: updates are serialised by one lock; what other threads read
(correction, keyframes, generation, stats) is published under a second lock,
held only to swap references, so :meth:`to_map` never waits for a match.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from .. import settings
from ..drivers.types import Pose2D
from . import correlative
from .calibration import OdometryCalibrator
from .keyframes import Keyframe, union
from .likelihood import LikelihoodField
from .matcher import MatchConfig, ScanMatch, match_scan
from .pose_graph import PoseGraph
from .se2 import IDENTITY, between, compose, inverse, require_points, require_pose
from .stillness import stood_still
from .thinning import thin
from .world_points import WorldPoints

#: the first keyframe is pinned where odometry put it (the map frame is odometry's at start)
PRIOR_SIGMAS = (1e-3, 1e-3, 1e-4)
#: points of a loop closure's query (the recent submap seen from the new keyframe, thinned to squares
#: of twice keyframe_voxel): enough to place it, few enough to keep the wide search cheap
LOOP_QUERY_POINTS = 250
#: a match teaches the odometry calibration only if the lattice poses scoring nearly as well as its best
#: spread less than this about it (m, and rad): one fit, not a slide along a wall or a choice of two
CALIBRATION_MAX_SPREAD_XY = 0.03
CALIBRATION_MAX_SPREAD_THETA = math.radians(1.0)
#: a keyframe the robot took standing still (a slip) is tied to the last one by a zero-motion edge this
#: sure: the scans overlapping point for point within slip_distance say so (m, m, rad)
STILL_SIGMAS = (0.02, 0.02, math.radians(1.0))
#: a turn slip (:meth:`Localiser._turned_short`) is believed only from a match this sure of its heading
TURN_SLIP_MAX_SIGMA = math.radians(2.0)
#: keyframe timings kept for stats
TIMING_WINDOW = 2000


@dataclass(frozen=True)
class LocalisationUpdate:
    """What one :meth:`Localiser.update` did: the corrected pose at the scan's capture, the keyframe
    added (if any), its scan match (if one was tried), whether a loop closed, the time it took, and
    whether the scan showed the wheels slipping (turning while the robot stood still)."""

    pose: Pose2D
    keyframe: Keyframe | None
    match: ScanMatch | None
    loop_closed: bool
    ms: float
    slipped: bool = False


class Localiser:
    """Keyframes, scan matching and a pose graph behind one thread-safe map <- odom correction."""

    def __init__(self, config: Mapping, start_odom: Pose2D, *,
                 timer: Callable[[], float] = time.perf_counter) -> None:
        self.settings = settings.section(config, "localisation")
        #: the odometry pose at start, where the map frame and the odometry frame coincide
        self.start_odom = require_pose(start_odom, "start_odom")
        self._timer = timer
        s = self.settings
        self._match_cfg = MatchConfig.of(s)
        self._loop_cfg = MatchConfig.loop(s)
        self._graph = PoseGraph()
        self._calibrator = OdometryCalibrator(s.calibration_forgetting, s.calibration_prior_steps)
        self._world = WorldPoints()                   # keyframes' map-frame points, placed once per pose
        self._update_lock = threading.Lock()
        self._state_lock = threading.Lock()
        self._keyframes: list[Keyframe] = []        # published: replaced, never mutated
        self._correction = IDENTITY
        self._generation = 0
        self._last_loop_attempt = -math.inf
        self._counts = {"matches_ok": 0, "matches_partial": 0, "matches_rejected": 0, "unmatched": 0,
                        "loop_attempts": 0, "loop_closures": 0, "slips": 0, "turn_slips": 0}
        self._rejections: dict[str, int] = {}
        self._ms: deque[float] = deque(maxlen=TIMING_WINDOW)
        if self.enabled:
            # the search's kernels compile (or load from numba's cache) here, where the robot waits
            # for its first job, not at the second keyframe with the robot driving (on a cold cache a
            # compile takes seconds, minutes on a loaded machine); a no-op once done in the process
            correlative.warm_up()

    # -- what other threads read -------------------------------------------------------
    @property
    def enabled(self) -> bool:
        return bool(self.settings.enabled)

    @property
    def correction(self) -> Pose2D:
        """The map <- odom transform: ``to_map(odom) == compose(correction, odom)``."""
        with self._state_lock:
            return self._correction

    def to_map(self, odom: Pose2D) -> Pose2D:
        """An odometry pose in the map frame, by the current correction (``odom`` itself while the
        correction is the identity: odometry-only mode, or before any correction)."""
        require_pose(odom, "odom")
        correction = self.correction
        return odom if correction == IDENTITY else compose(correction, odom)

    @property
    def keyframes(self) -> list[Keyframe]:
        """The keyframes at their corrected poses (a new list; keyframes are immutable)."""
        with self._state_lock:
            return list(self._keyframes)

    @property
    def generation(self) -> int:
        """Bumped whenever an optimisation moved past keyframes (a loop closure): re-render the grid."""
        with self._state_lock:
            return self._generation

    def stats(self) -> dict:
        """Counts of keyframes, matches accepted and rejected (by reason), loop closures, and the time
        per keyframe (ms: mean, p50, p95, max over the last :data:`TIMING_WINDOW`)."""
        with self._state_lock:
            ms = np.array(self._ms) if self._ms else np.zeros(1)
            return {"enabled": self.enabled, "keyframes": len(self._keyframes), **self._counts,
                    "rejections": dict(self._rejections), "generation": self._generation,
                    "calibration": self._calibration_stats(),
                    "ms_per_keyframe": {"mean": float(ms.mean()), "p50": float(np.percentile(ms, 50)),
                                        "p95": float(np.percentile(ms, 95)), "max": float(ms.max())}}

    # -- the update -------------------------------------------------------------------
    def update(self, odom: Pose2D, points_local: np.ndarray, stamp: float) -> LocalisationUpdate:
        """Feed one frame: the odometry pose at its capture and its scan (robot frame, (N, 2), may be
        empty). Returns the corrected pose; adds a keyframe when the robot has moved enough."""
        require_pose(odom, "odom")
        pts = require_points(points_local, "points_local")
        if not math.isfinite(stamp):
            raise ValueError(f"stamp must be finite, got {stamp}")
        start = self._timer()
        with self._update_lock:
            if not self.enabled:
                return LocalisationUpdate(odom, None, None, False, (self._timer() - start) * 1e3)
            last = self._keyframes[-1] if self._keyframes else None
            if last is not None and not self._keyframe_due(last, odom):
                return LocalisationUpdate(self.to_map(odom), None, None, False, (self._timer() - start) * 1e3)
            keyframe, match, loop, slipped = self._add_keyframe(odom, pts, float(stamp))
            ms = (self._timer() - start) * 1e3
            with self._state_lock:
                self._ms.append(ms)
            return LocalisationUpdate(keyframe.pose, keyframe, match, loop, ms, slipped)

    def _keyframe_due(self, last: Keyframe, odom: Pose2D) -> bool:
        moved = between(last.odom, odom)
        return (math.hypot(moved.x, moved.y) >= self.settings.keyframe_distance
                or abs(moved.theta) >= math.radians(self.settings.keyframe_angle_deg))

    def _add_keyframe(self, odom: Pose2D, pts: np.ndarray, stamp: float):
        s = self.settings
        scan = thin(pts, s.keyframe_voxel, s.max_scan_points)
        normal_radius = 3.0 * s.keyframe_voxel
        key = len(self._keyframes)
        if key == 0:
            pose = self.to_map(odom)
            self._graph.add_node(0, pose)
            self._graph.add_prior(0, pose, PRIOR_SIGMAS)
            self._graph.optimize()
            keyframe = Keyframe.make(0, stamp, odom, pose, scan, normal_radius)
            self._publish([keyframe], keyframe)
            return keyframe, None, False, False
        last = self._keyframes[-1]
        raw = between(last.odom, odom)
        step = self._calibrator.current.apply(raw) if s.calibrate_odometry else raw
        predicted = compose(last.pose, step)
        still = stood_still(last.points, scan, step, distance=s.slip_distance, min_overlap=s.slip_overlap,
                            margin=s.slip_margin, min_points=s.min_points)
        if still.slipped:
            # the wheels turned, the robot did not: the keyframe is where the last one was, held there
            # by a zero-motion edge in place of the wheels' (no map match: it would search around
            # where the wheels put the robot, and the calibration does not learn from a slip)
            self._count("slips")
            self._graph.add_node(key, last.pose)
            self._graph.add_between(key - 1, key, IDENTITY, STILL_SIGMAS)
            match = None
        else:
            match = self._match_recent(scan, predicted, self._submap(predicted))
            usable = match is not None and (match.ok or match.partial)
            accepted = usable and self._plausible(match, predicted, step)
            short = usable and not accepted and self._turned_short(match, predicted, step)
            if short:
                self._count("turn_slips")
                accepted = True
            elif usable and not accepted:
                self._count_gate_rejection(match)
            self._graph.add_node(key, match.pose if accepted else predicted)
            self._graph.add_between(key - 1, key, step, self._odometry_sigmas(step, match.pose if short else None,
                                                                                predicted))
            if accepted:
                self._graph.add_between(key - 1, key, between(last.pose, match.pose),
                                        covariance=self._edge_covariance(match), robust=True)
            if accepted and match.ok and self._unambiguous(match):
                self._calibrator.observe(raw, between(last.pose, match.pose))
        estimate = self._graph.optimize()
        keyframe = Keyframe.make(key, stamp, odom, estimate[key], scan, normal_radius)
        keyframes = self._moved(self._keyframes, estimate) + [keyframe]
        loop = self._try_loop_closure(keyframes)
        if loop is not None:
            keyframes = loop
        self._publish(keyframes, keyframes[-1], bump=loop is not None)
        return keyframes[-1], match, loop is not None, still.slipped

    def _match_recent(self, scan: np.ndarray, predicted: Pose2D, submap: list[Keyframe]) -> ScanMatch | None:
        """The scan matched against ``submap``, or None (counted) when there is too little to match."""
        s = self.settings
        points, normals, planar = self._world.union(submap)
        if len(scan) < s.min_points or len(points) < s.min_points:
            self._count("unmatched")
            return None
        field = LikelihoodField.from_points(points, s.field_resolution, s.field_sigma, s.field_margin,
                                            normals, planar)
        match = match_scan(field, scan, predicted, self._match_cfg)
        self._count_match(match)
        return match

    def _submap(self, predicted: Pose2D) -> list[Keyframe]:
        """The keyframes a new scan is matched against: the last ``submap_keyframes``, plus up to
        ``submap_near_keyframes`` older ones within ``submap_radius`` of the predicted pose
        (nearest first). Matching against only the recent ones is scan-to-scan odometry, whose
        small errors add up every time the robot passes the same place; the older keyframes
        there tie the new one to the map already drawn, so a revisit does not draw a wall twice."""
        s = self.settings
        recent = self._keyframes[-s.submap_keyframes:]
        older = self._keyframes[:-s.submap_keyframes] if len(self._keyframes) > s.submap_keyframes else []
        if not older or s.submap_near_keyframes <= 0 or s.submap_radius <= 0.0:
            return recent
        xy = np.array([(k.pose.x, k.pose.y) for k in older])
        d = np.hypot(xy[:, 0] - predicted.x, xy[:, 1] - predicted.y)
        near = np.nonzero(d <= s.submap_radius)[0]
        near = near[np.argsort(d[near], kind="stable")][:s.submap_near_keyframes]
        return [older[i] for i in sorted(near)] + recent

    def _try_loop_closure(self, keyframes: list[Keyframe]) -> list[Keyframe] | None:
        """The keyframes after an accepted loop closure at the newest one, or None."""
        s = self.settings
        key = len(keyframes) - 1
        newest = keyframes[-1]
        limit = key - max(s.loop_min_separation, s.submap_keyframes)    # old: ids 0..limit
        if limit < 0 or key - self._last_loop_attempt < max(s.loop_cooldown, 1):
            return None
        old_xy = np.array([(k.pose.x, k.pose.y) for k in keyframes[:limit + 1]])
        dist = np.hypot(old_xy[:, 0] - newest.pose.x, old_xy[:, 1] - newest.pose.y)
        anchor = int(np.argmin(dist))
        if dist[anchor] > s.loop_radius:
            return None
        near = np.hypot(old_xy[:, 0] - old_xy[anchor, 0], old_xy[:, 1] - old_xy[anchor, 1]) <= s.loop_submap_radius
        old_points, old_normals, old_planar = self._world.union([keyframes[i] for i in np.nonzero(near)[0]])
        recent, _, _ = union(keyframes[-s.submap_keyframes:], frame=newest.pose)
        query = thin(recent, 2.0 * s.keyframe_voxel, LOOP_QUERY_POINTS)
        if len(old_points) < s.min_points or len(query) < s.min_points:
            return None
        self._last_loop_attempt = key
        self._count("loop_attempts")
        field = LikelihoodField.from_points(old_points, s.field_resolution, s.field_sigma, s.field_margin,
                                            old_normals, old_planar)
        match = match_scan(field, query, newest.pose, self._loop_cfg)
        if not match.ok:
            return None
        self._graph.add_between(anchor, key, between(keyframes[anchor].pose, match.pose),
                                covariance=self._edge_covariance(match), robust=True)
        estimate = self._graph.optimize(iterations=s.loop_iterations)
        self._count("loop_closures")
        return self._moved(keyframes, estimate)

    def _unambiguous(self, match: ScanMatch) -> bool:
        """Whether ``match`` may teach the odometry calibration: the scan fits nowhere else nearly as
        well (its ambiguity spread is small). Without this guard the calibration learns the wrong
        matches' slides as a wheel error and then predicts every later scan the wrong way (measured:
        with the ambiguity off, a drive with exact odometry ended 0.30 m RMSE off, not 0.05 m)."""
        if self.settings.ambiguity_margin <= 0:
            return False
        a = match.ambiguity
        return (math.sqrt(a[0, 0] + a[1, 1]) < CALIBRATION_MAX_SPREAD_XY
                and math.sqrt(a[2, 2]) < CALIBRATION_MAX_SPREAD_THETA)

    def _plausible(self, match: ScanMatch, predicted: Pose2D, step: Pose2D) -> bool:
        """Whether ``match`` lies within ``match_gate`` standard deviations of the odometry prediction
        (Mahalanobis, odometry edge noise plus the match's edge noise, so a partial match is judged
        only along what it constrains). A match that jumps where odometry cannot have erred is
        wrong, however well it scores — unless it is a turn slip (:meth:`_turned_short`)."""
        off = between(predicted, match.pose)
        cov = np.diag(np.square(self._odometry_sigmas(step))) + self._edge_covariance(match)
        vec = np.array([off.x, off.y, off.theta])
        return float(vec @ np.linalg.solve(cov, vec)) <= self.settings.match_gate ** 2

    def _count_gate_rejection(self, match: ScanMatch) -> None:
        """A match the gate refused: counted as rejected, not as ok or partial."""
        with self._state_lock:
            self._counts["matches_ok" if match.ok else "matches_partial"] -= 1
            self._counts["matches_rejected"] += 1
            self._rejections["gate"] = self._rejections.get("gate", 0) + 1

    def _turned_short(self, match: ScanMatch, predicted: Pose2D, step: Pose2D) -> bool:
        """Whether a match the gate refused says the wheels over-read a turn in place.

        The scan turned the same way as the wheels but less (at most all of the wheels' turn
        short, as in a full slip), about the robot's centre (its position within ``match_gate``
        sigmas of the prediction, the sigmas those of odometry, the match and a slip's wobble
        ``slip_distance``), and the match, its ambiguity included, is sure of the heading *given
        the position* (:func:`_heading_sigma_at_fixed_position` under TURN_SLIP_MAX_SIGMA: a turn
        about the centre leaves the position where it was, and a view of one wall or a far corner,
        degenerate along a slide-and-turn, fixes the heading once the slide is ruled out).

        A base pressed against furniture turns so: in random world 12, carrying the banana, a
        scan with the base and the gripper touching a table turned 20 deg/s where the wheels read
        46 deg/s, the gate refused every keyframe, and the map broke into copies 40 deg apart. A
        full stop is :mod:`.stillness`'s slip; a turn *more* than the wheels (a push) stays refused.
        """
        s = self.settings
        cov = self._edge_covariance(match)
        if _heading_sigma_at_fixed_position(cov) > TURN_SLIP_MAX_SIGMA:
            return False
        if abs(step.theta) < 0.5 * math.radians(s.keyframe_angle_deg) or math.hypot(step.x, step.y) > s.slip_distance:
            return False
        off = between(predicted, match.pose)
        short = -math.copysign(1.0, step.theta) * off.theta
        sig_xy, _, sig_theta = self._odometry_sigmas(step)
        # the position: where the wheels left it, within the odometry's and the match's noise
        # (a view along one wall slides along it) and a slip's own wobble
        cxy = cov[:2, :2] + np.eye(2) * (sig_xy ** 2 + s.slip_distance ** 2)
        vec = np.array([off.x, off.y])
        return (3.0 * sig_theta < short <= abs(step.theta)
                and float(vec @ np.linalg.solve(cxy, vec)) <= s.match_gate ** 2)

    # -- noise models ---------------------------------------------------------------------
    def _odometry_sigmas(self, step: Pose2D, slipped_to: Pose2D | None = None,
                         predicted: Pose2D | None = None) -> tuple[float, float, float]:
        """The odometry edge's noise for ``step``; for a turn the wheels over-read
        (:meth:`_turned_short`), the heading noise widened to the shortfall (``slipped_to`` against
        ``predicted``), so the edge does not pull the keyframe back to the wheels' turn."""
        s = self.settings
        dist = math.hypot(step.x, step.y)
        xy = s.odom_sigma_xy + s.odom_sigma_xy_per_m * dist
        theta = (math.radians(s.odom_sigma_theta_deg) + math.radians(s.odom_sigma_theta_deg_per_m) * dist
                 + s.odom_sigma_theta_per_rad * abs(step.theta))
        if slipped_to is not None and predicted is not None:
            theta = max(theta, abs(between(predicted, slipped_to).theta))
        return xy, xy, theta

    def _edge_covariance(self, match: ScanMatch) -> np.ndarray:
        """The match's covariance moved into the tangent space at the matched pose (gtsam's frame for
        a between edge's error), plus the configured floors (a match is never as sure as it says)."""
        s = self.settings
        c, sn = math.cos(match.pose.theta), math.sin(match.pose.theta)
        rot = np.array([[c, sn, 0.0], [-sn, c, 0.0], [0.0, 0.0, 1.0]])   # world -> body
        cov = rot @ (match.covariance + match.ambiguity) @ rot.T
        cov = 0.5 * (cov + cov.T)
        floor = np.diag([s.match_sigma_xy ** 2, s.match_sigma_xy ** 2, math.radians(s.match_sigma_theta_deg) ** 2])
        return cov + floor + np.eye(3) * 1e-12

    # -- bookkeeping ------------------------------------------------------------------------
    @staticmethod
    def _moved(keyframes: list[Keyframe], estimate: dict[int, Pose2D]) -> list[Keyframe]:
        return [k if estimate[k.id] == k.pose else k.moved_to(estimate[k.id]) for k in keyframes]

    def _publish(self, keyframes: list[Keyframe], newest: Keyframe, bump: bool = False) -> None:
        correction = compose(newest.pose, inverse(newest.odom))
        with self._state_lock:
            self._keyframes = keyframes
            self._correction = correction
            if bump:
                self._generation += 1

    def _calibration_stats(self) -> dict:
        c = self._calibrator.current
        return {"enabled": bool(self.settings.calibrate_odometry), "scale": c.scale, "turn": c.turn,
                "drift_deg_per_m": math.degrees(c.drift), "observations": self._calibrator.observations,
                "refused": self._calibrator.refused}

    def _count(self, name: str) -> None:
        with self._state_lock:
            self._counts[name] += 1

    def _count_match(self, match: ScanMatch) -> None:
        with self._state_lock:
            if match.ok:
                self._counts["matches_ok"] += 1
            elif match.partial:
                self._counts["matches_partial"] += 1
            else:
                self._counts["matches_rejected"] += 1
                kind = match.reason.split(":")[0].split(" (")[0]
                self._rejections[kind] = self._rejections.get(kind, 0) + 1


def _heading_sigma_at_fixed_position(cov: np.ndarray) -> float:
    """The heading's standard deviation (rad) under ``cov`` (x, y, θ) once x and y are known: the
    Schur complement Cθθ − Cθ,xy Cxy⁻¹ Cxy,θ."""
    cxy = cov[:2, :2]
    ctx = cov[2, :2]
    var = float(cov[2, 2] - ctx @ np.linalg.solve(cxy, ctx))
    return math.sqrt(max(var, 0.0))
