"""The grasp job's phases: look, plan, reposition, pre-grasp, descend, close, lift, carry, verify, tuck.

A mixin of :class:`~.manipulator.Manipulator` (which owns the robot, the
settings and the job), one method per phase, each called once per camera
frame with that frame and its detections (None when the detector skipped it).
The order and the reasons behind it are in :mod:`.job`; what each step
computes lives in the pure modules (:mod:`.plan`, :mod:`.ik`, :mod:`.verify`,
:mod:`.looking`), so this file is the sequencing only.

Why the head does not move between the plan and the first verification
look: the "moved" signal compares the depth of the object's old place before
and after, which is only meaningful from the same camera pose.
"""

from __future__ import annotations

import logging
import math

from ..drivers.types import RGBDFrame
from ..navigation.reactive import overhang, travel_room
from .ik import Unreachable
from .job import ManipJob
from .looking import SWEEP_TILTS, detection_point, gripper_box, head_pan_towards, look_tilt, world_to_base
from .motion import ArmMove, Progress
from .outcome import Cause, Result, cause_of
from .plan import GraspRejected, RejectCause, plan_grasp
from .poses import PoseError, arm_top, named_pose, pose_height
from .unfold import unfold_path
from .verify import Verdict, Vote, aperture_signal, between_fingers_signal, decide, moved_signal

log = logging.getLogger(__name__)

#: centring steps before planning on whatever view there is
MAX_CENTRING = 6
#: a box edge this near an image edge (px) is cut by it: the object goes on outside the view
EDGE_PX = 3
#: head step (rad) towards the side where the object is cut off
EDGE_STEP = 0.12
#: lower pre-grasp heights (m above the grasp point) tried when ``pregrasp_height`` is out of reach
PRE_GRASP_FALLBACKS = (0.07, 0.05, 0.03)
#: a head position that shows no target for this long (after it settled) gives way to the next sweep tilt
SWEEP_DWELL = 1.2
#: base motion of a reposition: turn and creep speeds, and when it has arrived
TURN_RATE, CREEP_SPEED = 0.4, 0.08
TURN_DONE, CREEP_DONE = math.radians(2.0), 0.01
#: depth over the body higher than this (m), and than the arm's highest joint or finger tip plus
#: ARM_TOP_MARGIN, is not the arm
STOWED_TOP = 0.29
ARM_TOP_MARGIN = 0.02
#: backing out from under a table top goes this much (m) past the closing gap
BACK_OUT_EXTRA = 0.02
#: before planning, the base moves if the object is further than this from the arm's best workspace
SETTLE_TURN, SETTLE_CREEP = math.radians(10.0), 0.05


