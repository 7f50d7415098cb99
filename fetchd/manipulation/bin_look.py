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
It can be seen past the forearm from further back, or beside it:

1. ``still``: the head on the old sighting for :data:`BIN_LOOK_TIME`;
2. ``back``: where the floor behind is floor the footprint swept
   (:meth:`~fetchd.navigation.navigator.Navigator.room_behind`), back up to
   :data:`BIN_BACK_MAX`, the head kept on the sighting: from about 0.7 m the
   tag is above the forearm's shadow;
3. ``turn``: with no such room (random world 2: 0.08 m, the robot had turned at
   the bin), turn in place until the sighting lies :data:`SIDE_BEARING` to the
   right, past the elbow's end, and look there with the head panned to it.

Once the tag is seen, ``place_forward`` turns back to the heading the look
began at and drives back to where it began, and the drop goes from the fresh
sighting. Turning in place never leaves the footprint; backing keeps to swept
floor; either way the base commands have deadlines like every other.
"""

from __future__ import annotations

import math

from ..drivers.types import wrap_angle
from .job import ManipJob
from .looking import head_pan_towards, look_tilt, world_to_base
from .outcome import Cause, Result

#: a drop whose tag was seen longer ago first looks where it was, for this long (s), to see it again
BIN_LOOK_TIME = 4.0
#: ... then backs the base up to this far (m) at this speed (m/s), where there is at least
#: BIN_BACK_MIN (m) of swept floor behind
BIN_BACK_MAX, BIN_BACK_SPEED, BIN_BACK_MIN = 0.35, 0.06, 0.15
#: ... and gives up this long (s) after the backing began
BIN_BACK_TIME = BIN_BACK_MAX / BIN_BACK_SPEED + 3.0
#: ... or turns in place (rad/s) until the sighting lies this far right of the heading (rad):
#: past the elbow's end, 0.11 m right of the centre line 0.13 m ahead of the camera (40°)
SIDE_TURN_RATE, SIDE_BEARING = 0.4, math.radians(58.0)
#: ... and looks there for this long (s) once turned
SIDE_LOOK_TIME = 3.0
#: a base move of the look is done within this (m, rad)
BIN_BACK_DONE, TURN_DONE = 0.01, math.radians(2.0)


class BinLookPhases:
    """Phase handlers ``place_look`` and ``place_forward`` (see the module docstring)."""

    def _phase_place_look(self, job: ManipJob, frame, detections, now: float) -> None:
        best = self.perception.best(job.place_target)
        if best is not None and float(best.last_stamp) >= job.phase_started:
            self.robot.stop_base()
            if job.look_origin is not None:
                self.enter(job, "place_forward", f"{job.place_target} in view again {self._look_moved(job)}; "
                                                 "back to the bin")
                return
            self._plan_drop(job, f"{job.place_target} in view again")
            return
        waited = now - job.phase_started
        if waited <= BIN_LOOK_TIME:
            return
        if job.look_origin is None:
            job.look_origin, job.look_since = self.robot.pose, now
            room = self._room_behind()
            if room >= BIN_BACK_MIN:
                job.look_stage, job.look_back = "back", min(BIN_BACK_MAX, room)
            else:
                job.look_stage = "turn"
                at = world_to_base(job.look_origin, best.position) if best is not None else (1.0, 0.0, 0.0)
                job.look_heading = wrap_angle(job.look_origin.theta + self._side_turn(at))
        if job.look_stage == "back":
            self._look_back(job, best, now)
        else:
            self._look_beside(job, best, now)

    def _look_back(self, job: ManipJob, best, now: float) -> None:
        if now - job.look_since > BIN_BACK_TIME:
            self.robot.stop_base()
            self._finish(Result.FAILED, Cause.NOT_FOUND,
                         f"place: {job.place_target} is not in view after looking {BIN_LOOK_TIME:g} s where "
                         f"it was last seen and from {self._backed(job):.2f} m further back; approach it again")
            return
        if self._backed(job) < job.look_back - BIN_BACK_DONE:
            self.robot.drive(-BIN_BACK_SPEED, 0.0, self.cfg.command_duration, source="manipulation")
        else:
            self.robot.stop_base()
        self._keep_looking_at(best)

    def _look_beside(self, job: ManipJob, best, now: float) -> None:
        turn = wrap_angle(job.look_heading - self.robot.pose.theta)
        if abs(turn) > TURN_DONE and job.look_turned is None:
            self.robot.drive(0.0, math.copysign(min(SIDE_TURN_RATE, max(0.1, 2 * abs(turn))), turn),
                             self.cfg.command_duration, source="manipulation")
            if now - job.look_since > math.pi / SIDE_TURN_RATE + 3.0:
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
                         f"was last seen, nor turned to see it beside the arm (the floor behind is not known "
                         f"clear to back up and look from further); approach it again")

    def _phase_place_forward(self, job: ManipJob, frame, detections, now: float) -> None:
        """Back to the heading and the spot the look began at, then the drop from the fresh sighting."""
        if now - job.phase_started > BIN_BACK_TIME:
            self.robot.stop_base()
            self._finish(Result.FAILED, Cause.TIMEOUT, "place: the base did not come back to the bin after "
                                                       "looking for its tag")
            return
        turn = wrap_angle(job.look_origin.theta - self.robot.pose.theta)
        if abs(turn) > TURN_DONE:
            self.robot.drive(0.0, math.copysign(min(SIDE_TURN_RATE, max(0.1, 2 * abs(turn))), turn),
                             self.cfg.command_duration, source="manipulation")
            return
        if self._backed(job) > BIN_BACK_DONE:
            self.robot.drive(min(BIN_BACK_SPEED, max(0.03, self._backed(job))), 0.0,
                             self.cfg.command_duration, source="manipulation")
            return
        self.robot.stop_base()
        self._plan_drop(job, f"{job.place_target} seen again; at the bin again")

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
        if job.look_stage == "back":
            return f"from {self._backed(job):.2f} m back"
        turned = math.degrees(wrap_angle(self.robot.pose.theta - job.look_origin.theta))
        return f"turned {turned:+.0f}°"

    def _backed(self, job: ManipJob) -> float:
        """How far (m) the base stands behind where the look began, along the heading it had."""
        o, pose = job.look_origin, self.robot.pose
        if o is None:
            return 0.0
        return -((pose.x - o.x) * math.cos(o.theta) + (pose.y - o.y) * math.sin(o.theta))

    def _room_behind(self) -> float:
        """How far (m, up to BIN_BACK_MAX) the base may back up over floor its footprint swept
        (the navigator's map); 0 with no navigator."""
        room = getattr(self.navigator, "room_behind", None)
        return 0.0 if room is None else float(room(BIN_BACK_MAX))

    def _keep_looking_at(self, best) -> None:
        """The head on ``best``'s position from where the base stands now."""
        if best is None:
            return
        at = world_to_base(self.robot.pose, best.position)
        pan = head_pan_towards(self.description, at)
        self.robot.move_head(pan, look_tilt(self.description, at, pan), None, source="manipulation")
