"""Place, release and named arm poses: the phases after a held grasp.

A mixin of :class:`~.manipulator.Manipulator`, like :mod:`.grasping`.

* ``place`` lowers the held object onto a surface (``x, y, z`` in the base
  frame, ``z`` the surface's height) or drops it into a tag-marked bin: above
  the point → a straight descent → open → a straight retreat up. The grasp
  point goes to the surface height plus how far the pads held the object above
  its own support when it was grasped (so the object's bottom, not the
  fingers, meets the surface) plus ``place_clearance``.
* ``release`` opens the gripper where the arm is.
* Both verify the release: the fingers must reach the open width. Fingers
  that stop short still have something between them (``still_held``).
* ``arm_pose`` moves to ``stow``, ``carry`` or ``handover`` (:mod:`.poses`).
"""

from __future__ import annotations

import math

from ..errors import FetchdError
from ..targets import Target, TargetError
from .ik import Unreachable
from .job import ManipJob
from .looking import world_to_base
from .motion import ArmMove, Progress
from .outcome import Cause, Result

#: yaws tried for a place when the grasp's own yaw has no descent, radians
PLACE_YAWS = (0.0, math.pi / 4, -math.pi / 4, math.pi / 2 - 1e-6, -math.pi / 2)
#: the shortest descent a place arrives by (m), when the arm cannot start higher above the point
PLACE_MIN_RISE = 0.02
#: a bin's opening is this far behind its tag (the tag is on the face towards the robot), m
BIN_BEHIND_TAG = 0.08


class PlaceError(FetchdError):
    """A place request with a point the arm cannot use."""


class PlacePhases:
    """Phase handlers for ``place``, ``release`` and ``arm_pose`` (see :mod:`.job`)."""

    def pose_move(self, name: str, targets) -> ArmMove:
        return ArmMove(f"pose {name}", (dict(targets),))

    def _place_point(self, point, target) -> tuple[float, float, float]:
        """The grasp point's destination in the base frame; raises ManipulationError-like PlaceError."""
        held = self.holding or {}
        offset = max(0.0, float(held.get("grasp_z", 0.0)) - float(held.get("support_z") or 0.0))
        if target is not None:
            try:
                tgt = Target.parse(target)
            except TargetError as exc:
                raise PlaceError(str(exc)) from None
            best = self.perception.best(str(tgt))
            if best is None:
                raise PlaceError(f"place: {tgt} has not been seen (approach it first)")
            x, y, _ = world_to_base(self.robot.pose, best.position)
            r = math.hypot(x, y)
            if r > 1e-6:
                x, y = x + BIN_BEHIND_TAG * x / r, y + BIN_BEHIND_TAG * y / r
            desired = self.cfg.drop_height + offset
        else:
            x, y, z = (float(v) for v in point)
            if not all(math.isfinite(v) for v in (x, y, z)):
                raise PlaceError(f"place ({x}, {y}, {z}): coordinates must be finite metres")
            desired = z + offset + self.cfg.place_clearance
        # the highest reachable grasp point at or below the desired one (a drop from lower is still a drop)
        for k in range(30):
            zz = desired - 0.01 * k
            if self.ik.reachable((x, y, zz)):
                return (x, y, zz)
        raise PlaceError(f"place: ({x:.3f}, {y:.3f}) is out of the arm's top-down reach at a height of "
                         f"{desired:.3f} m or up to 0.3 m below it; move the base nearer first")

    def _place_line(self, job: ManipJob):
        """The descent onto the place point: from ``pregrasp_height`` above it, or — where the arm
        cannot reach that high so far out (a drop into a bin at the edge of the workspace) — from
        a shorter height; a drop needs no long descent, only to arrive from above."""
        x, y, z = job.place_point
        held_yaw = ((self.holding or {}).get("plan") or {}).get("yaw")
        yaws = ((held_yaw,) if held_yaw is not None else ()) + PLACE_YAWS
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
                job.line = self._place_line(job)
            except PlaceError as exc:
                self._finish(Result.FAILED, Cause.OUT_OF_REACH, str(exc))
                return
            job.move = ArmMove("place_above", (job.line[0].targets,))
        self._place_step(job, now, "place_lower",
                         lambda: ArmMove("place_lower", tuple(s.targets for s in job.line[1:])))

    def _phase_place_lower(self, job: ManipJob, frame, detections, now: float) -> None:
        self._place_step(job, now, "place_open", lambda: None)

    def _phase_place_open(self, job: ManipJob, frame, detections, now: float) -> None:
        lo, hi = self.robot.drivers["arm"].gripper_range
        if job.move is None:
            job.move = ArmMove("open", (), aperture=hi)
        progress = self.run_move(job, now)
        if progress is Progress.MOVING:
            return
        _, gripper = self.readings()
        if progress is not Progress.DONE or gripper.aperture < hi - 2 * self.cfg.aperture_tolerance:
            self._finish(Result.FAILED, Cause.STILL_HELD,
                         f"the fingers stopped at {gripper.aperture * 1000:.1f} mm of the open "
                         f"{hi * 1000:.1f} mm: something is still between them")
            return
        released = self.holding
        self.holding = None
        if job.kind == "release":
            self._finish(Result.PLACED, None, "released where the arm is", released=released)
            return
        x, y, z = job.place_point
        try:
            up = self.ik.straight_line((x, y, z), (x, y, z + self.cfg.pregrasp_height), job.line[-1].yaw,
                                       self.cfg.descent_steps)
        except Unreachable:
            self._finish(Result.PLACED, None, "placed (no straight retreat up from there; the arm stays)",
                         released=released)
            return
        job.history.append("released")
        self.enter(job, "place_retreat")
        job.move = ArmMove("place_retreat", tuple(s.targets for s in up[1:]))

    def _phase_place_retreat(self, job: ManipJob, frame, detections, now: float) -> None:
        progress = self.run_move(job, now)
        if progress is Progress.MOVING:
            return
        self._finish(Result.PLACED, None, f"placed at ({job.place_point[0]:.3f}, {job.place_point[1]:.3f}, "
                     f"{job.place_point[2]:.3f}) and retreated" if progress is Progress.DONE else
                     f"placed; the retreat {progress.value}")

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
