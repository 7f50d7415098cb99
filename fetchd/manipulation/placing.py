"""Place, release and named arm poses: the phases after a held grasp.

A mixin of :class:`~.manipulator.Manipulator`, like :mod:`.grasping`.

* ``place`` lowers the held object onto a surface (``x, y, z`` in the base
  frame, ``z`` the surface's height) or drops it into a tag-marked bin: above
  the point → a straight descent → open → a straight retreat up. The grasp
  point goes to the surface height plus how far the pads held the object above
  its own support when it was grasped (so the object's bottom, not the
  fingers, meets the surface) plus ``place_clearance``.
* A drop into a bin aims at the bin's middle (:data:`BIN_MIDDLE_BEHIND` behind
  its tag, nearer where the arm cannot reach that far) and never opens lower than
  ``drop_height`` for the object's bottom and the finger tips: the bin's rim
  is below that, so neither the fingers nor the object can catch on it. The
  fingers' closing line points at the bin, so a long object held across it
  lies along the rim rather than across the front wall. (Dropping lower where
  the arm could not reach so far out put the fingers and the object against
  the wall and wedged it between the opening fingers: ``still_held``.)
* ``release`` opens the gripper where the arm is.
* Both verify the release: the fingers must reach the open width. Fingers that
  stop short are not judged at once: a place retreats straight up with the
  gripper held open and judges after (a finger stopped by the rim, or an
  object caught on it, is then clear); a release opens once more. Fingers
  still short of the open width then have something between them
  (``still_held``) and the object still counts as held.
* ``arm_pose`` moves to ``stow``, ``carry`` or ``handover`` (:mod:`.poses`).
"""

from __future__ import annotations

import math

from ..errors import FetchdError
from ..localisation.se2 import between
from ..targets import Target, TargetError
from .ik import Unreachable
from .job import ManipJob
from .looking import world_to_base
from .motion import ArmMove, Progress
from .outcome import Cause, ObjectLost, Result
from .verify import Vote, aperture_signal

#: yaws tried for a place when the preferred yaw has no descent, radians
PLACE_YAWS = (0.0, math.pi / 4, -math.pi / 4, math.pi / 2 - 1e-6, -math.pi / 2)
#: the shortest descent a place arrives by (m), when the arm cannot start higher above the point
PLACE_MIN_RISE = 0.02
#: a tag bin's middle lies this far behind its tag (m): half the depth of the bins fetchd is
#: given (0.30 m from the tagged face to the back wall)
BIN_MIDDLE_BEHIND = 0.15
#: a drop point comes no nearer than this behind the bin's tag (m): the front wall and the
#: held object's girth
BIN_MIN_BEHIND = 0.06
#: step (m) from the bin's middle towards its front in the search for a reachable drop point
BIN_STEP = 0.01
#: the shortest retreat up (m) after a place
RETREAT_MIN_RISE = 0.03
#: times the gripper opens on a release before fingers short of the open width mean still held
RELEASE_OPENS = 2

#: a drop into a bin needs its tag seen within this long (s, daemon clock) ...
BIN_SIGHTING_MAX_AGE = 5.0
#: ... or seen longer ago with the robot moved at most this far (m) and turned at most this much
#: (rad) since: the last stretch of an approach to a bin. The carry pose's forearm runs across the
#: camera's downward view 0.1 m below it, and hides a bin's tag from about 0.7 m in (simulator,
#: random world 2: last seen 0.72 m and 51° before the robot stopped at the bin, the look there
#: blind, then three refused drops); the localiser holds the map over a metre of travel
BIN_SIGHTING_MAX_TRAVEL, BIN_SIGHTING_MAX_TURN = 1.0, math.radians(60)


class PlaceError(FetchdError):
    """A place request with a point the arm cannot use."""


