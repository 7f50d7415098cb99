"""The manipulator: PLAN_GRASP → PRE_GRASP → GRASP → VERIFY_GRASP, place and release, as jobs.

Like the navigator, each new camera frame drives one cycle, so every decision
rests on a fresh view and the cadence follows the camera in sim time or wall
time alike (:class:`~fetchd.perception.frame_pump.FramePump`: the manipulator's
own thread on a wall clock, inline on the perception thread in lockstep).
A cycle reads the arm, advances the job's phase (:mod:`.grasping`,
:mod:`.placing`) and renews the phase's arm command through the robot, whose
control loop forwards it with its limits, deadlines and e-stop. Commands are
short-lived (``command_duration``), so a manipulator that stalls leaves an arm
that holds.

Each job ends with one ``manipulation`` event whose ``result`` is ``held``,
``placed``, ``reached``, ``not_held`` or ``failed``, with a structured
``cause`` (:mod:`.outcome`) and, for a grasp, every attempt's plan and
verification signals. Progress (phase changes) comes as ``manipulation``
events with ``state: "progress"``. An e-stop, a fault or a stop ends the job
(the robot's stop hooks call :meth:`Manipulator.cancel`).

Phases that need no image (a release, a named pose, a place's descent and
open) also cycle on the clock when frames are late (:mod:`.ticker`): a stalled
camera must not leave a gripper that never opens.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import Any, Mapping

from ..description import DEFAULT, RobotDescription
from ..drivers.types import RGBDFrame
from ..errors import CommandRejected, FetchdError
from ..events import EventBus
from ..navigation.params import section as nav_section
from ..navigation.params import with_clearance
from ..perception.frame_pump import FramePump
from ..settings import section
from ..targets import Target, TargetError
from .bin_look import BinLookPhases
from .grasping import GraspPhases
from .ik import TopDownIK
from .job import ManipJob
from .motion import MoveRunner, Progress
from .outcome import Attempt, Cause, ManipOutcome, Result
from .params import GraspSettings
from .placing import PlacePhases
from .poses import PoseError, named_pose
from .ticker import FRAMELESS_PHASES, ArmTicker

log = logging.getLogger(__name__)


class ManipulationError(FetchdError):
    """A request that cannot be started (bad target or point, busy, nothing held)."""


class Manipulator(GraspPhases, PlacePhases, BinLookPhases):
    """Owns the arm's jobs; thread-safe requests, one worker (or the perception thread in lockstep)."""

    def __init__(self, config: Mapping[str, Any], robot, perception, navigator, events: EventBus,
                 picture_dir: str | Path, description: RobotDescription = DEFAULT) -> None:
        self.cfg = section(config, "manipulation")
        self.grasp_settings = GraspSettings.from_mapping(self.cfg)
        self.robot = robot
        self.perception = perception
        self.navigator = navigator
        self.events = events
        self.clock = robot.clock
        self.description = description
        self.ik = TopDownIK(description.arm)
        #: the reactive corridor and closing gap a grasp's base moves keep, as the approach does
        self.nav_settings = nav_section(with_clearance(config, description))
        self.runner = MoveRunner(robot, self.cfg)
        self.picture_dir = Path(picture_dir)
        self.last_result: dict | None = None
        self.last_picture: str | None = None
        self.holding: dict | None = None      # what the last verified grasp holds (for place)
        self._job: ManipJob | None = None
        self._jobs = 0                        # jobs started so far: each job's id
        self._lock = threading.RLock()
        self._pump = FramePump("fetchd-manipulator", self.clock, self._safe_cycle)
        self.last_cycle = -float("inf")          # clock time of the last cycle, frame-driven or not
        self.ticker = ArmTicker("fetchd-manipulator-tick", self.clock, self._frameless,
                                lambda: self.last_cycle, lambda: self._safe_cycle(None, None))
        self.cycle_ms = 0.0
        perception.add_listener(self._on_frame)

    # -- requests (any thread) -------------------------------------------------------
    def grasp(self, target: Target | str) -> dict:
        return self._begin(ManipJob("grasp", target=self._target(target)))

    def pick(self, target: Target | str) -> dict:
        target = self._target(target)
        if self.navigator is None:
            raise ManipulationError("pick needs navigation, which is not running")
        with self._lock:
            job = ManipJob("pick", target=target, phase="approach")
            job.nav_before = self.navigator.last_result
            self._begin(job)
            try:
                self.navigator.approach(target)
            except FetchdError as exc:
                self._finish(Result.FAILED, Cause.NAVIGATION, f"cannot start the approach: {exc}")
                raise ManipulationError(f"pick {target}: {exc}") from None
            return self.status()

    def place(self, point: tuple[float, float, float] | None = None, target: Target | str | None = None) -> dict:
        if self.holding is None:
            raise ManipulationError("place: the gripper holds nothing (grasp or pick first)")
        self.ensure_still_held("place")
        seen_at = self.stale_bin(target)
        if seen_at is not None:
            job = ManipJob("place", phase="place_look", place_target=str(Target.parse(target)))
            status = self._begin(job)          # refused here on an e-stop or fault, before the head moves
            self.look_at(seen_at)
            log.info("manipulation: place into the bin behind %s: looking where it was last seen, "
                     "(%.2f, %.2f) in the base frame", target, seen_at[0], seen_at[1])
            return status
        job = ManipJob("place", phase="place_above")
        job.place_point, job.line = self._place_plan(point, target)
        x, y, z = job.place_point
        log.info("manipulation: place at (%.3f, %.3f, %.3f) in the base frame%s", x, y, z,
                 f", into the bin behind {target}" if target is not None else "")
        return self._begin(job)

    def release(self) -> dict:
        return self._begin(ManipJob("release", phase="place_open"))

    def arm_pose(self, name: str) -> dict:
        if self.holding is not None and name == "handover":
            self.ensure_still_held("hand-over")
        try:
            targets = named_pose(self.description, name, self.cfg.carry_height)
        except PoseError as exc:
            raise ManipulationError(str(exc)) from None
        job = ManipJob("arm_pose", phase="pose", pose_name=name)
        job.move = self.pose_move(name, targets)
        return self._begin(job)

    def cancel(self, reason: str | None = None, cause: Cause = Cause.CANCELLED) -> dict:
        """End the job as failed with ``cause``; the robot's stop hooks call this with no
        arguments on a stop, an e-stop or a fault (the cause then says which)."""
        with self._lock:
            job = self._job
            if job is not None:
                if reason is None and self.robot.safety.estop_reason is not None:
                    cause, reason = Cause.ESTOP, f"e-stop: {self.robot.safety.estop_reason}"
                elif reason is None and self.robot.safety.fault_reason is not None:
                    cause, reason = Cause.REJECTED, f"fault: {self.robot.safety.fault_reason}"
                self._finish(Result.FAILED, cause, reason or f"{job.kind} cancelled")
                # a cycle may have renewed a command between the stop and this lock: end them all,
                # so a stop or an e-stop leaves nothing of the job moving
                self.robot.joints.drop("arm", "gripper", "head")
                if job.phase in ("reposition", "place_look", "place_face_bin"):
                    self.robot.stop_base()
            return self.status()

    def _target(self, target: Target | str) -> Target:
        try:
            return Target.parse(target)
        except TargetError as exc:
            raise ManipulationError(str(exc)) from None

    def _begin(self, job: ManipJob) -> dict:
        with self._lock:
            self.robot.safety.check_can_move()   # an e-stop or fault refuses the job at once
            if self._job is not None:
                self._finish(Result.FAILED, Cause.REPLACED,
                             f"{self._job.kind} replaced by a new {job.kind} request")
            job.started = job.phase_started = self.last_cycle = self.clock.now()
            self._jobs += 1
            job.id = self._jobs
            self._job = job
            self.ticker.wake()
            self.events.publish("manipulation", state="started", **job.to_dict())
            log.info("manipulation: %s started%s", job.kind, f" ({job.target})" if job.target else "")
            return self.status()

    # -- frames ----------------------------------------------------------------------
    def _on_frame(self, frame: RGBDFrame, detections=None) -> None:
        if self._job is not None:      # idle: no hand-over, no wake-up
            self._pump.offer(frame, detections)

    def start(self) -> None:
        self._pump.start()
        self.ticker.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._pump.stop(timeout)
        self.ticker.stop(timeout)

    def _frameless(self) -> bool:
        job = self._job
        return job is not None and job.phase in FRAMELESS_PHASES

    def _safe_cycle(self, frame: RGBDFrame, detections) -> None:
        try:
            self.cycle(frame, detections)
        except Exception as exc:
            log.exception("manipulation cycle failed")
            with self._lock:
                if self._job is not None:
                    self._finish(Result.FAILED, Cause.ERROR, f"manipulation error: {type(exc).__name__}: {exc}")

    def cycle(self, frame: RGBDFrame | None, detections=None) -> None:
        """One step of the current job on ``frame`` (``detections`` None: the detector skipped it;
        ``frame`` None: the ticker's cycle of a phase that needs no image)."""
        if self._pump.stopped:
            return
        t0 = time.perf_counter()
        with self._lock:
            job = self._job
            if job is None:
                return
            if frame is None and job.phase not in FRAMELESS_PHASES:
                return                  # the job moved on to a phase that needs the camera
            now = self.last_cycle = self.clock.now()
            if now - job.started > self.cfg.job_timeout:
                self._finish(Result.FAILED, Cause.TIMEOUT,
                             f"{job.kind} did not end within manipulation.job_timeout = {self.cfg.job_timeout:g} s")
                return
            try:
                self.step(job, frame, detections, now)
            except CommandRejected as exc:
                self._finish(Result.FAILED, Cause.REJECTED, f"motion rejected: {exc}")
        self.cycle_ms = (time.perf_counter() - t0) * 1000.0

    def step(self, job: ManipJob, frame: RGBDFrame, detections, now: float) -> None:
        handler = getattr(self, f"_phase_{job.phase}", None)
        if handler is None:
            raise RuntimeError(f"no handler for manipulation phase {job.phase!r}")
        handler(job, frame, detections, now)

    # -- phases' shared tools ---------------------------------------------------------
    def enter(self, job: ManipJob, phase: str, note: str = "") -> None:
        job.phase = phase
        job.phase_started = self.clock.now()
        job.move = None
        text = f"{phase}: {note}" if note else phase
        job.history.append(text)
        log.info("manipulation: %s %s", job.kind, text)
        self.events.publish("manipulation", state="progress", id=job.id, job=job.kind, phase=phase,
                            attempt=job.attempt, note=note)

    def readings(self):
        arm = self.robot.drivers["arm"]
        return arm.joint_state(), arm.gripper()

    def run_move(self, job: ManipJob, now: float):
        """Advance and renew ``job.move``; returns its :class:`~.motion.Progress`."""
        joints, gripper = self.readings()
        progress = self.runner.update(job.move, now, joints, gripper)
        if progress.value == "moving":
            self.runner.send(job.move, now, joints)
        return progress

    def advance(self, job: ManipJob, now: float, next_phase: str, make_next) -> tuple[Cause, str] | None:
        """Run ``job.move``; once it is done enter ``next_phase`` with the move ``make_next()``
        builds. Returns the failure's cause and reason if the arm stopped short or ran out of
        time (the caller decides: re-grasp or end the job), else None."""
        progress = self.run_move(job, now)
        if progress is Progress.DONE:
            nxt = make_next()
            self.enter(job, next_phase)
            job.move = nxt
            return None
        if progress is Progress.MOVING:
            return None
        cause = Cause.BLOCKED if progress is Progress.BLOCKED else Cause.TIMEOUT
        return cause, (f"{job.move.name}: the arm {progress.value} at waypoint {job.move.index + 1} "
                       f"of {len(job.move.waypoints)}")

    def _finish(self, result: Result, cause: Cause | None, reason: str, **extra: Any) -> None:
        job, self._job = self._job, None
        if job is None:
            return
        if job.kind == "pick" and job.phase == "approach" and self.navigator is not None \
                and cause is not Cause.NAVIGATION:
            self.navigator.cancel(f"pick {result.value}: {reason}")
        attempts = tuple(job.attempts)
        outcome = ManipOutcome(job.kind, None if job.target is None else str(job.target), result, cause,
                               reason, attempts, {**extra, "id": job.id, "sim_time": self.clock.now() - job.started,
                                                  "picture": job.picture})
        self.last_result = outcome.to_dict()
        log.info("manipulation: %s %s (%s%s)", job.kind, result.value,
                 "" if cause is None else f"{cause.value}: ", reason)
        self.events.publish("manipulation", **self.last_result)

    def save_picture(self, job: ManipJob, frame: RGBDFrame, det, outcome) -> None:
        """The grasp picture (:mod:`.picture`) beside the map pictures; a drawing failure is logged,
        never a failed grasp."""
        if not self.cfg.pictures:
            return
        try:
            from .picture import grasp_picture, save_grasp_picture
            pic = grasp_picture(frame, det.box, outcome, gripper=self.description.arm.gripper,
                                settings=self.grasp_settings, label=str(job.target), confidence=det.confidence)
            what = getattr(getattr(outcome, "cause", None), "value", None) or getattr(outcome, "kind", "plan")
            stamp = time.strftime("%Y%m%d-%H%M%S")
            path = self.picture_dir / f"grasp-{stamp}-{job.attempt}-{what}.png"
            self.last_picture = job.picture = str(save_grasp_picture(path, pic.image))
            if self.cfg.save_frames:
                from .frame_file import save_grasp_frame
                save_grasp_frame(path.with_suffix(".npz"), frame, det.box, str(job.target))
        except Exception:
            log.exception("could not save the grasp picture to %s", self.picture_dir)

    def record_attempt(self, job: ManipJob, result: str, reason: str) -> None:
        plan = None if job.plan is None else job.plan.to_dict()
        if plan is not None and job.chosen is not None and job.chosen is not job.plan:
            plan["chosen"] = job.chosen.to_dict()     # an alternative: the yaw this attempt ran
        yaw = job.chosen.yaw if job.chosen is not None else None
        job.attempts.append(Attempt(job.attempt, yaw, result, reason, plan,
                                    None if job.verdict is None else job.verdict.to_dict()))

    def jobs_started(self) -> int:
        """How many jobs have started so far: the next one's id is this plus one."""
        with self._lock:
            return self._jobs

    def status(self) -> dict:
        job = self._job
        return {"job": None if job is None else job.to_dict(), "holding": self.holding,
                "last_result": self.last_result, "last_picture": self.last_picture,
                "cycle_ms": round(self.cycle_ms, 2), "frameless_cycles": self.ticker.ticks}
