"""Vision-only navigation: search by coverage, centre, drive, stop — no map, no planner.

The fallback for when the mapped mode fails (or is not wanted): it needs only
the detector, the depth image's reactive check and odometry. Because the map
failed, it must search without one; what it keeps instead is a coarse
:class:`~.coverage.CoverageMemory` of the floor its camera has already looked
over and the places it has scanned from, so it does not search the same room
twice. States:

* ``scanning`` — turn in place at ``vision_scan_rate`` until the target is
  seen, noting how open the view is at each heading (the reactive check's
  corridor depth) and marking what the camera looked over as seen. A whole turn
  (2π of odometry heading) without a sighting: pick a leg by the coverage rule
  (:func:`.vision_roam.choose_leg`: unseen floor along it, doorways into unseen
  space first, not back the way it came) and roam. With ``vision_roam_legs`` 0
  the first full turn fails; otherwise the search fails when that many legs in a
  row would find nothing unseen (everywhere reachable has been looked over), or
  when no heading is open.
* ``roaming`` — turn to the leg's heading, then drive along it (at
  ``cruise_speed``, slowing as the corridor closes in: this is searching, not
  approaching) for the leg's length, until the reactive check stops it, or until
  it stops gaining ground (a bump the depth did not see); then scan again. A
  sighting on the way starts driving.
* ``driving`` — steer to keep the target centred (``heading_gain`` × bearing)
  and drive at ``vision_speed``, ramping down linearly inside
  ``vision_slow_dist`` of the standoff. A target more than ``drift_stop_px`` off
  centre stops forward motion until it is back within ``drift_resume_px`` (the
  same hysteresis as the mapped approach). Within ``standoff`` → ``reached``.
  Between sightings it steers (and re-centres) by the target's last world
  estimate against odometry rather than repeating the last turn. Getting no
  nearer for ``DRIVE_STALL_S`` starts a detour (below). No sighting
  for ``target_lost_timeout`` → back to scanning (carrying on with the
  interrupted scan if the robot got no nearer), or, when the target was near,
  closing. The head keeps the target centred vertically meanwhile
  (:meth:`VisionNavigator.head_tilt`, :mod:`.vision_tilt`), so an object on a
  table stays in view down to the standoff and the stop is on its depth.
* ``closing`` — the target left the image within ``CLOSE_RANGE`` (rarer now the
  head follows it, but a box clipped at the image edge, an occluding table edge
  or a head at its limit still lose it):
  creep to its last estimate by odometry, as the mapped approach closes the
  last metre on its map estimate; reached within the standoff. If it stops
  gaining ground (the target is on the far side of its table) it sidesteps
  ``DETOUR_ROUND`` round the target (a detour, below) and comes at it again;
  with no detour left, back to scanning.
* ``blocked`` — the reactive check found something in the corridor nearer than
  ``reactive_stop_dist`` and short of the standoff point (so neither the target
  itself nor the table it stands on is an obstacle): stop; driving resumes when
  the corridor clears. Blocked for ``DETOUR_AFTER`` with the target's estimate
  known (a door jamb on the straight line to a target seen through the door, a
  chair leg), it tries a *detour*: turn to headings off the line to the target
  until one's corridor is clear (the side the last detour took first, so that
  several detours in a row go round a table rather than back and forth), drive
  ``DETOUR_DIST`` along it (a heading that closes before ``DETOUR_FALSE_START``
  of it — open only in a frame taken on the turn — gives way to the next
  heading, not to a new detour), and approach again; a detour ends after
  ``DETOUR_TIME`` whatever it got to. At most ``MAX_DETOURS`` times a search,
  since with no map it cannot plan a way round. With no detour left (or none
  open), ``vision_blocked_timeout`` seconds blocked fails.
* ``reached`` / ``failed`` — terminal; :attr:`reason` says why in words and
  :attr:`cause` as a :class:`~.outcome.Cause`: ``not_found`` after the search,
  ``blocked`` after standing blocked.

Time is injected; each update returns a :class:`~fetchd.navigation.commands.Command`.
"""

from __future__ import annotations

import math
from typing import Mapping

