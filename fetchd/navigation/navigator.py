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
``navigation`` event whose ``result`` is ``reached`` or ``failed``, with a
:class:`~.outcome.Cause` (``cause``) a program can branch on beside the
``reason`` in words, and a map picture saved to the state directory. With
``navigation.vision_fallback`` on, a mapped approach that fails for a cause
vision mode may overcome (:mod:`.fallback`) goes on in vision mode instead,
announced by a ``navigation`` event with ``state: "fallback"``.

The mapped-mode controllers live in :mod:`.mapped` (a mixin), the job state in
:mod:`.job`, and what differs between objects, tag bins and people (head tilt,
standoff) in :mod:`.target_kinds`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..description import DEFAULT, RobotDescription
from ..drivers.types import Pose2D, RGBDFrame
from ..errors import CommandRejected, FetchdError
from ..events import EventBus
from ..perception.frame_pump import FramePump
from ..targets import Target, TargetError
from .approach import Approach
from .commands import Command
from .fallback import fallback_enabled, falls_back_to_vision
from .follower import PathFollower
from .frontiers import FrontierBlacklist, FrontierReport
from .grid import OccupancyGrid
from .job import Job
from .localising import NavLocalisation
from .lookout import lookout_scores
from .map_image import render, save_png
from .mapped import MappedBehaviours
from .outcome import Cause, NavOutcome
from .params import section, with_clearance
from .reactive import Clearance, forward_clearance
from .sighting import Sighting
from .stall import StallWatch
from .target_kinds import NEAR_RANGE, kind_of
from .vision import VisionNavigator

log = logging.getLogger(__name__)


class NavigationError(FetchdError):
    """A navigation request that cannot be started (bad target, busy, no perception)."""