class GraspPhases:
    """Phase handlers for ``grasp`` and ``pick`` (see :mod:`.job`)."""

    # -- pick: navigation first ----------------------------------------------------------
    def _phase_approach(self, job: ManipJob, frame: RGBDFrame, detections, now: float) -> None:
        nav = self.navigator
        result = nav.last_result
        if nav.status()["job"] is not None or result is job.nav_before or result is None:
            return
        if result.get("result") == "reached":
            self.enter(job, "look", f"approach reached ({result.get('reason', '')})")
            return
        self._finish(Result.FAILED, Cause.NAVIGATION,
                     f"the approach failed ({result.get('cause')}): {result.get('reason')}", navigation=result)

    # -- look: centre the target --------------------------------------------------------
    def _aim(self, job: ManipJob, tilt: float, pan: float | None = None) -> None:
        head = self.description.head
        job.tilt = min(max(tilt, head.tilt.limit.lower), head.tilt.limit.upper)
        if pan is not None:
            job.pan = min(max(pan, head.pan.limit.lower), head.pan.limit.upper)
        job.head_moved = self.clock.now()
        self.robot.move_head(job.pan, job.tilt, None, source="manipulation")

    def _best_detection(self, job: ManipJob, detections):
        key = str(job.target)
        ours = [d for d in detections or () if d.class_name == key]
        return max(ours, key=lambda d: d.confidence) if ours else None

    def _settled(self, job: ManipJob, frame: RGBDFrame) -> bool:
        return frame.stamp >= job.head_moved + self.cfg.head_settle

    def _phase_look(self, job: ManipJob, frame: RGBDFrame, detections, now: float) -> None:
        if job.tilt is None:
            best = self.perception.best(str(job.target))
            if best is not None:
                point = world_to_base(self.robot.pose, best.position)
                if job.repositions < self.cfg.max_repositions and self._settle_base(job, point):
                    return   # from the tracked position: a close-up the detector misses needs no look first
                self._aim(job, look_tilt(self.description, point, job.pan))
            else:
                self._aim(job, SWEEP_TILTS[0])
            return
        if not self._settled(job, frame) or detections is None:
            return
        det = self._best_detection(job, detections)
        if det is None:
            if now - job.phase_started > self.cfg.look_timeout:
                self._fail_attempt(job, Cause.NOT_FOUND, f"no {job.target} in view after sweeping the head "
                                   f"for {self.cfg.look_timeout:g} s", retry=False)
            elif frame.stamp >= job.head_moved + self.cfg.head_settle + SWEEP_DWELL:
                job.sweep_index = (job.sweep_index + 1) % len(SWEEP_TILTS)
                self._aim(job, SWEEP_TILTS[job.sweep_index])
            return
        intr = frame.intrinsics
        offset = ((det.y1 + det.y2) / 2 - intr.cy) / intr.height
        if job.centring_steps < MAX_CENTRING:
            cut_tilt, cut_pan = _cut_off(det, intr)
            if cut_tilt or cut_pan:
                # the box is cut by the image's edge, so its centre is not the object's: step towards it
                job.centring_steps += 1
                self._aim(job, job.tilt + EDGE_STEP * cut_tilt, job.pan + EDGE_STEP * cut_pan)
                return
            point = detection_point(frame.depth, det.box, intr, frame.camera_pose)
            if abs(offset) > self.cfg.centre_tolerance and point is not None:
                job.centring_steps += 1
                self._aim(job, look_tilt(self.description, point, job.pan))
                return
            if job.repositions < self.cfg.max_repositions and self._back_out_from_under(job, frame):
                return
            if point is not None and job.repositions < self.cfg.max_repositions and self._settle_base(job, point):
                return
        self.enter(job, "plan", f"{job.target} centred ({offset:+.2f} of the image height off the middle)")
        self._phase_plan(job, frame, detections, now)

    def _back_out_from_under(self, job: ManipJob, frame: RGBDFrame) -> bool:
        """Back the base out when the object's table top hangs over the front of the body (the
        approach went under it): the arm would unfold into it. True if a move began."""
        nav = self.nav_settings
        joints, _ = self.readings()
        edge = overhang(frame, nav, max(STOWED_TOP, arm_top(self.description, joints.as_dict()) + ARM_TOP_MARGIN))
        want = nav.robot_radius + nav.closing_gap
        if edge >= want:
            return False
        back = want - edge + BACK_OUT_EXTRA
        pose = self.robot.pose
        job.reposition_goal = (pose.x - back * math.cos(pose.theta), pose.y - back * math.sin(pose.theta),
                               pose.theta)
        job.reposition_turned = True
        job.repositions += 1
        self.enter(job, "reposition", f"something {edge:.2f} m ahead hangs over the body above the stowed "
                   f"arm (the table top): backing {back:.2f} m out from under it")
        return True

    def _settle_base(self, job: ManipJob, point) -> bool:
        """Move the base first if the object is far from the arm's best workspace (straight ahead
        at the best radius for its height): it is then reachable with the most margin, and seen
        whole rather than half hidden by the robot's own body. True if a move began."""
        try:
            hint = self.ik.reposition_hint(point)
        except Unreachable:
            return False      # no base move helps; the plan will say why
        if abs(hint.rotate) <= SETTLE_TURN and abs(hint.creep) <= SETTLE_CREEP:
            return False
        if job.blocked_ahead and hint.creep > 0 and abs(hint.rotate) <= SETTLE_TURN:
            return False      # forward is blocked (the table's edge): plan from here
        self._reposition(job, None, None, "settling into the arm's workspace", point=point, note=hint.reason)
        return True

    # -- plan ----------------------------------------------------------------------------
    def _phase_plan(self, job: ManipJob, frame: RGBDFrame, detections, now: float) -> None:
        det = self._best_detection(job, detections) if detections is not None else None
        if det is None:
            if now - job.phase_started > self.cfg.look_timeout:
                self._fail_attempt(job, Cause.NOT_FOUND, f"{job.target} not detected again to plan on", retry=False)
            return
        try:
            plan = plan_grasp(frame, det.box, self.description, self.grasp_settings)
        except GraspRejected as exc:
            self.save_picture(job, frame, det, exc)
            if exc.cause is RejectCause.OUT_OF_REACH:
                self._reposition(job, frame, det, exc.reason)
            else:
                self._fail_attempt(job, cause_of(exc.cause.value), exc.reason, retry=False)
            return
        self.save_picture(job, frame, det, plan)
        chosen = self._choose(job, plan)
        if chosen is None:
            return
        cand, line, pre = chosen
        job.plan, job.line, job.chosen = plan, line, cand
        job.plan_frame, job.plan_box, job.plan_tilt = frame, tuple(det.box), job.tilt
        lo, hi = self.robot.drivers["arm"].gripper_range
        job.opened_to = min(hi, cand.opening + self.cfg.open_margin)
        job.close_target = max(lo, min(hi, cand.width - self.cfg.squeeze))
        job.tried_yaws.append(cand.yaw)
        self.holding = None
        self.enter(job, "pre_grasp", f"{plan.kind} grasp at ({cand.x:.3f}, {cand.y:.3f}, {plan.z:.3f}) yaw "
                   f"{math.degrees(cand.yaw):.0f}°, opening {job.opened_to * 1000:.0f} mm")
        current = self.robot.drivers["arm"].joint_state().as_dict()
        job.unfold = unfold_path(self.ik, current, line[0].point, cand.yaw)
        job.move = ArmMove("pre_grasp", job.unfold, aperture=job.opened_to)

    def _choose(self, job: ManipJob, plan):
        """The first candidate (best first) whose yaw differs from the tried ones, with its descent."""
        sep = math.radians(self.grasp_settings.alternative_separation_deg)
        cands = [plan, *plan.alternatives]
        fresh = [c for c in cands if all(_yaw_gap(c.yaw, y) >= sep for y in job.tried_yaws)] or cands
        last: Unreachable | None = None
        # a tall object or a high table puts the full pre-grasp height out of reach: come in lower
        rises = [h for h in (self.cfg.pregrasp_height, *PRE_GRASP_FALLBACKS) if h <= self.cfg.pregrasp_height]
        for c in fresh:
            for rise in rises:
                top = (c.x, c.y, plan.z + rise)
                try:
                    line = self.ik.straight_line(top, (c.x, c.y, plan.z), c.yaw, self.cfg.descent_steps)
                except Unreachable as exc:
                    last = exc
                    continue
                return c, line, line[0]
        # where the lowest pre-grasp fits best: the base move aims there (the grasp, lower, fits too)
        pre_point = (plan.x, plan.y, plan.z + min(rises))
        try:
            self.ik.best_radius(pre_point[2])
        except Unreachable as exc:
            if exc.direction == "high":
                self._fail_attempt(job, Cause.TOO_HIGH, f"the grasp point is {plan.z:.3f} m up; with even a "
                                   f"{min(rises) * 100:.0f} cm pre-grasp above it the arm cannot reach it "
                                   f"top-down from anywhere ({exc.reason})", retry=False)
                return None
        if last is not None and self._worth_moving(pre_point):
            # the grasp point is at the edge of the workspace: from the best radius a descent may fit
            self._reposition(job, None, None, last.reason, point=pre_point)
        else:
            self._fail_attempt(job, Cause.JOINT_LIMIT if last is None else cause_of(last.cause.value),
                               f"no candidate grasp has a descent within the arm's limits: {last}", retry=False)
        return None

    # -- reposition: turn and creep so the object lies in the arm's best workspace -----------
    def _worth_moving(self, point) -> bool:
        """A base move is left and would change where the point lies relative to the arm."""
        if self._job is None or self._job.repositions >= self.cfg.max_repositions:
            return False
        try:
            hint = self.ik.reposition_hint(point)
        except Unreachable:
            return False
        return abs(hint.rotate) > TURN_DONE or abs(hint.creep) > CREEP_DONE

    def _reposition(self, job: ManipJob, frame, det, why: str, point=None, note: str | None = None) -> None:
        if job.repositions >= self.cfg.max_repositions:
            self._fail_attempt(job, Cause.OUT_OF_REACH, f"{why} (after {job.repositions} base moves)", retry=False)
            return
        if point is None:
            point = detection_point(frame.depth, det.box, frame.intrinsics, frame.camera_pose)
        if point is None:
            self._fail_attempt(job, Cause.NO_POINTS, f"{why}; no depth to reposition by", retry=False)
            return
        try:
            hint = self.ik.reposition_hint(point)
        except Unreachable as exc:
            self._fail_attempt(job, Cause.OUT_OF_REACH, exc.reason, retry=False)
            return
        pose = self.robot.pose
        theta = pose.theta + hint.rotate
        job.reposition_goal = (pose.x + hint.creep * math.cos(theta), pose.y + hint.creep * math.sin(theta), theta)
        job.reposition_turned = False
        if abs(hint.rotate) > SETTLE_TURN:
            job.blocked_ahead = False       # facing elsewhere: the way ahead is another corridor
        job.repositions += 1
        self.enter(job, "reposition", f"{why}: {note or hint.reason}")

    def _turn_base(self, turn: float) -> None:
        """One cycle's in-place turn towards ``turn`` (rad, left positive) at up to TURN_RATE, slowing
        near the end (a reposition's turn, and the bin look's, :mod:`.bin_look`)."""
        rate = min(TURN_RATE, max(0.1, 2 * abs(turn)))
        self.robot.drive(0.0, math.copysign(rate, turn), self.cfg.command_duration, source="manipulation")

    def _phase_reposition(self, job: ManipJob, frame: RGBDFrame, detections, now: float) -> None:
        gx, gy, gtheta = job.reposition_goal
        pose = self.robot.pose
        dur = self.cfg.command_duration
        turn = math.atan2(math.sin(gtheta - pose.theta), math.cos(gtheta - pose.theta))
        if not job.reposition_turned and abs(turn) > TURN_DONE:
            self._turn_base(turn)
        else:
            job.reposition_turned = True
            ahead = (gx - pose.x) * math.cos(pose.theta) + (gy - pose.y) * math.sin(pose.theta)
            if ahead > CREEP_DONE:
                # forward only on a fresh frame that shows room: the object's table edge may be
                # nearer than the arm's best radius wants (the stowed arm must not go under it)
                nav = self.nav_settings
                if frame is None:
                    self.robot.stop_base()      # no fresh view of the way ahead: hold
                elif (gap := travel_room(frame, nav)) < nav.closing_gap:
                    job.blocked_ahead = True
                    self.robot.stop_base()
                    job.tilt, job.pan, job.centring_steps = None, 0.0, 0
                    self.enter(job, "look", f"repositioned as near as the obstacle {gap:.2f} m ahead allows")
                    return
                else:
                    self.robot.drive(min(CREEP_SPEED, max(0.03, ahead)), 0.0, dur, source="manipulation")
            elif ahead < -CREEP_DONE:
                self.robot.drive(-min(CREEP_SPEED, max(0.03, -ahead)), 0.0, dur, source="manipulation")
            else:
                self.robot.stop_base()
                job.tilt, job.pan, job.centring_steps = None, 0.0, 0
                self.enter(job, "look", "repositioned")
                return
        if now - job.phase_started > self.cfg.move_timeout:
            self.robot.stop_base()
            self._fail_attempt(job, Cause.TIMEOUT, "the base did not finish its reposition move", retry=False)

    # -- the arm moves -------------------------------------------------------------------
    def _move_phase(self, job: ManipJob, now: float, next_phase: str, make_next) -> None:
        failed = self.advance(job, now, next_phase, make_next)
        if failed is not None:
            self._fail_attempt(job, *failed, retry=job.phase != "pre_grasp")

    def _phase_pre_grasp(self, job, frame, detections, now) -> None:
        self._move_phase(job, now, "descend",
                         lambda: ArmMove("descend", tuple(s.targets for s in job.line[1:]), aperture=job.opened_to))

    def _phase_descend(self, job, frame, detections, now) -> None:
        self._move_phase(job, now, "close", lambda: ArmMove("close", (), aperture=job.close_target,
                                                             settle_gripper=True))

    def _phase_close(self, job, frame, detections, now) -> None:
        def lift():
            cand = job.line[-1]
            x, y, z = cand.point
            last = None
            for rise in (self.cfg.lift_height, *PRE_GRASP_FALLBACKS):   # a high table: lift less
                if rise > self.cfg.lift_height:
                    continue
                try:
                    up = self.ik.straight_line((x, y, z), (x, y, z + rise), cand.yaw, self.cfg.descent_steps)
                except Unreachable as exc:
                    last = exc
                    continue
                return ArmMove("lift", tuple(s.targets for s in up[1:]), aperture=job.close_target,
                               settle_gripper=True)
            raise last
        try:
            self._move_phase(job, now, "lift", lift)
        except Unreachable as exc:
            self._fail_attempt(job, cause_of(exc.cause.value), f"no straight lift from the grasp: {exc.reason}",
                               retry=True)

    def _carry_pose(self, job: ManipJob) -> dict:
        """The carry pose, raised for an object taken from a table so it ends above where it was."""
        height = max(self.cfg.carry_height, job.plan.z + self.cfg.lift_height)
        try:
            return named_pose(self.description, "carry", height)
        except PoseError:
            return named_pose(self.description, "carry", self.cfg.carry_height)

    def _phase_lift(self, job, frame, detections, now) -> None:
        self._move_phase(job, now, "carry", lambda: ArmMove(
            "carry", (self._carry_pose(job),), aperture=job.close_target, settle_gripper=True))

    def _phase_carry(self, job, frame, detections, now) -> None:
        self._move_phase(job, now, "verify_place", lambda: None)

    # -- verify --------------------------------------------------------------------------
    def _keep_grip(self, job: ManipJob) -> None:
        self.robot.set_gripper(job.close_target, self.cfg.command_duration, source="manipulation")

    def _phase_verify_place(self, job, frame, detections, now) -> None:
        self._keep_grip(job)
        if frame.stamp < job.phase_started:
            return
        job.signals = [moved_signal(job.plan_frame.depth, frame.depth, job.plan_box)]
        joints, _ = self.readings()
        carry_point = pose_height(self.description, joints.as_dict())
        # pan to the hand: the carry pose is beside the body, out of a straight-ahead view
        pan = head_pan_towards(self.description, carry_point)
        self._aim(job, look_tilt(self.description, (carry_point[0], carry_point[1], carry_point[2] - 0.04), pan), pan)
        job.finger_looks = 0
        self.enter(job, "verify_fingers", job.signals[0].detail)

    def _phase_verify_fingers(self, job, frame, detections, now) -> None:
        self._keep_grip(job)
        if not self._settled(job, frame) or detections is None:
            if now - job.phase_started > self.cfg.move_timeout:
                self._verdict(job, None)
            return
        joints, _ = self.readings()
        box = gripper_box(self.description, joints.as_dict(), frame.camera_pose, frame.intrinsics, job.opened_to)
        signal = None if box is None else between_fingers_signal(detections, str(job.target), box)
        job.finger_looks += 1
        if signal is not None and (signal.vote is Vote.HELD or job.finger_looks >= self.cfg.verify_frames):
            self._verdict(job, signal)
        elif job.finger_looks >= self.cfg.verify_frames:
            self._verdict(job, None)

    def _verdict(self, job: ManipJob, fingers) -> None:
        _, gripper = self.readings()
        lo, hi = self.robot.drivers["arm"].gripper_range
        signals = [aperture_signal(gripper.aperture, (lo, hi), job.plan.width, open_width=job.opened_to,
                                   close_target=job.close_target), *job.signals]
        if fingers is not None:
            signals.append(fingers)
        job.verdict = verdict = decide(signals)
        if verdict.result is Verdict.HELD:
            self.record_attempt(job, "held", verdict.reason)
            self.holding = {"target": str(job.target), "plan": job.plan.to_dict(),
                            "support_z": job.plan.support.height_at(job.plan.x, job.plan.y),
                            "grasp_z": job.plan.z, "aperture": gripper.aperture,
                            "close_target": job.close_target}
            tuck = self._tuck_pose(job)
            if tuck is None:
                self._held(job)
                return
            self.enter(job, "tuck", "lowering the held object to the carry pose inside the footprint")
            job.move = ArmMove("tuck", (tuck,), aperture=job.close_target, settle_gripper=True)
            return
        cause = Cause.NOT_HELD if verdict.result is Verdict.NOT_HELD else Cause.UNCERTAIN
        self._fail_attempt(job, cause, verdict.reason, retry=True)

    def _held(self, job: ManipJob) -> None:
        job.phase = "done"
        self._finish(Result.HELD, None, job.verdict.reason, verdict=job.verdict.to_dict())

    def _tuck_pose(self, job: ManipJob) -> dict | None:
        """The standard carry pose, when the job carried the object higher (taken from a table),
        else None.

        Why: the raised carry holds the hand 0.22 m out to the side at half a metre up — past
        the 0.175 m body and the planner's 0.2 m radius, at the height of table tops and chair
        backs. Driving like that, the hand caught a table edge and a door frame and turned the
        base 60° and 110° against its wheels in the simulator (pybullet contact points of the
        gripper link), which broke the map on every trip to a bin or a person. The raised pose
        is needed only to lift the object clear of its table; beside the body it is lowered."""
        standard = named_pose(self.description, "carry", self.cfg.carry_height)
        raised = self._carry_pose(job)
        if all(abs(raised[k] - standard[k]) < 1e-6 for k in standard):
            return None
        return standard

    def _phase_tuck(self, job, frame, detections, now) -> None:
        self._keep_grip(job)
        progress = self.run_move(job, now)
        if progress is Progress.DONE:
            self._held(job)
        elif progress is not Progress.MOVING:
            # the object is verified in the hand: a tuck that stopped short leaves it held higher
            log.warning("manipulation: the tuck to the carry pose stopped (%s); carrying it where it is",
                        progress.value)
            self._held(job)

    # -- failing one attempt -------------------------------------------------------------
    def _fail_attempt(self, job: ManipJob, cause: Cause, reason: str, *, retry: bool) -> None:
        """Record the attempt; re-grasp if allowed and attempts remain, else end the job.

        A re-grasp never drops what may be in the hand where the arm happens to be: unless the
        aperture says the fingers met nothing, the object goes back down to where it was taken
        from (the descent's line) before the gripper opens, so the next look finds it there."""
        self.record_attempt(job, cause.value, reason)
        if retry and len(job.attempts) < self.cfg.max_attempts:
            note = f"attempt {len(job.attempts)} {cause.value}: {reason}"
            if job.line and job.close_target is not None and self._maybe_in_hand(job):
                self.enter(job, "put_back", note)
                job.move = ArmMove("put_back", tuple(s.targets for s in job.line), aperture=job.close_target,
                                   settle_gripper=True)
            else:
                self.enter(job, "reopen", note)
                job.move = self._open_move()
            return
        result = Result.NOT_HELD if cause in (Cause.NOT_HELD, Cause.UNCERTAIN) else Result.FAILED
        summary = "; ".join(f"attempt {a.number}: {a.result} ({a.reason})" for a in job.attempts)
        text = summary if len(job.attempts) > 1 else reason
        if (job.unfold or job.line) and job.ending is None:
            # the arm is out: stow it (back the way it came) before the job ends, or the mission
            # searches again with the arm hanging in front of the camera (and the base)
            job.ending = (result, cause, text)
            if job.phase == "pre_grasp" and job.move is not None:
                # stopped on the way out: back from the last waypoint it reached, not via the pre-grasp
                job.unfold, job.line = job.unfold[:job.move.index], ()
            if job.line and job.close_target is not None and self._maybe_in_hand(job):
                # what may be in the hand goes back where it came from first (then reopen, retreat)
                self.enter(job, "put_back", f"{cause.value}: putting it back before giving up")
                job.move = ArmMove("put_back", tuple(s.targets for s in job.line), aperture=job.close_target,
                                   settle_gripper=True)
                return
            self.enter(job, "retreat", f"{cause.value}: stowing the arm before giving up")
            job.move = self._retreat_move(job)
            return
        if job.ending is not None:
            result, cause, text = job.ending      # the stow itself failed: end with the first cause
        self._finish(result, cause, text)

    def _maybe_in_hand(self, job: ManipJob) -> bool:
        verdict = job.verdict
        if verdict is None:
            return job.phase in ("lift", "carry", "verify_place", "verify_fingers", "tuck")
        aperture = next((sig for sig in verdict.signals if sig.kind == "aperture"), None)
        return aperture is None or aperture.vote is not Vote.NOT_HELD

    def _open_move(self) -> ArmMove:
        return ArmMove("reopen", (), aperture=self.robot.drivers["arm"].gripper_range[1])

    def _phase_put_back(self, job, frame, detections, now) -> None:
        self._move_phase(job, now, "reopen", self._open_move)

    def _phase_reopen(self, job, frame, detections, now) -> None:
        self._move_phase(job, now, "retreat", lambda: self._retreat_move(job))

    def _retreat_move(self, job) -> ArmMove:
        """Up the descent's line first (never sweep to stow from down by the object), back along
        the way out (:mod:`.unfold`: in over a table's edge before down), then stow."""
        if job.line:      # it got out to the pre-grasp: up to it, then back along the way out
            path = (job.line[0].targets, *reversed(job.unfold[:-1]))
        else:             # it stopped on the way out: back from the last waypoint it reached
            path = tuple(reversed(job.unfold))
        return ArmMove("retreat", (*path, named_pose(self.description, "stow")))

    def _phase_retreat(self, job, frame, detections, now) -> None:
        progress = self.run_move(job, now)
        if progress is Progress.MOVING:
            return
        job.unfold = ()
        if job.ending is not None:
            self._finish(*job.ending)
            return
        job.plan = job.verdict = job.chosen = None
        job.line, job.close_target = (), None
        job.signals = []
        job.tilt, job.pan, job.centring_steps, job.repositions = None, 0.0, 0, 0
        self.enter(job, "look", f"attempt {job.attempt}")


def _cut_off(det, intr) -> tuple[int, int]:
    """Which way the object goes on past the image edge: (+1 up / -1 down, +1 left / -1 right),
    0 where the box is inside the image, or cut on both sides (bigger than the view)."""
    top, bottom = det.y1 <= EDGE_PX, det.y2 >= intr.height - 1 - EDGE_PX
    left, right = det.x1 <= EDGE_PX, det.x2 >= intr.width - 1 - EDGE_PX
    return int(top) - int(bottom), int(left) - int(right)


def _yaw_gap(a: float, b: float) -> float:
    """Angle between two closing directions (a half turn apart is the same grasp)."""
    d = (a - b) % math.pi
    return min(d, math.pi - d)