from ..drivers.types import Pose2D, RGBDFrame, wrap_angle
from .commands import Command, stop
from .coverage import CoverageMemory
from .outcome import Cause
from .params import section
from .sighting import Sighting
from .target_kinds import LOW_TILT, NEAR_RANGE
from .vision_roam import Leg, choose_leg
from .vision_tilt import TiltTracker, box_row, camera_pitch

#: a corridor obstacle this close to the target's range is the target itself
TARGET_MARGIN = 0.10
#: slowest fraction of vision_speed inside the slow-down zone (so the robot does not stall short)
MIN_SPEED_FRACTION = 0.25
#: a heading is open enough to roam along when its corridor is clear this far past the reactive stop
ROAM_MIN_OPEN = 0.5
#: after the first leg, a scan with nothing that open settles for this much (a cul-de-sac's way out)
ROAM_MIN_OPEN_SHORT = 0.25
#: roaming turns in place until its heading is within this (rad), then drives
ROAM_ALIGNED = 0.15
#: roaming slows linearly from cruise_speed over this much corridor past the reactive stop (m)
ROAM_SLOW_DIST = 1.0
#: a roaming leg (or a close-in) that gains less than PROGRESS_M in PROGRESS_S is stuck
PROGRESS_M, PROGRESS_S = 0.05, 4.0
#: losing the target within this of where the last scan began (m) carries on with that scan
RESUME_RADIUS = 0.3
#: lost within this range of the target (m): close in on its estimate instead of scanning
CLOSE_RANGE = NEAR_RANGE + 0.3
#: closing in steers at most this fast (rad/s) and drives only while the estimate is this near ahead
CLOSE_TURN, CLOSE_ALIGNED = 0.5, 0.3
#: blocked this long (s) with the target's estimate known: try a detour (at most MAX_DETOURS per
#: search) before giving up
DETOUR_AFTER, MAX_DETOURS = 1.0, 8
#: a detour tries these headings off the line to the target (rad), takes the first whose corridor
#: is clear DETOUR_OPEN past the reactive stop, and drives DETOUR_DIST along it
DETOUR_OFFSETS = tuple(math.radians(a) for a in (40, -40, 70, -70, 100, -100))
DETOUR_OPEN, DETOUR_DIST = 0.4, 0.6
#: a detour stopped by the reactive check before it went this far (m) did not start: its heading
#: looked open only in a frame taken on the turn, so the next heading is tried instead
DETOUR_FALSE_START = 0.1
#: a detour (turning to its headings and driving one) ends after this long (s) whatever it got to:
#: wedged against a table it neither turned nor gained ground (the bench saw one take 200 s)
DETOUR_TIME = 30.0
#: driving (or centring) that gets no nearer than PROGRESS_M in this long (s) is stuck — pushing a
#: table edge the reactive check does not see, or a turn that does not converge: go round
DRIVE_STALL_S = 12.0
#: closing in that stops short (the target is on the far side of its table) sidesteps further
#: round the target instead, DETOUR_ROUND along the first open of these headings off the line to it
ROUND_OFFSETS = tuple(math.radians(a) for a in (90, -90, 120, -120))
DETOUR_ROUND = 0.9


