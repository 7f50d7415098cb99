"""Mapped-mode behaviours: the 360° scan, frontier exploration, travel and the approach
(whose path's end is chosen in :mod:`.approach_route`).

A mixin of :class:`~.navigator.Navigator`, kept apart so the navigator itself
is about requests, threads and cycles, and this file about what the robot does
on the map in one cycle. Each behaviour returns a
:class:`~.commands.Command`; the navigator applies it. The state they share is
the navigator's map (``grid``), path follower, frontier blacklist, perception
and the current :class:`~.job.Job`.
"""

from __future__ import annotations

import logging
import math

import cv2
import numpy as np

from ..drivers.types import Pose2D, RGBDFrame, wrap_angle
from ..targets import Kind, Target
from .approach import Approach
from .approach_route import approach_route
from .astar import nearest_free
from .commands import Command, failed, stop
from .frontiers import find_frontiers, prefer_current
from .job import Job
from .outcome import Cause
from .reactive import Clearance, forward_clearance, travel_room
from .route import clear_of_obstacles, plan_crossing, plan_route, traversable
from .sighting import Sighting
from .squeeze import plan_squeeze, squeeze_traversable
from .target_kinds import kind_of
from .trail import retrace

log = logging.getLogger("fetchd.navigation.navigator")

#: how often (cycles) exploration re-chooses its frontier while following
REPLAN_EVERY = 25
#: creeping speed for the last centimetres of an approach (m/s)
CREEP_SPEED = 0.08
#: recovery after a reactive stop: back up this slowly for this long, so the obstacle,
#: too near to be mapped (rays start at navigation.ray_min), comes into mapping range
BACKUP_SPEED = -0.1
BACKUP_TIME = 2.0
#: a backward step needs no mapped obstacle this far (m) past the robot's clearance radius,
#: straight behind and at these angles (rad) either side of straight behind
BACKUP_LOOK = 0.03
BACKUP_ARC = (0.0, math.radians(40.0), -math.radians(40.0))
#: reactive stops on the way to one frontier before it is blacklisted
MAX_REACTIVE_STOPS = 3
#: frontier plans tried per cycle
MAX_PLANS_PER_CYCLE = 4
#: fallback exploration when no frontier passes the filters (see _next_frontier): look-outs
#: for rejected frontiers of at least this many cells, this many tried per cycle; a look-out
#: is the reachable cell nearest the frontier, if the frontier is within ray range of it
FALLBACK_MIN_CELLS = 3
FALLBACK_TRIES = 3
#: the final creep fails when it gains less than this (m) in this long (s)
CREEP_PROGRESS = 0.02
CREEP_TIMEOUT = 15.0
#: a creep stopped by navigation.closing_gap counts as reached within the standoff plus this (m):
#: the grasp then decides (it turns the base, or says out of reach) rather than the mission
#: falling back to vision mode, whose approach has no closing gap
CLOSING_REACH = 0.18
#: reactive stops a goto or home takes (each one replans) before it fails as blocked
MAX_TRAVEL_STOPS = 8
#: an approach that takes more than MAX_TRAVEL_STOPS reactive stops, over at least this long (s),
#: without getting this much (m) nearer its target fails unreachable (the mission then tries vision mode)
APPROACH_STOP_PROGRESS = 0.3
APPROACH_STOP_TIME = 30.0
#: reactive stops on a trip home after which it takes the trail, even where the map has a path:
#: the map's way keeps running into something the grid does not hold (nearer the camera than
#: navigation.ray_min, or below the depth band), and the trail is floor the robot drove
HOME_TRAIL_AFTER_STOPS = 4
#: a trip is retraced along the trail only to a goal the trail came this near (m)
TRAIL_GOAL_NEAR = 0.5
#: times an approach that lost sight of its target restarts from perception's estimate
MAX_APPROACH_RESTARTS = 3
#: turn rate (rad/s) of the 360° scans: at 5 frames a second the camera turns 9° a frame, so
#: the detector sees an object in six or seven frames of a turn and every heading is mapped
SCAN_RATE = 0.8
#: the phases of a job turning in place to look around (see MappedBehaviours._scan)
SCANS = ("near_scan", "scan")
#: times a goto or home backs straight out of the inflated margin (BACKUP_TIME each) before planning
MAX_BACKOUTS = 3


