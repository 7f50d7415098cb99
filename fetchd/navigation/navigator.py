"""The navigator: SEARCH and RETURN as jobs on their own thread.

Each new camera frame drives one cycle (so every decision rests on a fresh
view, and the cadence follows the camera in sim time or wall time alike):

1. integrate the frame into the occupancy grid with the pose *at its capture
   stamp* (the pose buffer the control loop fills);
2. run the current job's controller — a 360° scan, frontier exploration with
   A* and the path follower, the approach rules, or the vision-only mode;
3. turn the controller's command into ``robot.drive(..., source="nav")`` or a
   stop. Commands are short-lived (``navigation.command_duration``), so a
   navigator that stalls leaves a robot that stops on its own.

Jobs: ``explore`` (until no frontier is left or cancelled; pause/resume),
``goto`` (a map position), ``approach`` (search until perception confirms the
target, then approach it to the standoff), ``home``. Each ends with one
``navigation`` event whose ``result`` is ``reached`` or ``failed`` with a
reason, and a map picture saved to the state directory. A mapped-mode failure
says so in its reason, so the mission can fall back to vision mode.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ..drivers.types import Pose2D, RGBDFrame
from ..errors import CommandRejected, FetchdError
from ..events import EventBus
from .approach import Approach
from .commands import Command, stop, wrap_angle
from .follower import PathFollower
from .frontiers import FrontierBlacklist, FrontierReport, find_frontiers
from .grid import OccupancyGrid
from .map_image import render, save_png
from .reactive import forward_clearance
from .route import plan_route, traversable
from .sighting import Sighting
from .target_kinds import LOW_TILT, NEAR_RANGE, kind_of
from .vision import VisionNavigator

log = logging.getLogger(__name__)

#: head tilt while navigating with no target: low enough to see obstacles on the floor ahead
NAV_TILT = LOW_TILT
#: how often (cycles) exploration re-chooses its frontier while following
REPLAN_EVERY = 25
#: creeping speed for the last centimetres of an approach (m/s)
CREEP_SPEED = 0.08
#: recovery after a reactive stop: back up this slowly for this long, so the obstacle,
#: too near to be mapped (rays start at navigation.ray_min), comes into mapping range
BACKUP_SPEED = -0.1
BACKUP_TIME = 2.0
#: reactive stops on the way to one frontier before it is blacklisted
MAX_REACTIVE_STOPS = 3
#: frontier plans tried per cycle
MAX_PLANS_PER_CYCLE = 4
#: fallback exploration when no frontier passes the filters (see _next_frontier)
FALLBACK_MIN_CELLS = 3
FALLBACK_TRIES = 3
FALLBACK_REACH = 0.4
#: the final creep fails when it gains less than this (m) in this long (s)
CREEP_PROGRESS = 0.02
CREEP_TIMEOUT = 15.0
#: times an approach that lost sight of its target restarts from perception's estimate
MAX_APPROACH_RESTARTS = 3


class NavigationError(FetchdError):
    """A navigation request that cannot be started (bad target, busy, no perception)."""


@dataclass
class Job:
    kind: str                                  # explore | goto | approach | home
    mode: str                                  # mapped | vision
    goal: tuple[float, float] | None = None
    target: str | None = None                  # COCO class for approach
    phase: str = "scan"
    paused: bool = False
    started: float = 0.0
    scanned: float = 0.0
    last_theta: float | None = None
    cycles: int = 0
    recover_until: float = -1.0
    tilt: float = NAV_TILT
    reactive_stops: int = 0
    restarts: int = 0
    creep_best: float | None = None
    creep_since: float = 0.0
    goal_frontier: tuple[float, float] | None = None
    history: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"job": self.kind, "mode": self.mode, "goal": self.goal, "target": self.target,
                "phase": self.phase, "paused": self.paused}


class Navigator:
    """Owns the map and runs navigation jobs; thread-safe requests, one worker thread."""

    def __init__(self, config: Mapping[str, Any], robot, perception, poses, events: EventBus,
                 map_dir: str | Path) -> None:
        self.config = config
        self.cfg = config["navigation"]
        self.robot = robot
        self.perception = perception
        self.poses = poses
        self.events = events
        self.clock = robot.clock
        self.map_dir = Path(map_dir)
        start = robot.odometry.pose
        self.grid = OccupancyGrid(config, origin=start)
        self.home = start
        self.blacklist = FrontierBlacklist(config)
        self.follower = PathFollower(config)
        self.report = FrontierReport()
        self.path: list[tuple[float, float]] = []
        self.last_result: dict | None = None
        self.last_map: str | None = None
        self._job: Job | None = None
        self._approach: Approach | None = None
        self._vision: VisionNavigator | None = None
        self._lock = threading.Lock()
        self._frame_ready = threading.Condition()
        self._frame: RGBDFrame | None = None
        self._detections: tuple = ()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.cycle_ms = 0.0
        self.last_command: Command | None = None
        perception.add_listener(self._on_frame)

    # -- requests (any thread) -------------------------------------------------------
    def explore(self, action: str = "start") -> dict:
        with self._lock:
            job = self._job
            if action == "start":
                self._begin(Job("explore", "mapped"))
            elif job is None or job.kind != "explore":
                raise NavigationError(f"no exploration to {action}")
            elif action == "pause":
                job.paused = True
                self.robot.stop_base()
            elif action == "resume":
                job.paused = False
            elif action == "cancel":
                self._finish("failed", "exploration cancelled")
            else:
                raise NavigationError(f"explore action {action!r}: must be start, pause, resume or cancel")
            return self.status()

    def goto(self, x: float, y: float) -> dict:
        if not (math.isfinite(x) and math.isfinite(y)):
            raise NavigationError(f"goto ({x}, {y}): coordinates must be finite metres")
        with self._lock:
            self._begin(Job("goto", "mapped", goal=(float(x), float(y)), phase="plan"))
            return self.status()

    def go_home(self) -> dict:
        with self._lock:
            self._begin(Job("home", "mapped", goal=(self.home.x, self.home.y), phase="plan"))
            return self.status()

    def set_home(self) -> dict:
        self.home = self.robot.odometry.pose
        return {"home": self.home.to_dict()}

    def approach(self, target: str, mode: str | None = None) -> dict:
        mode = mode or self.cfg["mode"]
        if mode not in ("mapped", "vision"):
            raise NavigationError(f"navigation mode {mode!r}: must be 'mapped' or 'vision'")
        with self._lock:
            self._begin(Job("approach", mode, target=target))
            self._approach = Approach(self._aim_config(target))
            self._vision = VisionNavigator(self._aim_config(target)) if mode == "vision" else None
            return self.status()

    def cancel(self) -> dict:
        with self._lock:
            if self._job is not None:
                self._finish("failed", f"{self._job.kind} cancelled")
            return self.status()

    def _aim_config(self, target: str | None) -> Mapping[str, Any]:
        """The config the controllers run on: they aim ``standoff_margin`` inside the target's
        standoff, so estimation error still ends within it."""
        aim = kind_of(target, self.cfg).standoff - float(self.cfg["standoff_margin"])
        return {**self.config, "navigation": {**self.cfg, "standoff": aim}}

    def _begin(self, job: Job) -> None:
        if self._job is not None:
            self._finish("failed", f"{self._job.kind} replaced by a new {job.kind} request")
        job.started = self.clock.now()
        self._job = job
        self.follower.clear()
        self.path = []
        self.blacklist.release()
        kind = kind_of(job.target, self.cfg)
        job.tilt = kind.tilt if job.mode == "vision" else kind.scan_tilt
        try:
            self.robot.move_head(0.0, job.tilt, None, source="nav")
        except CommandRejected as exc:
            self._job = None
            raise NavigationError(f"cannot start {job.kind}: {exc}") from exc
        self.events.publish("navigation", state="started", **job.to_dict())
        log.info("navigation: %s started (%s mode)", job.kind, job.mode)

    # -- frames ----------------------------------------------------------------------
    def _on_frame(self, frame: RGBDFrame, detections=None) -> None:
        """Perception's frame listener; ``detections`` is None when the detector skipped the frame."""
        if not self.clock.realtime:
            # lockstep: decide on this frame before sim time moves on (the camera holds it)
            self._safe_cycle(frame, detections)
            return
        with self._frame_ready:
            self._frame = frame
            self._detections = detections
            self._frame_ready.notify_all()

    def start(self) -> None:
        """On a wall clock, cycles run on the navigator's own thread; in lockstep they run inline
        on the perception thread (see _on_frame), so no thread is needed."""
        if self._thread is None and self.clock.realtime:
            self._thread = threading.Thread(target=self._run, name="fetchd-navigator", daemon=True)
            self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        with self._frame_ready:
            self._frame_ready.notify_all()
        if self._thread is not None:
            self._thread.join(timeout)

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._frame_ready:
                while self._frame is None and not self._stop.is_set():
                    self._frame_ready.wait(0.5)
                frame, self._frame = self._frame, None
                detections = self._detections
            if frame is not None:
                self._safe_cycle(frame, detections)

    def _safe_cycle(self, frame: RGBDFrame, detections) -> None:
        """A cycle whose failure ends the job (with its event) instead of leaving it half-alive."""
        try:
            self.cycle(frame, detections or ())
        except Exception as exc:
            log.exception("navigation cycle failed")
            with self._lock:
                if self._job is not None:
                    self._finish("failed", f"navigation error: {type(exc).__name__}: {exc}")

    # -- one cycle (navigator thread; tests call it directly) ---------------------------
    def cycle(self, frame: RGBDFrame, detections=()) -> None:
        if self._stop.is_set():
            return
        t0 = time.perf_counter()
        try:
            capture_pose = self.poses.pose_at(frame.stamp)
        except FetchdError:
            capture_pose = self.robot.odometry.pose
        self.grid.integrate(frame, capture_pose)
        pose = self.robot.odometry.pose
        self.grid.mark_swept(pose.x, pose.y)
        with self._lock:
            job = self._job
            if job is not None and not job.paused:
                job.cycles += 1
                cmd = self._decide(job, frame, detections, pose)
                self._apply(job, cmd)
        self.cycle_ms = (time.perf_counter() - t0) * 1000.0

    def _decide(self, job: Job, frame: RGBDFrame, detections, pose: Pose2D) -> Command:
        now = self.clock.now()
        if job.kind == "approach" and job.mode == "vision":
            # vision mode steers by the image alone: keep the target in it down to the standoff
            # (the mapped approach closes the last metre on its map estimate instead)
            self._aim_head(job, pose)
        elif job.kind == "approach":
            kind = kind_of(job.target, self.cfg)
            self._tilt(job, kind.scan_tilt if job.phase == "scan" else kind.drive_tilt)
        if now < job.recover_until:
            return Command("drive", BACKUP_SPEED, 0.0, float(self.cfg["command_duration"]),
                           "backing away from an obstacle too near to map")
        if job.kind == "approach":
            sighting = self._sighting(job.target, frame, detections, pose)
            if job.mode == "vision":
                clearance = forward_clearance(frame, self.config,
                                              sighting.box if sighting else None).distance
                return self._vision.update(now, pose, sighting, clearance)
            return self._mapped_approach(job, frame, sighting, pose, now)
        clearance = forward_clearance(frame, self.config).distance
        if job.kind in ("goto", "home"):
            return self._travel(job, pose, now, clearance, job.goal, reach=0.3)
        return self._explore(job, pose, now, clearance, sighting_xy=None)

    # -- the behaviours ------------------------------------------------------------------
    def _scan(self, job: Job, pose: Pose2D) -> Command | None:
        """A 360-degree turn in place (so the map starts with a full view); None when done."""
        if job.last_theta is not None:
            job.scanned += abs(wrap_angle(pose.theta - job.last_theta))
        job.last_theta = pose.theta
        if job.scanned >= 2 * math.pi:
            job.phase, job.scanned, job.last_theta = "explore", 0.0, None
            return None
        return Command("drive", 0.0, float(self.cfg["vision_scan_rate"]) * 1.6,
                       float(self.cfg["command_duration"]),
                       f"360-degree scan ({math.degrees(job.scanned):.0f} deg)")

    def _explore(self, job: Job, pose: Pose2D, now: float, clearance: float,
                 sighting_xy: tuple[float, float] | None) -> Command:
        if job.phase == "scan":
            cmd = self._scan(job, pose)
            if cmd is not None:
                return cmd
        goal = job.goal_frontier
        if goal is not None:
            distance = math.hypot(goal[0] - pose.x, goal[1] - pose.y)
            if self.blacklist.update(now, distance):
                log.info("navigation: frontier (%.2f, %.2f) blacklisted: no progress", *goal)
                job.goal_frontier = None
            elif job.cycles % REPLAN_EVERY != 0:
                cmd = self._follow(now, pose, clearance)
                if cmd.kind == "drive":
                    return cmd
                if cmd.kind == "reached":
                    job.goal_frontier = None
                    self.blacklist.release()
                    job.phase = "scan"  # look around from the new spot
                    return stop("stop", "frontier reached; scanning")
                job.goal_frontier = None  # replan after a reactive stop
        return self._next_frontier(job, pose, now, sighting_xy)

    def _next_frontier(self, job: Job, pose: Pose2D, now: float,
                       sighting_xy: tuple[float, float] | None) -> Command:
        free = self.grid.free() | self.grid.swept
        blocked = ~traversable(self.grid)
        self.report = find_frontiers(free, self.grid.unknown() & ~self.grid.swept, self.grid.occupied(),
                                     self.grid.world_to_cell(pose.x, pose.y), self.config,
                                     cell_to_world=self.grid.cell_to_world, blacklist=self.blacklist,
                                     sighting=sighting_xy)
        # each failed plan can cost up to the expansion cap; try a few per cycle (failures are
        # blacklisted, so the next cycle moves on) rather than stall a lockstep frame for seconds
        best = [(f.goal, "exploring towards") for f in self.report.frontiers[:MAX_PLANS_PER_CYCLE]]
        cmd = self._pursue_first(job, best, pose, now, blocked, reach=0.0)
        if cmd is not None:
            return cmd
        job.reactive_stops = 0
        if len(self.report.frontiers) > MAX_PLANS_PER_CYCLE:
            return stop("stop", "no path to the best frontiers yet; trying the next ones")
        # Nothing passed the filters. Views through a doorway are thin fans of rays, whose far
        # frontiers are small or hug the door frame; before declaring the home explored, go and
        # look from nearer the nearest of those (the filters apply again from there).
        min_dist = float(self.cfg["frontier_min_robot_dist"])
        fallback = sorted(((r.goal, f"looking closer at a {r.reason.replace('_', ' ')} frontier at")
                           for r in self.report.rejected
                           if r.reason in ("too_small", "near_obstacle") and r.size >= FALLBACK_MIN_CELLS
                           and not self.blacklist.contains(r.goal)
                           and math.hypot(r.goal[0] - pose.x, r.goal[1] - pose.y) >= min_dist),
                          key=lambda g: math.hypot(g[0][0] - pose.x, g[0][1] - pose.y))
        cmd = self._pursue_first(job, fallback[:FALLBACK_TRIES], pose, now, blocked, reach=FALLBACK_REACH)
        if cmd is not None:
            return cmd
        if job.kind == "explore":
            return stop("reached", "exploration complete: no frontier left")
        return stop("failed", "mapped mode: the home is explored and the target was not found")

    def _pursue_first(self, job: Job, goals, pose: Pose2D, now: float, blocked,
                      reach: float) -> Command | None:
        """Set out for the first of ``goals`` ((x, y), note) that has a path; blacklist the rest tried."""
        for goal, note in goals:
            route = plan_route(self.grid, (pose.x, pose.y), goal, reach=reach,
                               blocked=blocked)
            if route.ok:
                job.goal_frontier = goal
                self.path = route.waypoints
                self.follower.set_path(route.waypoints)
                self.blacklist.pursue(goal, now, math.hypot(goal[0] - pose.x, goal[1] - pose.y))
                return stop("plan", f"{note} ({goal[0]:.2f}, {goal[1]:.2f})")
            self.blacklist.add(goal, now, f"no path: {route.reason}")
        return None

    def _travel(self, job: Job, pose: Pose2D, now: float, clearance: float,
                goal: tuple[float, float], reach: float) -> Command:
        if job.phase == "plan" or not self.follower.remaining:
            route = plan_route(self.grid, (pose.x, pose.y), goal, reach=reach)
            if not route.ok:
                return stop("failed", f"mapped mode: no path to ({goal[0]:.2f}, {goal[1]:.2f}): {route.reason}")
            self.path = route.waypoints
            self.follower.set_path(route.waypoints)
            job.phase = "follow"
        cmd = self._follow(now, pose, clearance)
        if cmd.kind == "replan":
            job.phase = "plan"
        return cmd

    def _mapped_approach(self, job: Job, frame: RGBDFrame, sighting: Sighting | None,
                         pose: Pose2D, now: float) -> Command:
        approach = self._approach
        confirmed = self.perception.best(job.target)
        if confirmed is None and approach.state == "idle":
            seen = sighting.world if sighting is not None else None
            return self._explore(job, pose, now, forward_clearance(frame, self.config).distance, seen)
        if job.phase in ("scan", "explore"):
            job.phase = "approach"
            self.robot.stop_base()
        if job.creep_best is not None and approach.goal is not None:
            # closing the last centimetres on the estimate: a target this near may be too low or
            # too big for the camera to hold (a bin's tag fills the view), so losing sight of it
            # is no failure here; the creep's own progress timeout ends a creep that is stuck
            if confirmed is not None:
                approach.goal = (confirmed.position[0], confirmed.position[1])
            box = sighting.box if sighting is not None else None
            return self._creep(job, pose, approach.goal, forward_clearance(frame, self.config, box).distance, now)
        if confirmed is not None and (not kind_of(job.target, self.cfg).seen_while_driving
                                      or self._detouring(pose, confirmed.position, frame)):
            # the camera is not pointed at the target, by design: the head looks down while
            # driving to a face, or the path leads around a table or through a door. Approach
            # the confirmed estimate as if it were in view and centred, so the re-centring and
            # lost-sight rules (meant for the straight run at the target) do not fight the path
            sighting = Sighting(now, 0.0, 0.0, 1.0, (confirmed.position[0], confirmed.position[1]))
        cmd = approach.update(now, pose, sighting)
        if cmd.kind == "failed" and confirmed is not None and job.restarts < MAX_APPROACH_RESTARTS:
            # out of view for a while (the path turned away from it), but perception still
            # holds a confirmed estimate: start the approach again from that estimate
            job.restarts += 1
            log.info("navigation: %s; restarting the approach from the estimate (%d of %d)",
                     cmd.reason, job.restarts, MAX_APPROACH_RESTARTS)
            self._approach = approach = Approach(self._aim_config(job.target))
            # a centred sighting at the estimate makes the fresh approach plan to it now
            cmd = approach.update(now, pose, Sighting(now, 0.0, 0.0, 1.0,
                                                      (confirmed.position[0], confirmed.position[1])))
        if cmd.kind == "plan":
            route = plan_route(self.grid, (pose.x, pose.y), cmd.goal,
                               reach=kind_of(job.target, self.cfg).standoff + 0.35)
            if not route.ok:
                # no path yet: keep exploring, preferring frontiers near the sighting
                approach.request_replan()
                job.phase = "explore"
                return self._explore(job, pose, now, forward_clearance(frame, self.config).distance,
                                     cmd.goal)
            self.path = route.waypoints
            self.follower.set_path(route.waypoints)
            return stop("plan", cmd.reason)
        if cmd.kind == "follow":
            box = sighting.box if sighting is not None else None
            clearance = forward_clearance(frame, self.config, box).distance
            fcmd = self._follow(now, pose, clearance)
            if fcmd.kind == "drive":
                return fcmd
            if fcmd.kind == "reached":
                return self._creep(job, pose, approach.goal, clearance, now)
            # a reactive stop, or no path in hand: plan again from the latest estimate
            approach.request_replan()
            return stop("stop", fcmd.reason)
        return cmd

    def _detouring(self, pose: Pose2D, target, frame: RGBDFrame) -> bool:
        """Whether the path in hand first leads off the target's bearing by more than the
        re-centring threshold (``drift_stop_px`` in angle): turning onto such a leg would
        push the target off centre, the drift rule would turn back to it, replan, and the
        two would take turns for ever (seen in the simulator around tables)."""
        tol = float(self.cfg["waypoint_tolerance"])
        ahead = [w for w in self.follower.remaining if math.hypot(w[0] - pose.x, w[1] - pose.y) > tol]
        if not ahead:
            return False
        wx, wy = ahead[0]
        off = wrap_angle(math.atan2(wy - pose.y, wx - pose.x) - math.atan2(target[1] - pose.y, target[0] - pose.x))
        return abs(off) > math.atan2(float(self.cfg["drift_stop_px"]), frame.intrinsics.fx)

    def _follow(self, now: float, pose: Pose2D, clearance: float) -> Command:
        """The follower's command, with the reactive depth check applied to forward motion only
        (turning in place next to a table is how the robot gets away from it)."""
        cmd = self.follower.update(now, pose)
        if cmd.kind == "drive" and cmd.linear > 0.0 and clearance < float(self.cfg["reactive_stop_dist"]):
            self.follower.clear()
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

    def _creep(self, job: Job, pose: Pose2D, goal, clearance: float, now: float) -> Command:
        """The path ends short of the target (its cell is an obstacle): inch up to the standoff.

        Gives up (failed) when the distance has not shrunk by CREEP_PROGRESS within
        CREEP_TIMEOUT: the target stands where the base cannot get near enough.
        """
        if goal is None:
            return stop("stop", "no target estimate")
        bearing = wrap_angle(math.atan2(goal[1] - pose.y, goal[0] - pose.x) - pose.theta)
        distance = math.hypot(goal[0] - pose.x, goal[1] - pose.y)
        target_standoff = kind_of(job.target, self.cfg).standoff
        standoff = float(self._aim_config(job.target)["navigation"]["standoff"])
        if distance <= standoff:
            return stop("reached", f"target {distance:.2f} m away by its estimate, within the "
                                   f"{target_standoff:g} m standoff")
        if job.creep_best is None or distance < job.creep_best - CREEP_PROGRESS:
            job.creep_best, job.creep_since = distance, now
        elif now - job.creep_since > CREEP_TIMEOUT:
            return stop("failed", f"mapped mode: cannot get closer than {distance:.2f} m to the "
                                  f"target (standoff {target_standoff:g} m)")
        if clearance < min(float(self.cfg["reactive_stop_dist"]), distance - standoff):
            return stop("stop", f"obstacle {clearance:.2f} m ahead while closing in")
        angular = max(-0.5, min(0.5, float(self.cfg["heading_gain"]) * bearing))
        linear = CREEP_SPEED if abs(bearing) < 0.3 else 0.0
        return Command("drive", linear, angular, float(self.cfg["command_duration"]),
                       f"closing in: {distance:.2f} m to the target")

    def _aim_head(self, job: Job, pose: Pose2D) -> None:
        """Tilt further once the target is near, so it stays in the image down to the standoff
        (further down for an object, further up for a face)."""
        best = self.perception.best(job.target)
        near = best is not None and math.hypot(best.position[0] - pose.x,
                                               best.position[1] - pose.y) < NEAR_RANGE
        kind = kind_of(job.target, self.cfg)
        self._tilt(job, kind.near_tilt if near else kind.tilt)

    def _tilt(self, job: Job, tilt: float) -> None:
        if tilt != job.tilt:
            job.tilt = tilt
            self.robot.move_head(0.0, tilt, None, source="nav")

    def _sighting(self, target: str, frame: RGBDFrame, detections, pose: Pose2D) -> Sighting | None:
        ours = [d for d in detections if d.class_name == target]
        if not ours:
            return None
        det = max(ours, key=lambda d: d.confidence)
        best = self.perception.best(target)
        world = None if best is None else (best.position[0], best.position[1])
        rng = None if world is None else math.hypot(world[0] - pose.x, world[1] - pose.y)
        intr = frame.intrinsics
        u = (det.x1 + det.x2) / 2.0
        return Sighting(frame.stamp, u, intr.cx, intr.fx, world, rng, det.box)

    # -- commands and results ------------------------------------------------------------
    def _apply(self, job: Job, cmd: Command) -> None:
        last = self.last_command
        if last is None or (last.kind, last.reason) != (cmd.kind, cmd.reason):
            pose = self.robot.odometry.pose
            log.debug("navigation t=%.1f at (%.2f, %.2f, %.0f deg) %s: %s", self.clock.now(), pose.x, pose.y,
                      math.degrees(pose.theta), cmd.kind, cmd.reason)
        self.last_command = cmd
        if cmd.kind in ("reached", "failed"):
            self._finish(cmd.kind, cmd.reason)
            return
        if cmd.kind == "drive":
            try:
                self.robot.drive(cmd.linear, cmd.angular, cmd.duration, source="nav")
            except CommandRejected as exc:
                self._finish("failed", f"motion rejected: {exc}")
            return
        self.robot.stop_base()
        if cmd.reason and (not job.history or job.history[-1] != cmd.reason):
            job.history.append(cmd.reason)
            self.events.publish("navigation", state="progress", job=job.kind, note=cmd.reason)

    def _finish(self, result: str, reason: str) -> None:
        job, self._job = self._job, None
        self.robot.stop_base()
        self.follower.clear()
        self.blacklist.release()
        if job is None:
            return
        pose = self.robot.odometry.pose
        self.last_map = self._save_map(job)
        self.last_result = {"job": job.kind, "mode": job.mode, "result": result, "reason": reason,
                            "pose": pose.to_dict(), "map": self.last_map,
                            "sim_time": self.clock.now() - job.started}
        if job.kind == "approach" and self._approach is not None and self._approach.goal:
            self.last_result["target"] = {"class": job.target, "x": self._approach.goal[0],
                                          "y": self._approach.goal[1]}
        log.info("navigation: %s %s (%s); map %s", job.kind, result, reason, self.last_map)
        self.events.publish("navigation", **self.last_result)

    def _save_map(self, job: Job) -> str | None:
        try:
            target = self._approach.goal if (job.kind == "approach" and self._approach) else None
            image = render(self.grid, robot=self.robot.odometry.pose, path=self.path,
                           frontiers=self.report.frontiers, rejected=self.report.rejected, target=target)
            self.map_dir.mkdir(parents=True, exist_ok=True)
            stamp = time.strftime("%Y%m%d-%H%M%S")
            return str(save_png(self.map_dir / f"map-{stamp}-{job.kind}.png", image))
        except Exception:
            log.exception("could not save the map picture to %s", self.map_dir)
            return None

    def map_png(self) -> bytes:
        import cv2
        image = render(self.grid, robot=self.robot.odometry.pose, path=self.path,
                       frontiers=self.report.frontiers, rejected=self.report.rejected,
                       target=self._approach.goal if self._approach else None)
        ok, buf = cv2.imencode(".png", image)
        return buf.tobytes()

    def status(self) -> dict:
        job = self._job
        return {"mode": self.cfg["mode"], "job": job.to_dict() if job else None,
                "home": self.home.to_dict(), "path": [list(p) for p in self.path],
                "frontiers": len(self.report.frontiers),
                "unreachable": [r.to_dict() for r in self.report.rejected_for("unreachable")],
                "blacklisted": self.blacklist.to_list(), "last_result": self.last_result,
                "cycle_ms": round(self.cycle_ms, 2),
                "grid": {"size": self.grid.size, "resolution": self.grid.resolution},
                "command": None if self.last_command is None else {
                    "kind": self.last_command.kind, "linear": self.last_command.linear,
                    "angular": self.last_command.angular, "reason": self.last_command.reason}}
