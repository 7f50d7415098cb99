"""The search for a named person: bodies are seen across a room, faces only up close.

Why the navigator's approach to ``person:NAME`` is not enough on its own: a
face is recognised only from the front and near — in home-1 at 320×240 the
astronaut's face (dlib's HOG, two upsamplings) is found from 1.3 to 2.0 m
straight ahead, at 640×480 out to 3 m, never from 0.8–1.0 m (the camera, 0.55 m
up, sees it from too far below) — while a mapped approach looks up at face
height only in its 360° scans at reached frontiers and drives with the head
down. Exploring the home, the robot passed 1.3 m from the astronaut with its
head down, never scanned there, and left: "never found". But the same
exploration sees people's *bodies* (the detector's ``person`` class) from
metres away, head down or not.

So the person search is: explore with the navigator's approach to the face
(which finishes the job by itself whenever the face is recognised), and each
time perception confirms a body not yet looked at, go to a look-out
:data:`LOOK_DISTANCE` from it — first on the side the robot sees it from, then
around it (a person may face away) — and start the approach there: it begins
with a 360° scan at face height, so a face that is there is recognised and
approached to hand-over distance. A look that ends without the face (the scan
is over and the approach moved on to exploring), or a body recognised as
somebody else, rules that look or that body out. When the bodies are used up
the approach goes on exploring; its own failure is the search's failure.

Everything here runs on the mission thread (the navigator publishes its events
while holding its lock, so it must never be called from an event handler);
:class:`~.effects.Effects` defers the events to that thread. A navigation
result this search's own requests replaced, or of a leg it has moved past, is
stale and dropped: :meth:`PersonSearch.on_result` passes on only the result
the mission must hear — the approach reached, or the search failed.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from ..drivers.types import Pose2D
from ..navigation.lookout import best_spot

log = logging.getLogger(__name__)

#: a look-out stands this far (m) from the body: where the face is recognised (see above)
LOOK_DISTANCE = 1.5
#: bearings (rad) of the successive look-outs around a body, from the side it was seen from, in a
#: ring (each a short hop from the last): a face is found only within about 30° of straight on
#: (simulator, 640×480: found from 0–30° off its facing at 1.5 m, never from 45°), so three
#: look-outs 120° apart missed a person facing between two of them
LOOK_TURNS = tuple(math.radians(d) for d in (0.0, 60.0, 120.0, 180.0, -120.0, -60.0))
#: where a look-out's ideal spot is blocked on the map (a wall, furniture), spots this far round
#: (rad) and at these distances (m) from the body are tried instead, nearest the ideal first
LOOK_SHIFTS = tuple(math.radians(d) for d in (0.0, 15.0, -15.0, 25.0, -25.0))
LOOK_RADII = (LOOK_DISTANCE, 1.3, 1.8)
#: the ring's spacing (rad): a look's neighbouring sides lie this far round either way
LOOK_STEP = math.radians(60.0)
#: a look beside a side with no spot shifts this far (rad, positive: towards that side) first
TOWARD_SHIFTS = tuple(math.radians(d) for d in (25.0, 15.0, 35.0, 0.0, -15.0, -25.0))
#: body sightings this near (m) are one person (their estimates wander over the body)
SAME_BODY = 1.0
#: a face of somebody else recognised this near (m) a body rules that body out
SOMEONE_ELSE = 1.0
#: a body placed nearer (m) the robot than this when it is seen is no body: a person box whose
#: centre depth fell on an occluder beside the robot (a door frame the person is seen past)
NOT_THE_ROBOT = 0.6
#: the last notes a search's report keeps
NOTES_KEPT = 40
#: navigation causes that mean someone else stopped the job (a stop, an e-stop): the mission's to handle
INTERRUPTED = frozenset({"cancelled", "rejected"})


@dataclass
class Body:
    """A person's body perception confirmed: where (map frame), how often seen, looks spent."""

    x: float
    y: float
    seen: int = 1
    looks: int = 0
    bearing: float | None = None          #: from the body to the robot at the first look
    ruled_out: str = ""

    def merge(self, x: float, y: float) -> None:
        """A new sighting: it replaces the place (perception's estimate is already the median
        of its last seconds; an earlier one, from further away or past an occluder — a chair
        in front of the legs put the astronaut 0.9 m too near — is the worse one)."""
        self.seen += 1
        self.x, self.y = x, y

    @property
    def open(self) -> bool:
        return not self.ruled_out and self.looks < len(LOOK_TURNS)