def _at_estimate(now: float, target) -> Sighting:
    """A centred sighting at a confirmed target's estimate: the approach plans to it, and no
    re-centring or lost-sight rule fires, while the camera is (by design) pointed elsewhere."""
    return Sighting(now, 0.0, 0.0, 1.0, (target.position[0], target.position[1]))


class MappedBehaviours:
    """The navigator's mapped-mode controllers (see the module docstring)."""

    def _scan(self, job: Job, pose: Pose2D) -> Command | None:
        """A 360-degree turn in place (so the map starts with a full view); None when done. A
        ``near_scan`` (the head down at the target's near tilt) comes first where the target is
        believed to lie within NEAR_RANGE; the ordinary scan follows it."""
        if job.last_theta is not None:
            job.scanned += abs(wrap_angle(pose.theta - job.last_theta))
        job.last_theta = pose.theta
        if job.scanned >= 2 * math.pi:
            job.phase = "scan" if job.phase == "near_scan" else "explore"
            job.scanned, job.last_theta = 0.0, None
            return None if job.phase == "explore" else stop("stop", "near scan done; scanning farther")
        what = "near scan, head down" if job.phase == "near_scan" else "scan"
        return Command("drive", 0.0, min(SCAN_RATE, self.cfg.max_turn_rate),
                       self.cfg.command_duration,
                       f"360-degree {what} ({math.degrees(job.scanned):.0f} deg)")

    def _explore(self, job: Job, pose: Pose2D, now: float, clearance: float,
                 sighting_xy: tuple[float, float] | None) -> Command:
        if job.phase in SCANS:
            cmd = self._scan(job, pose)
            if cmd is not None:
                return cmd
        goal = job.goal_frontier
        if goal is not None:
            distance = math.hypot(goal[0] - pose.x, goal[1] - pose.y)
            if self.blacklist.update(now, distance):
                log.info("navigation: frontier (%.2f, %.2f) blacklisted: no progress", *goal)
                job.goal_frontier = None
            elif job.cycles % REPLAN_EVERY != 0 or job.goal_is_fallback:
                # (a look-out is followed to the end: re-choosing among look-outs as the robot
                # moves made it swing between two for ever, seen in the simulator)
                cmd = self._follow(now, pose, clearance)
                if cmd.kind == "drive":
                    return cmd
                if cmd.kind == "reached":
                    job.goal_frontier = None
                    self.blacklist.release()
                    if job.goal_is_fallback:   # one look from each such spot: never loop back
                        self.blacklist.add(goal, now, "looked from here")
                    job.phase = "scan"  # look around from the new spot
                    return stop("stop", "frontier reached; scanning")
                job.goal_frontier = None  # replan after a reactive stop
        return self._next_frontier(job, pose, now, sighting_xy)

    def _next_frontier(self, job: Job, pose: Pose2D, now: float,
                       sighting_xy: tuple[float, float] | None) -> Command:
        free, unknown = self._search_masks(job)
        blocked = ~traversable(self.grid)
        self.report = find_frontiers(free, unknown, self.grid.occupied(),
                                     self.grid.world_to_cell(pose.x, pose.y), self.cfg,
                                     cell_to_world=self.grid.cell_to_world, blacklist=self.blacklist,
                                     sighting=sighting_xy, traversable=~blocked)
        # each failed plan can cost up to the expansion cap; try a few per cycle (failures are
        # blacklisted, so the next cycle moves on) rather than stall a lockstep frame for seconds
        ranked = prefer_current(self.report.frontiers, job.goal_frontier)
        best = [(f.goal, "exploring towards") for f in ranked[:MAX_PLANS_PER_CYCLE]]
        cmd = self._pursue_first(job, best, pose, now, blocked, reach=0.0)
        if cmd is not None:
            return cmd
        job.reactive_stops = 0
        if len(self.report.frontiers) > MAX_PLANS_PER_CYCLE:
            return stop("stop", "no path to the best frontiers yet; trying the next ones")
        # A gap the robot fits but the planner's margin shuts (a doorway split by a wall that ends
        # in it, a door frame drawn a cell thick at a slant) leaves a whole room's frontiers
        # unreachable: squeeze through it, keeping only the robot's own clearance (:mod:`.squeeze`).
        cmd = self._squeeze_to_frontier(job, pose, now, ~blocked, sighting_xy)
        if cmd is not None:
            return cmd
        # Nothing passed the filters. Views through a doorway are thin fans of rays, whose far
        # frontiers are small, hug the door frame, or are cut off from the robot's free space
        # (the floor just past a door seen at a slant was never in view, and a few stray hits on
        # a door frame close the inflated gap). Before declaring the home explored, go and look
        # from the reachable spot nearest each, the biggest unexplored first: from there the
        # filters apply again, and rays through the door clear the stray hits.
        for _, goal, note in self._lookouts(pose, blocked, self.cfg.frontier_min_robot_dist)[:FALLBACK_TRIES]:
            cmd = self._pursue_first(job, [(goal, note)], pose, now, blocked, reach=0.0, fallback=True)
            if cmd is not None:
                return cmd
        # Still nothing: a frontier cut off by unknown space or by the inflation of uncertain hits
        # may open when the robot crosses them at a cost (the reactive check guards the way).
        cmd = self._cross_to_frontier(job, pose, now)
        if cmd is not None:
            return cmd
        if job.kind == "explore":
            return stop("reached", "exploration complete: no frontier left")
        return failed(Cause.NOT_FOUND, "the home is explored and the target was not found")

    def _search_masks(self, job: Job) -> tuple[np.ndarray, np.ndarray]:
        """``(searched floor, unsearched)`` for the frontiers of ``job``'s search: the map's free
        (and swept) cells and its unknown ones; for a target read only from near (a tag:
        ``search_range``) free floor never seen from within that range counts as unsearched."""
        grid = self.grid
        free = grid.free() | grid.swept
        unknown = grid.unknown() & ~grid.swept
        reach = kind_of(job.target, self.cfg).search_range
        if reach is not None:
            near = grid.seen_within(reach) | grid.swept
            unknown = unknown | (free & ~near)
            free = free & near
        return free, unknown

    def _lookouts(self, pose: Pose2D, blocked, min_dist: float) -> list:
        """For each frontier the filters rejected (bar the ones too close to matter), the cell
        the robot can reach that is nearest it, if the frontier lies within ray range
        (``ray_max``) of that cell, so a scan there can see it: (frontier size, (x, y), note),
        biggest first, then nearest the robot."""
        grid = self.grid
        start = nearest_free(blocked, grid.world_to_cell(pose.x, pose.y),
                             self.cfg.robot_radius / grid.resolution + 2)
        rejected = [r for r in self.report.rejected
                    if r.reason != "too_close" and r.size >= FALLBACK_MIN_CELLS]
        if start is None or not rejected:
            return []
        _, comp = cv2.connectedComponents((~blocked).astype(np.uint8), connectivity=4)   # as A* moves
        rr, cc = np.nonzero(comp == comp[start])
        xs, ys = grid.cell_to_world(rr, cc)
        in_range = self.cfg.ray_max
        out: list = []
        for r in rejected:
            d2 = (xs - r.goal[0]) ** 2 + (ys - r.goal[1]) ** 2
            i = int(np.argmin(d2))
            spot = (float(xs[i]), float(ys[i]))
            if (d2[i] > in_range ** 2 or self.blacklist.contains(spot)
                    or math.hypot(spot[0] - pose.x, spot[1] - pose.y) < min_dist
                    or any(math.hypot(spot[0] - o[1][0], spot[1] - o[1][1]) < 0.5 for o in out)):
                continue
            what = r.reason.replace("_", " ")
            article = "an" if what[0] in "aeiou" else "a"
            out.append((r.size, spot, f"looking closer at {article} {what} frontier at ({r.goal[0]:.2f}, "
                                      f"{r.goal[1]:.2f}): going to"))
        return sorted(out, key=lambda g: (-g[0], math.hypot(g[1][0] - pose.x, g[1][1] - pose.y)))

    def _squeeze_to_frontier(self, job: Job, pose: Pose2D, now: float, normal: np.ndarray,
                             sighting_xy: tuple[float, float] | None) -> Command | None:
        """Set out through a narrow gap for the best frontier that passes the filters only when
        the robot may squeeze (:func:`.squeeze.squeeze_traversable`); a few tried a cycle, each
        failure blacklisted; followed to the end like a look-out, then blacklisted."""
        grid = self.grid
        tight = squeeze_traversable(grid)
        free, unknown = self._search_masks(job)
        report = find_frontiers(free, unknown, grid.occupied(),
                                grid.world_to_cell(pose.x, pose.y), self.cfg,
                                cell_to_world=grid.cell_to_world, blacklist=self.blacklist,
                                sighting=sighting_xy, traversable=tight)
        for f in report.frontiers[:FALLBACK_TRIES]:
            route = plan_squeeze(grid, (pose.x, pose.y), f.goal, normal=normal)
            if route.ok:
                return self._set_out_for(job, f.goal, route.waypoints, pose, now,
                                         "squeezing through a narrow gap to a frontier")
            self.blacklist.add(f.goal, now, f"no path even squeezing: {route.reason}")
        return None

    def _cross_to_frontier(self, job: Job, pose: Pose2D, now: float) -> Command | None:
        """Set out across unknown or uncertain cells for the biggest rejected frontier that has
        such a path (tried ``FALLBACK_TRIES`` a cycle; each failure is blacklisted)."""
        rejected = sorted((r for r in self.report.rejected
                           if r.reason in ("unreachable", "near_obstacle", "too_small")
                           and r.size >= FALLBACK_MIN_CELLS and not self.blacklist.contains(r.goal)),
                          key=lambda r: -r.size)
        for r in rejected[:FALLBACK_TRIES]:
            route = plan_crossing(self.grid, (pose.x, pose.y), r.goal, reach=self.cfg.robot_radius)
            if route.ok:
                return self._set_out_for(job, r.goal, route.waypoints, pose, now,
                                         f"crossing unknown space to a {r.reason.replace('_', ' ')} frontier")
            self.blacklist.add(r.goal, now, f"no path even across unknown space: {route.reason}")
        return None

    def _set_out_for(self, job: Job, goal, waypoints, pose: Pose2D, now: float, what: str) -> Command:
        """Follow ``waypoints`` to a fallback frontier ``goal`` (a squeeze or a crossing), pursued
        in the blacklist so a goal that is never reached is given up."""
        job.goal_frontier = goal
        job.goal_is_fallback = True
        self.path = waypoints
        self.follower.set_path(waypoints)
        self.blacklist.pursue(goal, now, math.hypot(goal[0] - pose.x, goal[1] - pose.y))
        return stop("plan", f"{what} at ({goal[0]:.2f}, {goal[1]:.2f})")

    def _pursue_first(self, job: Job, goals, pose: Pose2D, now: float, blocked,
                      reach: float, fallback: bool = False) -> Command | None:
        """Set out for the first of ``goals`` ((x, y), note) that has a path; blacklist the rest tried."""
        for goal, note in goals:
            route = plan_route(self.grid, (pose.x, pose.y), goal, reach=reach,
                               blocked=blocked)
            if route.ok:
                job.goal_frontier = goal
                job.goal_is_fallback = fallback
                self.path = route.waypoints
                self.follower.set_path(route.waypoints)
                self.blacklist.pursue(goal, now, math.hypot(goal[0] - pose.x, goal[1] - pose.y))
                return stop("plan", f"{note} ({goal[0]:.2f}, {goal[1]:.2f})")
            log.debug("navigation: no path to (%.2f, %.2f) (%s): %s; blacklisted", goal[0], goal[1], note,
                      route.reason)
            self.blacklist.add(goal, now, f"no path: {route.reason}")
        return None

    def _travel(self, job: Job, pose: Pose2D, now: float, clearance: float,
                goal: tuple[float, float], reach: float) -> Command:
        """Go to ``goal``: through known free space; failing that through a gap narrower than the
        margin (:mod:`.squeeze`), or across the unknown at a cost; and, going home, back along the
        trail the robot drove (:mod:`.trail`)."""
        if job.phase == "plan" or not self.follower.remaining:
            if math.hypot(goal[0] - pose.x, goal[1] - pose.y) <= max(reach, self.cfg.waypoint_tolerance):
                return stop("reached", f"at ({goal[0]:.2f}, {goal[1]:.2f})")
            if job.reactive_stops > MAX_TRAVEL_STOPS:
                return failed(Cause.BLOCKED, f"{job.reactive_stops} reactive stops on the way to "
                                             f"({goal[0]:.2f}, {goal[1]:.2f})")
            backout = self._back_out(job, pose, now)
            if backout is not None:
                return backout
            waypoints, job.route, why = self._route_to(job, pose, goal, reach)
            if waypoints is None:
                return failed(Cause.UNREACHABLE, f"no path to ({goal[0]:.2f}, {goal[1]:.2f}): {why}")
            self.path = waypoints
            self.follower.set_path(waypoints)
            job.phase = "follow"
            if job.route != "map":
                self.events.publish("navigation", state="progress", job=job.kind,
                                    note=f"{why}: going by the {job.route}")
        cmd = self._follow(now, pose, clearance)
        if cmd.kind == "replan":
            job.phase = "plan"
        return cmd

    def _back_out(self, job: Job, pose: Pose2D, now: float) -> Command | None:
        """Back straight out of the inflated margin before planning a trip, while the floor behind
        is floor the robot has swept (``MAX_BACKOUTS`` times at most); None when there is no need.

        An approach creeps up to its target inside the margin of what the target stands on or
        next to; a plan from there starts along that obstacle, and the reactive check stops
        every try (seen in the simulator: a return home that never left the banana's side).
        The way out is the way the robot came in, backwards, over cells its footprint swept.
        """
        grid = self.grid
        if job.backouts >= MAX_BACKOUTS:
            return None
        r, c = grid.world_to_cell(pose.x, pose.y)
        if not grid.in_bounds(r, c) or clear_of_obstacles(grid)[r, c]:   # (the trail runs in it)
            return None
        back = -BACKUP_SPEED * BACKUP_TIME
        br, bc = grid.world_to_cell(pose.x - back * math.cos(pose.theta), pose.y - back * math.sin(pose.theta))
        if not grid.in_bounds(br, bc) or not grid.swept[br, bc] or grid.occupied()[br, bc]:
            return None
        job.backouts += 1
        job.recover_until = now + BACKUP_TIME
        return Command("drive", BACKUP_SPEED, 0.0, self.cfg.command_duration,
                       f"backing out of the obstacles' margin before planning ({job.backouts} of {MAX_BACKOUTS})")

    def _route_to(self, job: Job, pose: Pose2D, goal, reach: float):
        """``(waypoints or None, route kind, why)``: the first of map, squeeze (:mod:`.squeeze`),
        crossing and trail (home, or a goto to a place the trail passed: the mission's trip to
        where its command was given); such a trip that the map's way has stopped
        :data:`HOME_TRAIL_AFTER_STOPS` times takes the trail first (in random world 1 a return
        home failed ``blocked`` after 9 reactive stops, on a map that showed a way)."""
        start = (pose.x, pose.y)
        retraceable = job.kind in ("home", "goto")
        if retraceable and job.reactive_stops >= HOME_TRAIL_AFTER_STOPS:
            trail = self._trail_route(start, goal)
            if trail is not None:
                return trail, "trail", f"{job.reactive_stops} reactive stops on the map's way"
        route = plan_route(self.grid, start, goal, reach=reach)
        if route.ok:
            return route.waypoints, "map", ""
        why = route.reason
        squeeze = plan_squeeze(self.grid, start, goal, reach=reach)
        if squeeze.ok:
            return squeeze.waypoints, "squeeze", f"no path with the full margin ({why})"
        crossing = plan_crossing(self.grid, start, goal, reach=reach)
        if crossing.ok:
            return crossing.waypoints, "crossing", f"no path through known free space ({why})"
        trail = self._trail_route(start, goal) if retraceable else None
        if trail is not None:
            return trail, "trail", f"no path on the map ({why})"
        return None, "map", why

    def _trail_route(self, start, goal):
        """Waypoints from ``start`` back along the driven trail to ``goal`` (:func:`.trail.retrace`),
        or None when there is no trail to follow or it never came within TRAIL_GOAL_NEAR of
        ``goal`` (the last leg, from the trail to the goal, is off the floor the robot drove).
        Why a goto too: the mission goes back to where its command was given with a goto, and
        in random world 1, after a search in vision mode, that trip failed "no path" 10 m out."""
        waypoints = retrace(self.localisation.trail(), goal, near=TRAIL_GOAL_NEAR)
        return [start, *waypoints[1:]] if len(waypoints) >= 2 else None

    def _mapped_approach(self, job: Job, frame: RGBDFrame, sighting: Sighting | None,
                         pose: Pose2D, now: float) -> Command:
        approach = self._approach
        confirmed = self.perception.best(str(job.target))
        if confirmed is None and approach.state in ("following", "aligning") and job.creep_best is None:
            # the estimate being approached is gone: perception withdrew it, having seen its
            # spot empty (fetchd.perception.refutation); search on rather than drive to it
            log.info("navigation: the %s estimate was withdrawn; exploring again", job.target)
            self._approach = approach = Approach(self._aim_config(job.target))
            self.path, job.phase = [], "explore"
            self.follower.clear()
            self.robot.stop_base()
        if confirmed is None and approach.state == "idle":
            seen = sighting.world if sighting is not None else None
            self._ahead = forward_clearance(frame, self.cfg)
            return self._explore(job, pose, now, self._ahead.distance, seen)
        if job.phase in (*SCANS, "explore"):
            job.phase = "approach"
            self.robot.stop_base()
        if job.creep_best is not None and approach.goal is not None:
            # closing the last centimetres on the estimate: a target this near may be too low or
            # too big for the camera to hold (a bin's tag fills the view), so losing sight of it
            # is no failure here; the creep's own progress timeout ends a creep that is stuck
            if confirmed is not None:
                approach.goal = (confirmed.position[0], confirmed.position[1])
            box = sighting.box if sighting is not None else None
            return self._creep(job, pose, approach.goal, travel_room(frame, self.cfg, box), now)
        if confirmed is not None and (not kind_of(job.target, self.cfg).seen_while_driving
                                      or self._detouring(pose, confirmed.position, frame)
                                      or (sighting is None and approach.last is None)):
            # the camera is not pointed at the target: by design (the head looks down while
            # driving to a face), because the path leads around a table or through a door, or
            # because it was confirmed before this approach began and is out of view now (a bin
            # seen while searching, or one the robot stands at with its tag below the camera:
            # waiting for a sighting stood the robot still for a whole return, random seed 5).
            # Approach the confirmed estimate as if it were in view and centred, so the
            # re-centring and lost-sight rules (meant for the straight run at the target) do not
            # fight the path
            sighting = _at_estimate(now, confirmed)
        cmd = approach.update(now, pose, sighting)
        if cmd.kind == "failed" and confirmed is not None and job.restarts < MAX_APPROACH_RESTARTS:
            # out of view for a while (the path turned away from it), but perception still
            # holds a confirmed estimate: start the approach again from that estimate
            job.restarts += 1
            log.info("navigation: %s; restarting the approach from the estimate (%d of %d)",
                     cmd.reason, job.restarts, MAX_APPROACH_RESTARTS)
            self._approach = approach = Approach(self._aim_config(job.target))
            # a centred sighting at the estimate makes the fresh approach plan to it now
            cmd = approach.update(now, pose, _at_estimate(now, confirmed))
        if cmd.kind == "plan":
            route = self._approach_route((pose.x, pose.y), cmd.goal, kind_of(job.target, self.cfg).standoff,
                                         self._facing(job.target), job.avoid)
            if not route.ok:
                # no path yet: keep exploring, preferring frontiers near the sighting
                approach.request_replan()
                job.phase = "explore"
                self._ahead = forward_clearance(frame, self.cfg)
                return self._explore(job, pose, now, self._ahead.distance, cmd.goal)
            self.path = route.waypoints
            self.follower.set_path(route.waypoints)
            return stop("plan", cmd.reason)
        if cmd.kind == "follow":
            box = sighting.box if sighting is not None else None
            self._ahead = forward_clearance(frame, self.cfg, box)
            fcmd = self._follow(now, pose, self._ahead.distance)
            if fcmd.kind == "drive":
                return fcmd
            if fcmd.kind == "reached":
                return self._creep(job, pose, approach.goal, travel_room(frame, self.cfg, box), now)
            # a reactive stop, or no path in hand: plan again from the latest estimate
            if fcmd.kind == "replan" and self._approach_stopped(job, pose, approach.goal, now):
                return failed(Cause.UNREACHABLE, f"{job.approach_stops} reactive stops in "
                                                 f"{now - job.stops_since:.0f} s on the way to the {job.target} "
                                                 f"without getting {APPROACH_STOP_PROGRESS:g} m nearer")
            approach.request_replan()
            return stop("stop", fcmd.reason)
        return cmd

    @staticmethod
    def _approach_stopped(job: Job, pose: Pose2D, goal, now: float) -> bool:
        """Count a reactive stop of an approach; True once more than MAX_TRAVEL_STOPS of them came
        over at least APPROACH_STOP_TIME without the robot getting APPROACH_STOP_PROGRESS nearer
        the target: whatever stops it is not something a replan gets round (it planned, drove and
        stopped every 0.3 s for the last 500 s of a job in random world 13, knobs on, 1.56 m from
        the banana). The time keeps a robot that starts among furniture (nine stops in ten
        seconds, random world 17) from giving up before the map has shown it the way out."""
        if goal is None:
            return False
        distance = math.hypot(goal[0] - pose.x, goal[1] - pose.y)
        if job.stops_best is None or distance < job.stops_best - APPROACH_STOP_PROGRESS:
            job.stops_best, job.approach_stops, job.stops_since = distance, 0, now
        job.approach_stops += 1
        return job.approach_stops > MAX_TRAVEL_STOPS and now - job.stops_since >= APPROACH_STOP_TIME

    def _facing(self, target) -> float | None:
        """The map heading a tag target faces (perception's :meth:`facing`), else None."""
        facing = getattr(self.perception, "facing", None)
        if target is None or Target.parse(target).kind is not Kind.TAG or facing is None:
            return None
        return facing(str(target))

    def _approach_route(self, start, goal, standoff: float, facing: float | None = None, avoid=()):
        """The approach's path on the navigator's map (:func:`.approach_route.approach_route`)."""
        return approach_route(self.grid, start, goal, standoff, facing, avoid)

    def _detouring(self, pose: Pose2D, target, frame: RGBDFrame) -> bool:
        """Whether the path in hand first leads off the target's bearing by more than the
        re-centring threshold (``drift_stop_px`` in angle): turning onto such a leg would
        push the target off centre, the drift rule would turn back to it, replan, and the
        two would take turns for ever (seen in the simulator around tables)."""
        tol = self.cfg.waypoint_tolerance
        ahead = [w for w in self.follower.remaining if math.hypot(w[0] - pose.x, w[1] - pose.y) > tol]
        if not ahead:
            return False
        wx, wy = ahead[0]
        off = wrap_angle(math.atan2(wy - pose.y, wx - pose.x) - math.atan2(target[1] - pose.y, target[0] - pose.x))
        return abs(off) > math.atan2(self.cfg.drift_stop_px, frame.intrinsics.fx)

    def _follow(self, now: float, pose: Pose2D, clearance: float) -> Command:
        """The follower's command, with the reactive depth check applied to forward motion only
        (turning in place next to a table is how the robot gets away from it)."""
        cmd = self.follower.update(now, pose)
        if cmd.kind == "drive" and cmd.linear > 0.0 and clearance < self.cfg.reactive_stop_dist:
            self.follower.halt_for_obstacle()
            self._map_what_stopped(pose)
            job = self._job
            if job is not None:
                job.recover_until = now + BACKUP_TIME
                job.reactive_stops += 1
                if job.goal_frontier is not None and job.reactive_stops >= MAX_REACTIVE_STOPS:
                    self.blacklist.add(job.goal_frontier, now, "reactive stops on every try")
                    job.reactive_stops = 0
            return stop("replan", f"obstacle {clearance:.2f} m ahead (reactive stop); backing up, "
                                  f"then replanning")
        return cmd

    def _map_what_stopped(self, pose: Pose2D) -> None:
        """Put what the reactive check stopped at into the map (:meth:`.grid.OccupancyGrid.mark_obstacles`),
        at the pose its frame was taken from, so the replan goes round it rather than into it."""
        ahead: Clearance | None = self._ahead
        if ahead is None or ahead.near.size == 0:
            return
        at = pose if self._frame_pose is None else self._frame_pose
        c, s = math.cos(at.theta), math.sin(at.theta)
        bx, by = ahead.near
        added = self.grid.mark_obstacles(at.x + c * bx - s * by, at.y + s * bx + c * by)
        if added:
            log.info("navigation: %d cells the reactive check stopped at are now obstacles on the map", added)

    def _backing(self, job: Job, pose: Pose2D, now: float) -> Command | None:
        """A recovery's backward step, or None (the recovery ends: replan from here) when the map
        shows an obstacle just behind the robot.

        The camera looks ahead only, so what is behind is known only from the map (a chair leg
        passed on the way in): a blind backup once drove the base into one after a reactive stop,
        where it stuck with its wheels spinning (simulator, random seed 17). Unknown floor behind
        does not stop it: refusing that too left the robot stopping and replanning in place at
        every reactive stop (the backup is what breaks that loop; measured: 3 of the first 4
        bench worlds timed out)."""
        grid = self.grid
        reach = self.cfg.robot_radius + BACKUP_LOOK
        occupied = grid.occupied()
        for off in BACKUP_ARC:
            heading = pose.theta + math.pi + off
            r, c = grid.world_to_cell(pose.x + reach * math.cos(heading), pose.y + reach * math.sin(heading))
            if grid.in_bounds(r, c) and occupied[r, c] and not grid.swept[r, c]:
                job.recover_until = now
                note = "not backing up: the map shows an obstacle just behind; replanning from here"
                if not job.history or job.history[-1] != note:
                    job.history.append(note)
                return None
        return Command("drive", BACKUP_SPEED, 0.0, self.cfg.command_duration,
                       "backing away from an obstacle too near to map")

    def _stalled(self, job: Job, now: float, why: str | None = None) -> None:
        """Driving was commanded but the robot has not moved (:mod:`.stall`, or the localiser saw the
        wheels slip: ``why``): treat it as a reactive stop — back up, then replan (a frontier that
        keeps wedging the robot is blacklisted, a goto or home that keeps stalling fails blocked
        like one that keeps meeting obstacles)."""
        self.follower.clear()
        job.recover_until = now + BACKUP_TIME
        job.reactive_stops += 1
        if job.kind in ("goto", "home"):
            job.phase = "plan"
        elif job.goal_frontier is not None and job.reactive_stops >= MAX_REACTIVE_STOPS:
            self.blacklist.add(job.goal_frontier, now, "the robot stalls on the way")
            job.goal_frontier = None
            job.reactive_stops = 0
        elif job.goal_frontier is not None:
            job.goal_frontier = None
        if self._approach is not None and job.kind == "approach" and job.phase == "approach":
            self._approach.request_replan()
        note = ((why or f"stalled: driving commanded for {self.cfg.stall_time:g} s without moving")
                + "; backing up, then replanning")
        log.info("navigation: %s", note)
        job.history.append(note)
        self.events.publish("navigation", state="progress", job=job.kind, note=note)

    def _creep(self, job: Job, pose: Pose2D, goal, room: float, now: float) -> Command:
        """The path ends short of the target (its cell is an obstacle): inch up to the standoff.

        ``room`` is how far the round body can drive ahead before it touches something
        (:func:`.reactive.travel_room`): the corridor's square corner stopped a creep at a table
        edge met 25° off square centimetres early, short of the reach (random world 3).
        Gives up (failed) when the distance has not shrunk by CREEP_PROGRESS within
        CREEP_TIMEOUT: the target stands where the base cannot get near enough.
        """
        if goal is None:
            return stop("stop", "no target estimate")
        bearing = wrap_angle(math.atan2(goal[1] - pose.y, goal[0] - pose.x) - pose.theta)
        distance = math.hypot(goal[0] - pose.x, goal[1] - pose.y)
        target_standoff = kind_of(job.target, self.cfg).standoff
        standoff = target_standoff - self.cfg.standoff_margin   # aim inside it
        if distance <= standoff:
            return stop("reached", f"target {distance:.2f} m away by its estimate, within the "
                                   f"{target_standoff:g} m standoff")
        if job.creep_best is None or distance < job.creep_best - CREEP_PROGRESS:
            job.creep_best, job.creep_since = distance, now
        elif now - job.creep_since > CREEP_TIMEOUT:
            return failed(Cause.UNREACHABLE, f"cannot get closer than {distance:.2f} m to the "
                                             f"target (standoff {target_standoff:g} m)")
        if room < self.cfg.closing_gap:
            # the target stands on or behind something (its table's edge): this is as near as the
            # base goes with room for the arm to unfold; near enough for the arm, it is reached
            if distance <= target_standoff + CLOSING_REACH:
                return stop("reached", f"target {distance:.2f} m away by its estimate: as near as the "
                                       f"obstacle {room:.2f} m ahead of the body allows")
            return stop("stop", f"obstacle {room:.2f} m ahead of the body while closing in, "
                                f"{distance:.2f} m from the target")
        angular = max(-0.5, min(0.5, self.cfg.heading_gain * bearing))
        linear = CREEP_SPEED if abs(bearing) < 0.3 else 0.0
        return Command("drive", linear, angular, self.cfg.command_duration,
                       f"closing in: {distance:.2f} m to the target")
