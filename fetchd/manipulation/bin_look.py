"""Seeing a bin's tag again before a drop, when the robot stands at the bin and the carry pose hides it.

A mixin of :class:`~.manipulator.Manipulator`, beside :mod:`.placing`, whose
:meth:`~.placing.PlacePhases.stale_bin` starts it: a drop goes where the tag is
now, so a sighting too old to trust is renewed first (``place_look``).

Why more than turning the head: the carry pose runs the forearm level across
the robot 0.13 m ahead of the camera and 0.1 m below it, from the elbow 0.11 m
right of the centre line to the wrist 0.14 m left of it, so from the camera it
covers everything within some 40° either side of straight ahead and steeper
than about 30° down. A bin's tag at the drop distance lies there: the robot at
the bin cannot see it (random world 5: "not in view after looking 4 s").
It is seen beside the forearm instead:

1. ``still``: the head on the old sighting for :data:`BIN_LOOK_TIME`;
2. ``turn``: the base turns in place (never leaving its footprint) until the
   head, panned to the old sighting, looks :data:`SIDE_BEARING` right of the
   base's heading, past the elbow's end, and looks there for
   :data:`SIDE_LOOK_TIME`.

Once the tag is seen, ``place_face_bin`` turns back to the heading the look
began at, and the drop goes from the fresh sighting. Measured in home-1 with
the drop forced to look (three drops each way): turned 73-75°, the tag was in
view every time; backing up instead, over the 0.22-0.24 m of floor the robot
had swept coming in, it never was (the tag clears the forearm's shadow only
from about 0.7 m).
"""

from __future__ import annotations

import math

from ..drivers.types import wrap_angle
from .grasping import TURN_DONE, TURN_RATE
from .job import ManipJob
from .looking import head_pan_towards, look_tilt, world_to_base
from .outcome import Cause, Result

#: a drop whose tag was seen longer ago first looks where it was, for this long (s), to see it again
BIN_LOOK_TIME = 4.0
#: ... then turns in place (at the grasp's reposition rate, done within its tolerance) until the
#: head, panned to the sighting, looks this far (rad) right of the base's heading: past the
#: elbow's end, 0.11 m right of the centre line 0.13 m ahead of the camera (40°)
SIDE_BEARING = math.radians(58.0)
#: ... and looks there for this long (s) once turned
SIDE_LOOK_TIME = 3.0
#: the turn for the look, and the turn back before the drop, each give up after this long (s)
TURN_TIME = math.pi / TURN_RATE + 3.0


class BinLookPhases:
    """Phase handlers ``place_look`` and ``place_face_bin`` (see the module docstring)."""

    def _phase_place_look(self, job: ManipJob, frame, detections, now: float) -> None:
        """``still``, then ``turn`` (see the module docstring), until the tag is seen again."""
        best = self.perception.best(job.place_target)
        if best is not None and float(best.last_stamp) >= job.phase_started:
            self.robot.stop_base()
            if job.look_origin is not None:
                self.enter(job, "place_face_bin", f"{job.place_target} in view again {self._look_moved(job)}; "
                                                 "turning back to the bin")
                return
            self._plan_drop(job, f"{job.place_target} in view again")
            return
        waited = now - job.phase_started
        if waited <= BIN_LOOK_TIME:
            return
        if job.look_origin is None:
            job.look_origin, job.look_since = self.robot.pose, now
            at = world_to_base(job.look_origin, best.position) if best is not None else (1.0, 0.0, 0.0)
            job.look_heading = wrap_angle(job.look_origin.theta + self._side_turn(at))
        self._look_beside(job, best, now)

    def _look_beside(self, job: ManipJob, best, now: float) -> None:
        turn = wrap_angle(job.look_heading - self.robot.pose.theta)
        if abs(turn) > TURN_DONE and job.look_turned is None:
            self._turn_base(turn)
            if now - job.look_since > TURN_TIME:
                self.robot.stop_base()
                self._finish(Result.FAILED, Cause.TIMEOUT, "place: the base did not turn to look beside the "
                                                           "arm for the bin's tag")
            return
        self.robot.stop_base()
        if job.look_turned is None:
            job.look_turned = now
        self._keep_looking_at(best)
        if now - job.look_turned > SIDE_LOOK_TIME:
            self._finish(Result.FAILED, Cause.NOT_FOUND,
                         f"place: {job.place_target} is not in view after looking {BIN_LOOK_TIME:g} s where it "
                         f"was last seen, nor with the base turned to see it beside the arm; approach it again")

    def _phase_place_face_bin(self, job: ManipJob, frame, detections, now: float) -> None:
        """Back to the heading the look began at, then the drop from the fresh sighting."""
        if now - job.phase_started > TURN_TIME:
            self.robot.stop_base()
            self._finish(Result.FAILED, Cause.TIMEOUT, "place: the base did not turn back to the bin after "
                                                       "looking for its tag")
            return
        turn = wrap_angle(job.look_origin.theta - self.robot.pose.theta)
        if abs(turn) > TURN_DONE:
            self._turn_base(turn)
            return
        self.robot.stop_base()
        self._plan_drop(job, f"{job.place_target} seen again; facing the bin again")

    def _side_turn(self, at) -> float:
        """The left turn (rad) after which the head, panned to ``at`` (base frame now), looks
        SIDE_BEARING right: the forearm's shadow is measured from the camera, not the base's centre."""
        x, y = float(at[0]), float(at[1])
        for deg in range(0, 181):
            d = math.radians(deg)
            turned = (x * math.cos(d) + y * math.sin(d), -x * math.sin(d) + y * math.cos(d), float(at[2]))
            if head_pan_towards(self.description, turned) <= -SIDE_BEARING:
                return d
        return math.atan2(y, x) + SIDE_BEARING

    def _look_moved(self, job: ManipJob) -> str:
        return f"turned {math.degrees(wrap_angle(self.robot.pose.theta - job.look_origin.theta)):+.0f}°"

    def _keep_looking_at(self, best) -> None:
        """The head on ``best``'s position from where the base stands now."""
        if best is not None:
            self.look_at(world_to_base(self.robot.pose, best.position))

    def look_at(self, at) -> None:
        """The head on ``at`` (x, y, z in the base frame)."""
        pan = head_pan_towards(self.description, at)
        self.robot.move_head(pan, look_tilt(self.description, at, pan), None, source="manipulation")