class VisionNavigator:
    """``update(now, pose, sighting, clearance)`` each cycle; ``sighting`` None when none is new."""

    def __init__(self, cfg: Mapping, search_tilt: float = LOW_TILT) -> None:
        cfg = section(cfg)
        self.scan_rate = cfg.vision_scan_rate
        self.speed = cfg.vision_speed
        self.roam_speed = max(cfg.vision_speed, cfg.cruise_speed)
        self.slow_dist = cfg.vision_slow_dist
        self.standoff = cfg.standoff
        self.gain = cfg.heading_gain
        self.max_turn = cfg.max_turn_rate
        self.drift_stop = cfg.drift_stop_px
        self.drift_resume = cfg.drift_resume_px
        self.lost_timeout = cfg.target_lost_timeout
        self.blocked_timeout = cfg.vision_blocked_timeout
        self.stop_dist = cfg.reactive_stop_dist
        self.duration = cfg.command_duration
        self.roam_legs = cfg.vision_roam_legs
        self.roam_dist = cfg.vision_roam_dist
        self.memory = CoverageMemory()
        self.head = TiltTracker(search_tilt, cfg.drift_stop_px, cfg.drift_resume_px)
        self.state = "scanning"
        self.reason = ""
        self.cause: Cause | None = None
        self.last: Sighting | None = None
        self.goal: tuple[float, float] | None = None   # the target's last world estimate
        self.legs = 0                                  # roaming legs driven so far
        self.fruitless = 0                             # legs in a row with nothing unseen along them
        self._views: list[tuple[float, float]] = []    # (heading, corridor depth) seen while scanning
        self._leg: Leg | None = None
        self._leg_start: tuple[float, float] = (0.0, 0.0)
        self._progress: tuple[float, float] | None = None   # (time, travelled or distance) checkpoint
        self._came_from: float | None = None
        self._scanned = 0.0
        self._scan_from: tuple[float, float] = (math.inf, math.inf)
        self._last_theta: float | None = None
        self._blocked_since: float | None = None
        self._centring = False
        self.detours = 0
        self._probes: list[float] = []                 # detour headings still to try (absolute)
        self._detour_from: tuple[float, float] | None = None   # where the detour's drive began
        self._detour_dist = DETOUR_DIST
        self._detour_until = math.inf
        self._detour_line = 0.0                        # the line to the target a detour started from
        self._approach_progress: tuple[float, float] | None = None   # (time, nearest range) driving
        self._side = 1.0                               # +1 left of that line first, -1 right

    def update(self, now: float, pose: Pose2D, sighting: Sighting | None,
               clearance: float = math.inf) -> Command:
        if self.state in ("reached", "failed"):
            return stop(self.state, self.reason, cause=self.cause)
        if sighting is not None:
            self.last = sighting
            if sighting.world is not None:
                self.goal = sighting.world
        self.memory.look(pose.x, pose.y, pose.theta, clearance)
        seen = self.last is not None and now - self.last.stamp <= self.lost_timeout
        if self.state in ("scanning", "roaming"):
            if not seen:
                return self._roam(now, pose, clearance) if self.state == "roaming" else self._scan(pose, clearance)
        elif self.state == "detour":
            return self._detour(now, pose, clearance)
        elif self.state == "closing":
            if sighting is None:
                return self._close(now, pose, clearance)
        elif not seen:
            if self.goal is not None and self._range(pose, fresh=False) <= CLOSE_RANGE:
                self.state, self._progress = "closing", None
                return self._close(now, pose, clearance)
            self._resume_scan(pose)
            return self._scan(pose, clearance)
        return self._drive(now, pose, clearance, fresh=sighting is not None)

    def head_tilt(self, sighting: Sighting | None, frame: RGBDFrame) -> float:
        """The head tilt to ask for after this cycle's :meth:`update` (see :mod:`.vision_tilt`):
        the search tilt while scanning or roaming, else the target's row kept near the centre row
        of ``frame`` (the frame the sighting came from)."""
        if self.state in ("scanning", "roaming"):
            return self.head.search_tilt()
        if sighting is None or sighting.box is None:
            return self.head.tilt
        intr = frame.intrinsics
        return self.head.follow(box_row(sighting.box), intr.cy, intr.fy, camera_pitch(frame.camera_pose))

    def _range(self, pose: Pose2D, fresh: bool) -> float | None:
        """The target's range: the sighting's own when fresh, else from its estimate by odometry."""
        if not fresh and self.goal is not None:
            return math.hypot(self.goal[0] - pose.x, self.goal[1] - pose.y)
        return None if self.last is None else self.last.range

    def _goal_bearing(self, pose: Pose2D) -> float:
        return wrap_angle(math.atan2(self.goal[1] - pose.y, self.goal[0] - pose.x) - pose.theta)

    # -- scanning -----------------------------------------------------------------
    def _resume_scan(self, pose: Pose2D) -> None:
        """Back to scanning after losing the target: where the interrupted scan began (the
        robot turned towards a glimpse and got no nearer), carry on with it rather than start
        a new full turn — else a target glimpsed at the same heading each turn holds the robot
        turning on the spot for good."""
        x, y = self._scan_from
        if math.hypot(pose.x - x, pose.y - y) <= RESUME_RADIUS:
            self.state, self._last_theta = "scanning", pose.theta
            self._blocked_since, self._centring = None, False
            self._approach_progress = None
            return
        self._enter_scan(pose)

    def _enter_scan(self, pose: Pose2D) -> None:
        self.state = "scanning"
        self._approach_progress = None
        self._scan_from = (pose.x, pose.y)
        self._scanned = 0.0
        self._last_theta = pose.theta
        self._blocked_since = None
        self._centring = False
        self._views = []

    def _scan(self, pose: Pose2D, clearance: float = math.inf) -> Command:
        if self._last_theta is not None:
            self._scanned += abs(wrap_angle(pose.theta - self._last_theta))
        self._last_theta = pose.theta
        self._views.append((pose.theta, clearance))
        if self._scanned < 2.0 * math.pi:
            return Command("drive", 0.0, self.scan_rate, self.duration,
                           f"scanning for the target ({math.degrees(self._scanned):.0f} deg turned)")
        self.memory.stand(pose.x, pose.y)
        spots = f" from {self.legs + 1} spots" if self.legs else ""
        if self.roam_legs == 0:
            return self._end("failed", f"target not seen in a full turn{spots}", Cause.NOT_FOUND)
        leg = choose_leg(self._views, pose, self.memory, self.stop_dist + ROAM_MIN_OPEN,
                         self.stop_dist, self.roam_dist, self._came_from)
        if leg is None and self.legs:
            leg = choose_leg(self._views, pose, self.memory, self.stop_dist + ROAM_MIN_OPEN_SHORT,
                             self.stop_dist, self.roam_dist, self._came_from)
        if leg is None:
            return self._end("failed", f"target not seen in a full turn{spots}, and no open "
                                       f"direction to look from elsewhere", Cause.NOT_FOUND)
        self.fruitless = self.fruitless + 1 if leg.fruitless else 0
        if self.fruitless > self.roam_legs:
            return self._end("failed", f"target not seen{spots}: the last {self.roam_legs} legs found "
                                       f"nowhere unseen to look from", Cause.NOT_FOUND)
        self.legs += 1
        self.state = "roaming"
        self._leg, self._leg_start, self._progress = leg, (pose.x, pose.y), None
        return stop("stop", f"target not seen{spots}; roaming {leg.describe()}")

    # -- roaming ----------------------------------------------------------------------
    def _roam(self, now: float, pose: Pose2D, clearance: float) -> Command:
        leg = self._leg
        err = wrap_angle(leg.heading - pose.theta)
        if self._progress is None and abs(err) > ROAM_ALIGNED:
            return Command("drive", 0.0, math.copysign(self.max_turn, err), self.duration,
                           f"turning to roam (leg {self.legs})")
        x0, y0 = self._leg_start
        travelled = math.hypot(pose.x - x0, pose.y - y0)
        stuck = False
        if self._progress is None:
            self._progress = (now, travelled)
        elif now - self._progress[0] >= PROGRESS_S:
            stuck = travelled - self._progress[1] < PROGRESS_M
            self._progress = (now, travelled)
        if travelled >= leg.length or clearance < self.stop_dist or stuck:
            self._came_from = wrap_angle(leg.heading + math.pi)
            self._enter_scan(pose)
            why = ("obstacle ahead" if clearance < self.stop_dist else
                   "no headway" if stuck else f"{travelled:.1f} m on")
            return stop("stop", f"roamed {why}; scanning from here")
        frac = min(1.0, max(MIN_SPEED_FRACTION, (clearance - self.stop_dist) / ROAM_SLOW_DIST))
        angular = max(-self.max_turn, min(self.max_turn, self.gain * err))
        return Command("drive", self.roam_speed * frac, angular, self.duration,
                       f"roaming to look from elsewhere (leg {self.legs}, "
                       f"{travelled:.1f} of {leg.length:.1f} m)")

    # -- driving --------------------------------------------------------------------
    def _blocking(self, clearance: float, rng: float | None) -> bool:
        """An obstacle in the corridor nearer than the reactive stop and short of the standoff
        point, and not the target itself."""
        if rng is None:
            return clearance < self.stop_dist
        obstacle_is_target = clearance >= rng - TARGET_MARGIN
        return clearance < min(self.stop_dist, rng - self.standoff) and not obstacle_is_target

    def _blocked(self, now: float, pose: Pose2D, clearance: float) -> Command:
        if self._blocked_since is None:
            self._blocked_since = now
        self.state = "blocked"
        if (now - self._blocked_since >= min(DETOUR_AFTER, self.blocked_timeout)
                and self.goal is not None and self.detours < MAX_DETOURS):
            return self._start_detour(now, pose, DETOUR_OFFSETS, DETOUR_DIST,
                                      f"obstacle {clearance:.2f} m ahead; looking for a way round")
        if now - self._blocked_since >= self.blocked_timeout:
            return self._end("failed", f"blocked {clearance:.2f} m ahead for "
                                       f"{self.blocked_timeout:g} s (vision mode cannot go round)",
                             Cause.BLOCKED)
        return stop("stop", f"obstacle {clearance:.2f} m ahead (reactive stop)")

    def _drive(self, now: float, pose: Pose2D, clearance: float, fresh: bool) -> Command:
        s = self.last
        rng = self._range(pose, fresh)
        if rng is not None and rng <= self.standoff:
            return self._end("reached", f"target {rng:.2f} m away, within the {self.standoff:g} m standoff")
        if rng is not None:
            gained = self._approach_progress
            if gained is None or rng < gained[1] - PROGRESS_M:
                self._approach_progress = (now, rng)
            elif (now - gained[0] > DRIVE_STALL_S and self.goal is not None
                  and self.detours < MAX_DETOURS):
                self._approach_progress = None
                return self._start_detour(now, pose, DETOUR_OFFSETS, DETOUR_DIST,
                                          f"no nearer than {rng:.2f} m in {DRIVE_STALL_S:g} s; going round")
        if self._blocking(clearance, rng):
            return self._blocked(now, pose, clearance)
        self._blocked_since = None
        self.state = "driving"
        bearing = s.bearing if fresh or self.goal is None else self._goal_bearing(pose)
        if fresh or self.goal is not None:
            # between sightings, the offset the estimate would have in the image
            offset = abs(s.offset_px) if fresh else abs(s.fx * math.tan(bearing))
            if offset > self.drift_stop:
                self._centring = True
            elif offset <= self.drift_resume:
                self._centring = False
        angular = max(-self.max_turn, min(self.max_turn, self.gain * bearing))
        if self._centring:
            return Command("drive", 0.0, angular, self.duration,
                           f"target {s.offset_px:+.0f} px off centre; turning to centre it")
        if rng is None:
            frac = MIN_SPEED_FRACTION
        else:
            frac = min(1.0, max(MIN_SPEED_FRACTION, (rng - self.standoff) / self.slow_dist))
        return Command("drive", self.speed * frac, angular, self.duration,
                       "driving towards the target" + (f", {rng:.2f} m away" if rng is not None else ""))

    # -- going round ------------------------------------------------------------------
    def _start_detour(self, now: float, pose: Pose2D, offsets: tuple[float, ...], dist: float,
                      why: str) -> Command:
        self.detours += 1
        self._detour_until = now + DETOUR_TIME
        self._approach_progress = None
        to_goal = math.atan2(self.goal[1] - pose.y, self.goal[0] - pose.x)
        # the side the last detour went first: going round a table is several detours one way,
        # and alternating sides undoes them
        self._probes = [wrap_angle(to_goal + self._side * a) for a in offsets]
        self._detour_line = to_goal
        self._detour_dist = dist
        self._detour_from, self._progress = None, None
        self.state = "detour"
        return stop("stop", f"{why} (detour {self.detours} of {MAX_DETOURS})")

    def _detour(self, now: float, pose: Pose2D, clearance: float) -> Command:
        """Turn to each probe heading in turn; drive DETOUR_DIST along the first that is open,
        then go back to the approach (steering by the estimate until the target is in view)."""
        if now > self._detour_until:
            self.state, self._blocked_since, self._progress = "driving", None, None
            return stop("stop", f"no way round found in {DETOUR_TIME:g} s; approaching again")
        if self._detour_from is None:
            if not self._probes:
                self.state = "blocked"    # nowhere open: stand, and give up at the timeout
                return stop("stop", "no way round the obstacle")
            heading = self._probes[0]
            err = wrap_angle(heading - pose.theta)
            if abs(err) > ROAM_ALIGNED:
                return Command("drive", 0.0, math.copysign(self.max_turn, err), self.duration,
                               f"turning to look for a way round (detour {self.detours})")
            if clearance < self.stop_dist + DETOUR_OPEN:
                self._probes.pop(0)
                return stop("stop", f"{clearance:.2f} m clear at {math.degrees(heading):.0f} deg; "
                                    "not that way round")
            self._detour_from = (pose.x, pose.y)
            self._side = 1.0 if wrap_angle(heading - self._detour_line) >= 0.0 else -1.0
        heading = self._probes[0]
        gone = math.hypot(pose.x - self._detour_from[0], pose.y - self._detour_from[1])
        stuck = False
        if self._progress is None:
            self._progress = (now, gone)
        elif now - self._progress[0] >= PROGRESS_S:
            stuck = gone - self._progress[1] < PROGRESS_M
            self._progress = (now, gone)
        if clearance < self.stop_dist and gone < DETOUR_FALSE_START:
            # the heading looked open while turning onto it, but is not: try the next one
            self._probes.pop(0)
            self._detour_from, self._progress = None, None
            return stop("stop", f"{clearance:.2f} m clear at {math.degrees(heading):.0f} deg after all; "
                                "not that way round")
        if gone >= self._detour_dist or clearance < self.stop_dist or stuck:
            self.state, self._blocked_since, self._progress = "driving", None, None
            return stop("stop", f"went {gone:.1f} m round the obstacle; approaching again")
        angular = max(-self.max_turn, min(self.max_turn, self.gain * wrap_angle(heading - pose.theta)))
        return Command("drive", self.speed, angular, self.duration,
                       f"going round the obstacle ({gone:.1f} of {self._detour_dist:g} m)")

    # -- closing in ---------------------------------------------------------------------
    def _close(self, now: float, pose: Pose2D, clearance: float) -> Command:
        """Creep to the last estimate with the target out of view; scan again when it stops
        gaining ground."""
        distance = math.hypot(self.goal[0] - pose.x, self.goal[1] - pose.y)
        if distance <= self.standoff:
            return self._end("reached", f"target {distance:.2f} m away by its last estimate, within "
                                        f"the {self.standoff:g} m standoff")
        if self._progress is None or distance < self._progress[1] - PROGRESS_M:
            self._progress = (now, distance)
        elif now - self._progress[0] > PROGRESS_S:
            if self.detours < MAX_DETOURS:
                return self._start_detour(now, pose, ROUND_OFFSETS, DETOUR_ROUND,
                                          f"cannot close in further than {distance:.2f} m; going round")
            self._enter_scan(pose)
            return stop("stop", f"cannot close in further than {distance:.2f} m on the estimate; "
                                "scanning for the target")
        if self._blocking(clearance, distance):
            return self._blocked(now, pose, clearance)
        self._blocked_since = None
        self.state = "closing"
        bearing = self._goal_bearing(pose)
        angular = max(-CLOSE_TURN, min(CLOSE_TURN, self.gain * bearing))
        linear = self.speed * MIN_SPEED_FRACTION if abs(bearing) < CLOSE_ALIGNED else 0.0
        return Command("drive", linear, angular, self.duration,
                       f"closing in on the target's last estimate, {distance:.2f} m away")

    def _end(self, state: str, reason: str, cause: Cause | None = None) -> Command:
        self.state, self.reason, self.cause = state, reason, cause
        return stop(state, reason, cause=cause)