class PersonSearch:
    """One search for ``target`` (``person:NAME``) in mapped mode; see the module docstring.

    ``navigator`` needs ``approach(target, mode)``, ``goto(x, y)``, ``status()`` and
    ``lookout_scores(spots, towards)`` (:mod:`fetchd.navigation.lookout`);
    ``pose()`` is the robot's map pose; ``recognised()`` says whether perception holds a
    confirmed sighting of the face. ``leg`` is what the navigator is doing for it:
    ``approach`` (exploring, looking, or closing in) or ``goto`` (to a look-out).
    """

    def __init__(self, navigator: Any, pose: Callable[[], Pose2D], target: str, mode: str,
                 recognised: Callable[[], bool]) -> None:
        if not target.startswith("person:"):
            raise ValueError(f"a person search needs a person:NAME target, got {target!r}")
        self.navigator = navigator
        self.pose = pose
        self.target = target
        self.mode = mode
        self.recognised = recognised
        self.bodies: list[Body] = []
        self.state = "idle"                   # explore | goto | look | close
        self.leg = ""
        self.looking_at: Body | None = None
        self.looks = 0                        # look-outs visited (for the report)
        self.notes: list[str] = []
        #: True while this search's own request runs: what it replaces is not news
        self.replacing = False

    # -- requests ---------------------------------------------------------------------
    def start(self, seen: list[Mapping[str, Any]] = ()) -> None:
        """Start exploring for the face; ``seen`` are perception's confirmed targets so far
        (``status()["targets"]``), whose bodies are looked at first."""
        for t in seen:
            if t.get("class") == "person" and t.get("confirmed") and t.get("world"):
                self._add(float(t["world"][0]), float(t["world"][1]))
        if not self.recognised() and self._next_look():
            return
        self._approach("explore")

    def _approach(self, state: str) -> None:
        self._request(lambda: self.navigator.approach(self.target, self.mode))
        self.state, self.leg = state, "approach"

    def _request(self, call: Callable[[], Any]) -> None:
        self.replacing = True
        try:
            call()
        finally:
            self.replacing = False

    def _note(self, text: str) -> None:
        log.info("person search (%s): %s", self.target, text)
        self.notes.append(text)

    # -- bodies and looks -----------------------------------------------------------------
    def _add(self, x: float, y: float) -> Body:
        for b in self.bodies:
            if math.hypot(b.x - x, b.y - y) < SAME_BODY:
                b.merge(x, y)
                return b
        body = Body(x, y)
        self.bodies.append(body)
        self._note(f"a person at ({x:.2f}, {y:.2f})")
        return body

    def _next_look(self) -> bool:
        """Set out for the next look-out: the next side of the body looked at last, while it has
        one (the robot is near it already), else the nearest open body's first; False: none left.
        A side with no spot to stand on and see the body from (on the map) is skipped at once."""
        while True:
            pose = self.pose()
            open_ = [b for b in self.bodies if b.open]
            if not open_:
                self.looking_at = None
                return False
            current = next((b for b in open_ if b is self.looking_at), None)
            body = current or min(open_, key=lambda b: (b.looks, math.hypot(b.x - pose.x, b.y - pose.y)))
            if body.bearing is None:
                body.bearing = math.atan2(pose.y - body.y, pose.x - body.x)
            a = body.bearing + LOOK_TURNS[body.looks]
            body.looks += 1
            self.looking_at = body
            spot = self._spot(body, a)
            if spot is None:
                self._note(f"look {body.looks} of {len(LOOK_TURNS)} at the person at ({body.x:.2f}, "
                           f"{body.y:.2f}) skipped: no spot on that side to stand on and see them from")
                continue
            x, y = spot
            self.looks += 1
            self._note(f"look {body.looks} of {len(LOOK_TURNS)} at the person at ({body.x:.2f}, {body.y:.2f}): "
                       f"going to ({x:.2f}, {y:.2f})")
            self._request(lambda: self.navigator.goto(x, y))
            self.state, self.leg = "goto", "goto"
            return True

    def _spot(self, body: Body, bearing: float) -> tuple[float, float] | None:
        """Where to stand to look at ``body`` from ``bearing``: the ideal spot if the map has room,
        else the nearest shifted one that does; None when every one is blocked.

        Where one neighbouring side of the ring has no spot at all, this look shifts towards it
        first (TOWARD_SHIFTS): a face is found only within about 30° of straight on, so a skipped
        side leaves a gap its neighbours' straight-on looks do not cover (random world 12: the
        astronaut faced a wall, 142° round from the robot's side; the 120° side had no spot, the
        180° look was 40° off the face and missed it). The other neighbour covers what this look
        gives up on its far side."""
        sides = {side: self._candidates(body, bearing + side * LOOK_STEP, LOOK_SHIFTS) for side in (-1.0, 1.0)}
        own = {side: self._candidates(body, bearing, tuple(side * d for d in TOWARD_SHIFTS)) for side in (-1.0, 1.0)}
        own[0.0] = self._candidates(body, bearing, LOOK_SHIFTS)
        spots = [p for group in (*sides.values(), *own.values()) for p in group]
        score = dict(zip(spots, self.navigator.lookout_scores(spots, (body.x, body.y))))   # one map query

        def first(candidates):
            return best_spot(candidates, [score[p] for p in candidates])
        blocked = [side for side, candidates in sides.items() if first(candidates) is None]
        return first(own[blocked[0] if len(blocked) == 1 else 0.0])

    def _candidates(self, body: Body, bearing: float, shifts) -> list[tuple[float, float]]:
        """Spots to see ``body`` from ``bearing``, by ``shifts`` then LOOK_RADII (the order of preference)."""
        return [(body.x + r * math.cos(bearing + d), body.y + r * math.sin(bearing + d))
                for d in shifts for r in LOOK_RADII]

    def _look_failed(self, why: str) -> None:
        self._note(f"no {self.target} {why}")
        if not self._next_look():
            if self.state == "look" and self.leg == "approach":
                self.state = "explore"          # the approach goes on exploring by itself
            else:
                self._approach("explore")

    # -- events (on the mission thread) -------------------------------------------------------
    def on_detection(self, ev: Mapping[str, Any]) -> None:
        cls = str(ev.get("class", ""))
        world = ev.get("world")
        if not ev.get("confirmed") or self.state in ("idle", "close"):
            return
        if cls == self.target:
            self._note("face recognised: approaching to hand-over distance")
            if self.leg == "goto":
                self._approach("close")
            else:
                self.state = "close"
            return
        if not world:
            return
        x, y = float(world[0]), float(world[1])
        if cls == "person":
            pose = self.pose()
            if math.hypot(x - pose.x, y - pose.y) < NOT_THE_ROBOT:
                return
            self._add(x, y)
            if self.state == "explore" and not self.recognised():
                self._next_look()
        elif cls.startswith("person:") and cls != "person:unknown":
            for b in self.bodies:
                if not b.ruled_out and math.hypot(b.x - x, b.y - y) < SOMEONE_ELSE:
                    b.ruled_out = cls.split(":", 1)[1]
                    self._note(f"the person at ({b.x:.2f}, {b.y:.2f}) is {b.ruled_out}")

    def on_progress(self) -> None:
        """A navigation progress note: a look whose scan is over without the face has failed."""
        if self.state != "look" or self.recognised():
            return
        job = (self.navigator.status() or {}).get("job") or {}
        if job.get("job") == "approach" and job.get("phase") not in ("scan", "approach"):
            self._look_failed("from this look-out")

    def on_fallback(self) -> bool:
        """The navigator's approach failed in mapped mode and goes on in vision mode: look at
        the bodies left first. True when the mission should hear of the fallback."""
        if self.recognised() or self.state == "close":
            return True
        if self._next_look():
            return False
        return True

    def on_result(self, ev: Mapping[str, Any]) -> Mapping[str, Any] | None:
        """The result the mission must hear, or None (stale, or the search goes on)."""
        if self.replacing or ev.get("job") != self.leg:
            return None
        reached = ev.get("result") == "reached"
        if ev.get("cause") in INTERRUPTED:
            return ev
        if self.leg == "goto":
            if reached:
                if self.recognised():
                    self._approach("close")
                else:
                    self._approach("look")
            else:
                self._look_failed(f"looked for: the look-out is out of reach ({ev.get('reason', '')})")
            return None
        if reached or self.recognised():
            return ev
        if self._next_look():
            return None
        return ev

    def to_dict(self) -> dict[str, Any]:
        return {"target": self.target, "state": self.state, "looks": self.looks,
                "people": [{"x": round(b.x, 2), "y": round(b.y, 2), "looks": b.looks, "ruled_out": b.ruled_out}
                           for b in self.bodies],
                "notes": self.notes[-NOTES_KEPT:]}