class PlacePhases:
    """Phase handlers for ``place``, ``release`` and ``arm_pose`` (see :mod:`.job`)."""

    def pose_move(self, name: str, targets) -> ArmMove:
        return ArmMove(f"pose {name}", (dict(targets),))

    def ensure_still_held(self, what: str) -> None:
        """Raise :class:`ObjectLost` (and forget the object) if the fingers' gap now says nothing is
        between them, by the same test that verified the grasp (:func:`~.verify.aperture_signal`
        against the planned width and the commanded close): it fell out on the way. A delivery of
        an empty hand must not report the object delivered (seen in the sim: a 10-minute search for
        the bin, then "delivered", the banana 10 m from the bin by truth)."""
        held = self.holding or {}
        width, target = (held.get("plan") or {}).get("width"), held.get("close_target")
        if width is None or target is None:
            return                      # held without a planned grasp on record: nothing to compare
        span = self.robot.drivers["arm"].gripper_range
        at_hold = held.get("aperture")
        if at_hold is not None and aperture_signal(float(at_hold), span, float(width),
                                                   close_target=float(target)).vote is Vote.NOT_HELD:
            # the gap read "nothing" already when the grasp was verified (the camera saw the object
            # between the fingers: a thin part, at the closed stop), so it cannot tell a drop now;
            # read as one, it sent two missions in the simulator (random worlds 3 and 6) back to
            # search for the banana still in the hand
            return
        _, gripper = self.readings()
        signal = aperture_signal(gripper.aperture, span, float(width), close_target=float(target))
        if signal.vote is Vote.NOT_HELD:
            self.holding = None
            raise ObjectLost(f"{what}: {signal.detail}; the {held.get('target', 'object')} fell out on the way, "
                             "nothing is in the hand")

    def _held_offset(self) -> float:
        """How far the pads held the object above its own support when it was grasped, m."""
        held = self.holding or {}
        return max(0.0, float(held.get("grasp_z", 0.0)) - float(held.get("support_z") or 0.0))

    def _held_yaw(self) -> tuple[float, ...]:
        yaw = ((self.holding or {}).get("plan") or {}).get("yaw")
        return () if yaw is None else (float(yaw),)

    def _place_plan(self, point, target) -> tuple[tuple[float, float, float], tuple]:
        """The grasp point's destination in the base frame and, for a bin (whose search needs
        them), the descent's IK waypoints onto it (else ``()``: made when the place starts,
        so a point with no descent fails the job ``out_of_reach``); raises :class:`PlaceError`."""
        if target is not None:
            return self._bin_plan(target)
        x, y, z = (float(v) for v in point)
        if not all(math.isfinite(v) for v in (x, y, z)):
            raise PlaceError(f"place ({x}, {y}, {z}): coordinates must be finite metres")
        desired = z + self._held_offset() + self.cfg.place_clearance
        # the highest reachable grasp point at or below the desired one
        for k in range(30):
            zz = desired - 0.01 * k
            if self.ik.reachable((x, y, zz)):
                return (x, y, zz), ()
        raise PlaceError(f"place: ({x:.3f}, {y:.3f}) is out of the arm's top-down reach at a height of "
                         f"{desired:.3f} m or up to 0.3 m below it; move the base nearer first")

    def stale_bin(self, target) -> tuple[float, float, float] | None:
        """Where (base frame) a bin's tag was last seen, when that was too long ago for a drop
        (else None: seen lately, never seen, or no bin).

        Why look again rather than refuse: an approach ends with the last centimetres crept on
        the estimate, the head down at the bin's front, and the tag may have left the view a few
        seconds before (in the simulator: reached, then refused "last seen 5.6 s ago", and a
        whole second approach to a bin the robot stood at). Turning the head to the old sighting
        shows the tag again from where the robot now stands; the drop then goes where it is now."""
        if target is None:
            return None
        try:
            _, best = self._bin_sighting(target)
        except PlaceError:                   # no such target, or never seen: the plan says which
            return None
        if self._sighting_usable(best):
            return None
        return world_to_base(self.robot.pose, best.position)

    def _bin_sighting(self, target):
        """``target`` parsed, and perception's confirmed sighting of it; raises :class:`PlaceError`."""
        try:
            tgt = Target.parse(target)
        except TargetError as exc:
            raise PlaceError(str(exc)) from None
        best = self.perception.best(str(tgt))
        if best is None:
            raise PlaceError(f"place: {tgt} has not been seen (approach it first)")
        return tgt, best

    def _sighting_usable(self, best) -> bool:
        """Whether a drop may go where ``best`` (a tag's confirmed sighting) puts the bin.

        Why not age alone: the camera, 0.55 m up, loses a bin's tag in the last centimetres of
        the approach (the tag ends up below the view), so a robot standing at the bin had seen
        it 5-6 s before (simulator). What an old sighting risks is a map that moved since,
        which takes travel; a robot that has stood at the bin since is not such a case. The
        sighting's own record of where the robot stood (``seen_from``) answers that however
        long ago it was: in random world 2 the carry pose's forearm hid the top of the tag from
        the robot at the bin, the last sighting was older than the pose buffer's 10 s, and
        three approaches that did not move the robot ended in three refused drops."""
        if self.clock.now() - float(best.last_stamp) <= BIN_SIGHTING_MAX_AGE:
            return True
        then = getattr(best, "seen_from", None)     # the robot's map pose when the tag was last seen
        if then is None:                            # a sighting that does not say cannot be judged
            return False
        moved = between(then, self.robot.pose)
        return math.hypot(moved.x, moved.y) <= BIN_SIGHTING_MAX_TRAVEL and abs(moved.theta) <= BIN_SIGHTING_MAX_TURN

    def _plan_drop(self, job: ManipJob, note: str) -> None:
        """The drop from the bin's latest sighting, then ``place_above`` (see :mod:`.bin_look`)."""
        try:
            job.place_point, job.line = self._place_plan(None, job.place_target)
        except PlaceError as exc:
            self._finish(Result.FAILED, Cause.OUT_OF_REACH, str(exc))
            return
        self.enter(job, "place_above", note)

    def _bin_plan(self, target) -> tuple[tuple[float, float, float], tuple]:
        """A drop into the bin behind tag ``target``: its middle if the arm reaches it at the drop
        height, else the deepest point nearer the tag that it reaches (see the module doc)."""
        tgt, best = self._bin_sighting(target)
        if not self._sighting_usable(best):
            age = self.clock.now() - float(best.last_stamp)
            # a drop goes where the tag is now, not where an old sighting and a pose that may have
            # drifted since put it (a warped map once "delivered" a banana 2.6 m from the bin)
            raise PlaceError(f"place: {tgt} was last seen {age:.1f} s ago; a drop needs it in view "
                             f"(within {BIN_SIGHTING_MAX_AGE:g} s, or longer ago with the robot moved under "
                             f"{BIN_SIGHTING_MAX_TRAVEL:g} m since): approach it again")
        x, y, _ = world_to_base(self.robot.pose, best.position)
        r = math.hypot(x, y)
        if r < 1e-6:
            raise PlaceError(f"place: {tgt} is at the base's centre; it cannot be dropped into")
        ux, uy = x / r, y / r
        tips = self.description.arm.gripper.finger_length / 2      # the finger tips below the grasp point
        z = self.cfg.drop_height + max(self._held_offset(), tips)
        behind, last = BIN_MIDDLE_BEHIND, None
        while behind >= BIN_MIN_BEHIND - 1e-9:
            px, py = x + behind * ux, y + behind * uy
            try:
                return (px, py, z), self._line_from_body((px, py, z))   # the closing line points at the bin
            except PlaceError as exc:
                last = exc
            behind -= BIN_STEP
        raise PlaceError(f"place: the bin behind {tgt} ({r:.2f} m away) is out of the arm's top-down reach "
                         f"with the grasp point {z:.3f} m up (the object's bottom and the finger tips at "
                         f"manipulation.drop_height = {self.cfg.drop_height:g} m, above its rim) from "
                         f"{BIN_MIDDLE_BEHIND:.2f} to {BIN_MIN_BEHIND:.2f} m behind the tag ({last}); "
                         "move the base nearer")

    def _line_from_body(self, point):
        """The place line to ``point`` (base frame) with the fingers closing along the line from the
        body's centre first, then the held grasp's yaw and the fallbacks (:meth:`_place_line`)."""
        bearing = math.atan2(point[1], point[0])
        return self._place_line(point, (bearing,) + self._held_yaw() + PLACE_YAWS)

    def _place_line(self, point, yaws):
        """The descent onto ``point``: from ``pregrasp_height`` above it, or — where the arm
        cannot reach that high so far out (a drop into a bin at the edge of the workspace) — from
        a shorter height; a drop needs no long descent, only to arrive from above. The first of
        ``yaws`` that has one is used."""
        x, y, z = point
        last = None
        for rise in (self.cfg.pregrasp_height, self.cfg.pregrasp_height / 2, PLACE_MIN_RISE):
            for yaw in yaws:
                try:
                    return self.ik.straight_line((x, y, z + rise), (x, y, z), yaw, self.cfg.descent_steps)
                except Unreachable as exc:
                    last = exc
        raise PlaceError(f"place: no top-down descent to ({x:.3f}, {y:.3f}, {z:.3f}): {last}")

    def _grip(self) -> float | None:
        held = self.holding
        return None if not held else held.get("close_target")

    def _phase_place_above(self, job: ManipJob, frame, detections, now: float) -> None:
        if job.move is None:
            try:
                if not job.line:
                    # the closing line along the line from the body's centre, as a bin drop's points
                    # at the bin (_bin_plan): a long object then lies across the robot's front rather
                    # than pointing back at the body, its near end 0.21 m from the centre at the 0.30 m
                    # place point (a banana placed "on the floor" in random world 10 was judged
                    # resting 0.11 m up, the height of the base's top: the likeliest support)
                    job.line = self._line_from_body(job.place_point)
            except PlaceError as exc:
                self._finish(Result.FAILED, Cause.OUT_OF_REACH, str(exc))
                return
            job.move = ArmMove("place_above", (job.line[0].targets,))
        self._place_step(job, now, "place_lower",
                         lambda: ArmMove("place_lower", tuple(s.targets for s in job.line[1:])))

    def _phase_place_lower(self, job: ManipJob, frame, detections, now: float) -> None:
        self._place_step(job, now, "place_open", lambda: None)

    def _opened(self, gripper, hi: float) -> bool:
        """The fingers at the open width: nothing is between them."""
        return math.isfinite(gripper.aperture) and gripper.aperture >= hi - 2 * self.cfg.aperture_tolerance

    def _retreat_moves(self, job: ManipJob):
        """Joint waypoints straight up from the place point (the highest rise the arm reaches
        there of ``pregrasp_height``, half of it, ``RETREAT_MIN_RISE``, ``PLACE_MIN_RISE``: at
        the edge of the workspace, the height the drop came down from), or None."""
        x, y, z = job.place_point
        for rise in (self.cfg.pregrasp_height, self.cfg.pregrasp_height / 2, RETREAT_MIN_RISE, PLACE_MIN_RISE):
            try:
                up = self.ik.straight_line((x, y, z), (x, y, z + rise), job.line[-1].yaw, self.cfg.descent_steps)
            except Unreachable:
                continue
            return rise, tuple(s.targets for s in up[1:])
        return None

    def _phase_place_open(self, job: ManipJob, frame, detections, now: float) -> None:
        lo, hi = self.robot.drivers["arm"].gripper_range
        if job.move is None:
            job.move = ArmMove("open", (), aperture=hi)
            job.opens += 1
        progress = self.run_move(job, now)
        if progress is Progress.MOVING:
            return
        _, gripper = self.readings()
        opened = progress is Progress.DONE and self._opened(gripper, hi)
        short = f"the fingers stopped at {gripper.aperture * 1000:.1f} mm of the open {hi * 1000:.1f} mm"
        if job.kind == "release":
            if opened:
                released, self.holding = self.holding, None
                self._finish(Result.PLACED, None, "released where the arm is"
                             + (f" (open {job.opens} times)" if job.opens > 1 else ""), released=released)
            elif job.opens < RELEASE_OPENS:
                job.history.append(f"open again: {short}")
                job.move = None                       # the next cycle opens once more
            else:
                self._finish(Result.FAILED, Cause.STILL_HELD, f"{short} after {job.opens} opens: something "
                             "is still between them")
            return
        retreat = self._retreat_moves(job)
        if retreat is None:
            if opened:
                released, self.holding = self.holding, None
                self._finish(Result.PLACED, None, "placed (no straight retreat up from there; the arm stays)",
                             released=released)
            else:
                self._finish(Result.FAILED, Cause.STILL_HELD, f"{short}, and no straight retreat up from "
                             "there could free them: something is still between them")
            return
        rise, up = retreat
        job.released = opened
        if opened:
            self.holding = None
            note = "released"
        else:
            job.open_short = gripper.aperture
            note = f"{short}: retreating {rise:.2f} m up with the gripper open, then judging the release"
        job.history.append(note)
        self.enter(job, "place_retreat", "" if opened else note)
        # the gripper stays commanded open on the way up (settle: fingers that stop short of it
        # are judged at the top, not here)
        job.move = ArmMove("place_retreat", up, aperture=hi, settle_gripper=True)

    def _phase_place_retreat(self, job: ManipJob, frame, detections, now: float) -> None:
        progress = self.run_move(job, now)
        if progress is Progress.MOVING:
            return
        x, y, z = job.place_point
        how = "and retreated" if progress is Progress.DONE else f"(the retreat {progress.value})"
        if job.released:
            self._finish(Result.PLACED, None, f"placed at ({x:.3f}, {y:.3f}, {z:.3f}) {how}")
            return
        _, hi = self.robot.drivers["arm"].gripper_range
        _, gripper = self.readings()
        was = f"{job.open_short * 1000:.1f} mm" if job.open_short is not None else "short"
        if self._opened(gripper, hi):
            released, self.holding = self.holding, None
            self._finish(Result.PLACED, None, f"placed at ({x:.3f}, {y:.3f}, {z:.3f}) {how}: the fingers "
                         f"stopped at {was} when they opened and reached the open width once lifted clear",
                         released=released)
            return
        self._finish(Result.FAILED, Cause.STILL_HELD, f"the fingers stopped at {was} of the open "
                     f"{hi * 1000:.1f} mm when they opened and are at {gripper.aperture * 1000:.1f} mm after "
                     f"the retreat {how}: something is still between them")

    def _place_step(self, job: ManipJob, now: float, next_phase: str, make_next) -> None:
        grip = self._grip()
        if grip is not None:
            job.move.aperture, job.move.settle_gripper = grip, True
        failed = self.advance(job, now, next_phase, make_next)
        if failed is not None:
            self._finish(Result.FAILED, *failed)

    def _phase_pose(self, job: ManipJob, frame, detections, now: float) -> None:
        progress = self.run_move(job, now)
        if progress is Progress.MOVING:
            return
        if progress is Progress.DONE:
            self._finish(Result.REACHED, None, f"arm at {job.pose_name}")
        else:
            cause = Cause.BLOCKED if progress is Progress.BLOCKED else Cause.TIMEOUT
            self._finish(Result.FAILED, cause, f"arm pose {job.pose_name}: the arm {progress.value}")