class Navigator(MappedBehaviours):
    """Owns the map and runs navigation jobs; thread-safe requests, one worker thread."""

    def __init__(self, config: Mapping[str, Any], robot, perception, poses, events: EventBus,
                 map_dir: str | Path, description: RobotDescription = DEFAULT) -> None:
        # the clearance radius is the robot's footprint plus the margin (see .params); the
        # daemon passes its drivers' description
        self.config = config = with_clearance(config, description)
        self.cfg = section(config)
        self.robot = robot
        self.perception = perception
        self.poses = poses
        self.events = events
        self.clock = robot.clock
        self.map_dir = Path(map_dir)
        start = robot.odometry.pose
        self.localisation = NavLocalisation(config, self.cfg, robot.map_frame, start)
        self.grid = OccupancyGrid(config, origin=robot.pose)
        #: home is a pose on the (corrected) map
        self.home = robot.pose
        self.blacklist = FrontierBlacklist(config)
        self.follower = PathFollower(config)
        self.stall = StallWatch(config)
        self.report = FrontierReport()
        self.path: list[tuple[float, float]] = []
        self.last_result: dict | None = None
        self.last_map: str | None = None
        self._job: Job | None = None
        self._approach: Approach | None = None
        self._vision: VisionNavigator | None = None
        self._lock = threading.Lock()
        self._pump = FramePump("fetchd-navigator", self.clock, self._safe_cycle)
        self.cycle_ms = 0.0
        #: this cycle's forward-corridor check and the map pose its frame was taken from, for a
        #: reactive stop to map what it stopped at (MappedBehaviours._map_what_stopped)
        self._ahead: Clearance | None = None
        self._frame_pose: Pose2D | None = None
        self.last_command: Command | None = None
        perception.add_listener(self._pump.offer)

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
                self._conclude(Cause.CANCELLED, "exploration cancelled")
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
        self.home = self.robot.pose
        return {"home": self.home.to_dict()}

    def lookout_scores(self, spots, towards) -> list[int]:
        """How good each of ``spots`` (map x, y) is to stand on and look at ``towards`` from, on
        the current map (:mod:`.lookout`): a caller choosing a look-out asks before it drives."""
        with self._lock:
            return lookout_scores(self.grid, [(float(x), float(y)) for x, y in spots],
                                  (float(towards[0]), float(towards[1])))

    def approach(self, target: Target | str, mode: str | None = None,
                 near: tuple[float, float] | None = None, avoid=()) -> dict:
        """Search for ``target`` and approach it in ``mode``. ``near`` (map x, y): where the
        target is believed to lie. A mapped approach starting within NEAR_RANGE of it looks
        round with the head down first (a ``near_scan``): an object the hand dropped, or one a
        failed grasp knocked, lies closer than the search tilt's view of the floor begins
        (about 0.6 m out, with the camera 0.55 m up). ``avoid`` (map points): stand spots a
        mapped approach should not end at while another will do (a grasp from there found the
        target out of the arm's reach)."""
        mode = mode or self.cfg.mode
        if mode not in ("mapped", "vision"):
            raise NavigationError(f"navigation mode {mode!r}: must be 'mapped' or 'vision'")
        try:
            target = Target.parse(target)
        except TargetError as exc:
            raise NavigationError(str(exc)) from None
        if near is not None:
            try:
                near = (float(near[0]), float(near[1]))
            except (TypeError, ValueError, IndexError):
                raise NavigationError(f"near {near!r}: expected a map point (x, y) in metres") from None
            if not all(math.isfinite(v) for v in near):
                raise NavigationError(f"near {near!r}: expected finite metres")
        spots = []
        for spot in avoid or ():
            try:
                x, y = (float(spot[0]), float(spot[1]))
            except (TypeError, ValueError, IndexError):
                raise NavigationError(f"avoid {spot!r}: expected map points (x, y) in metres") from None
            if not (math.isfinite(x) and math.isfinite(y)):
                raise NavigationError(f"avoid {spot!r}: expected finite metres")
            spots.append((x, y))
        with self._lock:
            pose = self.robot.pose
            close = near is not None and math.hypot(near[0] - pose.x, near[1] - pose.y) <= NEAR_RANGE
            self._begin(Job("approach", mode, target=target, avoid=tuple(spots),
                            phase="near_scan" if close and mode == "mapped" else "scan"))
            self._approach = Approach(self._aim_config(target))
            self._vision = (VisionNavigator(self._aim_config(target), search_tilt=kind_of(target, self.cfg).tilt)
                            if mode == "vision" else None)
            return self.status()

    def cancel(self, reason: str | None = None, cause: Cause = Cause.CANCELLED) -> dict:
        """End the job as failed with ``cause`` (a caller whose time budget ran out passes
        ``Cause.TIMEOUT``); a stop or an e-stop calls this with no arguments."""
        with self._lock:
            if self._job is not None:
                self._conclude(cause, reason or f"{self._job.kind} cancelled")
            return self.status()

    def _aim_config(self, target: Target | None) -> Any:
        """The navigation settings the controllers run on: they aim ``standoff_margin`` inside
        the target's standoff, so estimation error still ends within it."""
        aim = kind_of(target, self.cfg).standoff - self.cfg.standoff_margin
        return dataclasses.replace(self.cfg, standoff=aim)

    def _begin(self, job: Job) -> None:
        if self._job is not None:
            self._conclude(Cause.REPLACED, f"{self._job.kind} replaced by a new {job.kind} request")
        job.started = self.clock.now()
        self._job = job
        self.follower.clear()
        self.stall.reset()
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
    def start(self) -> None:
        """On a wall clock, cycles run on the navigator's own thread; in lockstep they run inline
        on the perception thread (:class:`~fetchd.perception.frame_pump.FramePump`)."""
        self._pump.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._pump.stop(timeout)

    def _safe_cycle(self, frame: RGBDFrame, detections) -> None:
        """A cycle whose failure ends the job (with its event) instead of leaving it half-alive."""
        try:
            self.cycle(frame, detections or ())
        except Exception as exc:
            log.exception("navigation cycle failed")
            with self._lock:
                if self._job is not None:
                    self._conclude(Cause.ERROR, f"navigation error: {type(exc).__name__}: {exc}")

    # -- one cycle (navigator thread; tests call it directly) ---------------------------
    def cycle(self, frame: RGBDFrame, detections=()) -> None:
        if self._pump.stopped:
            return
        t0 = time.perf_counter()
        try:
            capture_odom = self.poses.odom_at(frame.stamp)
        except FetchdError:
            capture_odom = self.robot.odometry.pose
        seen = self.localisation.localise(frame, capture_odom)
        if seen.rebuilt:
            self.grid = self.localisation.rebuild(self.grid.origin)
        self.grid.integrate_rays(seen.rays)
        self._frame_pose, self._ahead = seen.pose, None
        self.localisation.record_path(self.robot.odometry.pose)
        pose = self.robot.pose
        self.grid.mark_swept(pose.x, pose.y)
        with self._lock:
            job = self._job
            if job is not None and not job.paused:
                job.cycles += 1
                if seen.slipped and self.clock.now() >= job.recover_until:
                    self._stalled(job, self.clock.now(), "wheel slip: the wheels turned a keyframe's worth while "
                                                         "the scan stayed put (the base is wedged)")
                cmd = self._decide(job, frame, detections, pose)
                self._apply(job, cmd)
        self.cycle_ms = (time.perf_counter() - t0) * 1000.0

    def _decide(self, job: Job, frame: RGBDFrame, detections, pose: Pose2D) -> Command:
        now = self.clock.now()
        if job.kind == "approach" and job.mode != "vision":
            kind = kind_of(job.target, self.cfg)
            self._tilt(job, {"near_scan": kind.near_tilt, "scan": kind.scan_tilt}.get(job.phase, kind.drive_tilt))
        if now < job.recover_until:
            backing = self._backing(job, pose, now)
            if backing is not None:
                return backing
        if job.kind == "approach":
            sighting = self._sighting(job.target, frame, detections, pose)
            if job.mode == "vision":
                clearance = forward_clearance(frame, self.cfg,
                                              sighting.box if sighting else None).distance
                cmd = self._vision.update(now, pose, sighting, clearance)
                # vision mode steers by the image alone: the head keeps the target centred
                # vertically down to the standoff (the mapped approach closes the last metre
                # on its map estimate instead)
                self._tilt(job, self._vision.head_tilt(sighting, frame))
                return cmd
            return self._mapped_approach(job, frame, sighting, pose, now)
        self._ahead = forward_clearance(frame, self.cfg)
        clearance = self._ahead.distance
        if job.kind in ("goto", "home"):
            return self._travel(job, pose, now, clearance, job.goal, reach=0.3)
        return self._explore(job, pose, now, clearance, sighting_xy=None)

    # -- the head ------------------------------------------------------------------------
    def _tilt(self, job: Job, tilt: float) -> None:
        if tilt != job.tilt:
            job.tilt = tilt
            self.robot.move_head(0.0, tilt, None, source="nav")

    def _sighting(self, target: Target, frame: RGBDFrame, detections, pose: Pose2D) -> Sighting | None:
        key = str(target)   # perception files every detection under its target's text
        ours = [d for d in detections if d.class_name == key]
        if not ours:
            return None
        det = max(ours, key=lambda d: d.confidence)
        best = self.perception.best(key)
        world = None if best is None else (best.position[0], best.position[1])
        rng = None if world is None else math.hypot(world[0] - pose.x, world[1] - pose.y)
        intr = frame.intrinsics
        u = (det.x1 + det.x2) / 2.0
        # the optical axis's map heading at capture: the localiser's pose then, plus the camera's
        # yaw on the base (its pan; the optical frame's z axis is the view direction)
        captured = self._frame_pose
        axis = np.asarray(frame.camera_pose, dtype=float)[:3, 2]
        heading = None if captured is None else captured.theta + math.atan2(float(axis[1]), float(axis[0]))
        return Sighting(frame.stamp, u, intr.cx, intr.fx, world, rng, det.box, heading)

    # -- commands and results ------------------------------------------------------------
    def _apply(self, job: Job, cmd: Command) -> None:
        last = self.last_command
        if last is None or (last.kind, last.reason) != (cmd.kind, cmd.reason):
            pose = self.robot.pose
            log.debug("navigation t=%.1f at (%.2f, %.2f, %.0f deg) %s: %s", self.clock.now(), pose.x, pose.y,
                      math.degrees(pose.theta), cmd.kind, cmd.reason)
        self.last_command = cmd
        if cmd.kind in ("reached", "failed"):
            self._conclude(cmd.cause, cmd.reason)
            return
        if cmd.kind == "drive":
            try:
                self.robot.drive(cmd.linear, cmd.angular, cmd.duration, source="nav")
            except CommandRejected as exc:
                self._conclude(Cause.REJECTED, f"motion rejected: {exc}")
                return
            if job.mode == "mapped" and self.stall.commanded(self.clock.now(), cmd.linear, cmd.angular,
                                                             self.robot.pose):
                self._stalled(job, self.clock.now())
            return
        self.stall.reset()
        self.robot.stop_base()
        if cmd.reason and (not job.history or job.history[-1] != cmd.reason):
            job.history.append(cmd.reason)
            self.events.publish("navigation", state="progress", job=job.kind, note=cmd.reason)

    def _conclude(self, cause: Cause | None, reason: str) -> None:
        """End the current job — reached when ``cause`` is None — or, for a mapped approach that
        failed for a cause vision mode may overcome, go on in vision mode if configured."""
        job = self._job
        if job is None:
            return
        outcome = NavOutcome(cause is None, cause, reason, job.kind, job.mode)
        if fallback_enabled(self.cfg) and falls_back_to_vision(outcome):
            self._continue_in_vision(job, outcome)
        else:
            self._finish(outcome)

    def _continue_in_vision(self, job: Job, outcome: NavOutcome) -> None:
        """Replace the failed mapped approach by a vision one for the same target, keeping its
        start time (so the final ``sim_time`` is the whole search) and what failed."""
        self.robot.stop_base()
        self.follower.clear()
        self.path = []
        self.blacklist.release()
        vision = Job("approach", "vision", target=job.target, started=job.started,
                     tilt=job.tilt, fallback_from=outcome.to_dict())
        self._job = vision
        self._approach = Approach(self._aim_config(job.target))
        self._vision = VisionNavigator(self._aim_config(job.target),
                                       search_tilt=kind_of(job.target, self.cfg).tilt)
        log.info("navigation: mapped approach failed (%s: %s); continuing in vision mode",
                 outcome.cause.value, outcome.reason)
        self.events.publish("navigation", state="fallback", **vision.to_dict(),
                            cause=outcome.cause.value, reason=outcome.reason,
                            note=f"mapped mode failed ({outcome.cause.value}): {outcome.reason}; "
                                 "trying vision mode")

    def _finish(self, outcome: NavOutcome) -> None:
        job, self._job = self._job, None
        self.robot.stop_base()
        self.follower.clear()
        self.blacklist.release()
        if job is None:
            return
        pose = self.robot.pose
        self.last_map = self._save_map(job)
        self.last_result = {**outcome.to_dict(), "pose": pose.to_dict(), "map": self.last_map,
                            "sim_time": self.clock.now() - job.started,
                            "odometry": self.robot.odometry.pose.to_dict(), "route": job.route,
                            "unknown_m2": round(self.grid.enclosed_unknown_area(), 2)}
        if job.fallback_from is not None:
            self.last_result["fallback_from"] = job.fallback_from
        if job.kind == "approach" and self._approach is not None and self._approach.goal:
            self.last_result["target"] = {"class": str(job.target), "x": self._approach.goal[0],
                                          "y": self._approach.goal[1]}
        log.info("navigation: %s %s (%s%s); map %s", job.kind, outcome.result,
                 "" if outcome.cause is None else f"{outcome.cause.value}: ", outcome.reason, self.last_map)
        self.events.publish("navigation", **self.last_result)

    def _save_map(self, job: Job) -> str | None:
        try:
            target = self._approach.goal if (job.kind == "approach" and self._approach) else None
            image = render(self.grid, robot=self.robot.pose, path=self.path,
                           frontiers=self.report.frontiers, rejected=self.report.rejected, target=target)
            self.map_dir.mkdir(parents=True, exist_ok=True)
            stamp = time.strftime("%Y%m%d-%H%M%S")
            return str(save_png(self.map_dir / f"map-{stamp}-{job.kind}.png", image))
        except Exception:
            log.exception("could not save the map picture to %s", self.map_dir)
            return None

    def map_png(self) -> bytes:
        import cv2
        image = render(self.grid, robot=self.robot.pose, path=self.path,
                       frontiers=self.report.frontiers, rejected=self.report.rejected,
                       target=self._approach.goal if self._approach else None)
        ok, buf = cv2.imencode(".png", image)
        return buf.tobytes()

    def target(self) -> Target | None:
        """What the running job looks for (None: no job, or one with no target). Cheap, unlike
        :meth:`status`: callers on a per-frame path ask this."""
        job = self._job
        return None if job is None else job.target

    def status(self) -> dict:
        job = self._job
        return {"mode": self.cfg.mode, "job": job.to_dict() if job else None,
                "home": self.home.to_dict(), "path": [list(p) for p in self.path],
                "frontiers": len(self.report.frontiers),
                "unreachable": [r.to_dict() for r in self.report.rejected_for("unreachable")],
                "blacklisted": self.blacklist.to_list(), "last_result": self.last_result,
                "cycle_ms": round(self.cycle_ms, 2), "localisation": self.localisation.status(),
                "grid": {"size": self.grid.size, "resolution": self.grid.resolution},
                "command": None if self.last_command is None else {
                    "kind": self.last_command.kind, "linear": self.last_command.linear,
                    "angular": self.last_command.angular, "reason": self.last_command.reason}}
