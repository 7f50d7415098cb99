"""Was the object delivered? The verdict on the simulator's ground truth, for the demo, tests and bench.

The mission says DONE when its own checks pass: the place or release was
verified by the robot's senses. Whether the object is really where it was
asked to go is a different question, answered here from the truth the robot
never reads (``sim_truth``: objects, the held object, bins, people, the robot)
taken before the command and after the mission ended. One judge, shared by
``fetchd demo``, the mission tests and ``bench/mission.py``, so the three
cannot disagree on what "delivered" means:

* the object is the one of the commanded class that moved (more than
  :data:`MOVED` from where it stood before), and nothing holds it — released;
* **home**: it stands on the floor (its base below :data:`FLOOR_Z`) within
  :data:`HOME_RADIUS` of where the robot was when the command was given;
* **tag bin**: it lies inside the bin's footprint (the bin's own frame, its
  size), below the rim;
* **person**: it is within :data:`HANDOVER_RADIUS` of the person — the
  hand-over zone in front of them, where a taken or timed-out hand-over leaves it.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from .world_spec import BinSpec

#: an object that moved less than this (m) is where it stood: not the one that was carried
MOVED = 0.05
#: a home delivery must end this close (m) to where the command was given
HOME_RADIUS = 1.0
#: an object whose base is higher than this (m) is not on the floor
FLOOR_Z = 0.05
#: a hand-over must end this close (m) to the person's centre
HANDOVER_RADIUS = 1.2
#: the truth is judged once every object has moved less than SETTLED (m) over SETTLE_WINDOW s of
#: sim time, or after SETTLE_LIMIT s: a banana released over a bin was once judged in mid-fall,
#: 8 cm from the bin's centre and above its rim, "outside" a bin it then fell into
SETTLED, SETTLE_WINDOW, SETTLE_LIMIT = 0.005, 0.5, 3.0
#: reads of the truth at most, for a simulation whose clock stands still
MAX_READS = 600
#: a bin of which the truth gives no size has the simulator's default
DEFAULT_BIN_SIZE: tuple[float, float, float] = BinSpec.size


def settled_truth(read: Callable[[], Mapping[str, Any]], poll: float = 0.05) -> Mapping[str, Any]:
    """The truth (``read()``: a ``sim_truth`` dict with ``time`` and ``objects``) once nothing moves:
    every object within :data:`SETTLED` of where it was :data:`SETTLE_WINDOW` s of sim time before,
    or the last read after :data:`SETTLE_LIMIT` s. The simulation runs on while this waits; ``poll``
    (wall s) spaces the reads, the condition is on sim time and positions; a simulation whose
    clock stands still is read at most ``MAX_READS`` times."""
    wait = threading.Event()
    start = last = now = read()
    for _ in range(MAX_READS):
        now = read()
        if now["time"] - last["time"] >= SETTLE_WINDOW:
            if _still_since(last, now) or now["time"] - start["time"] >= SETTLE_LIMIT:
                return now
            last = now
        wait.wait(poll)
    return now


def _still_since(before: Mapping[str, Any], after: Mapping[str, Any]) -> bool:
    was = {o["name"]: o for o in before["objects"]}
    for o in after["objects"]:
        p = was.get(o["name"])
        if p is not None and math.dist((o["x"], o["y"], o["z"]), (p["x"], p["y"], p["z"])) > SETTLED:
            return False
    return True


@dataclass(frozen=True)
class Delivery:
    """The verdict: ``delivered``, the object judged (its sim name, or None when none moved),
    the distance that was judged (m; to home, the bin's centre or the person), whether it
    is still held, and the verdict in words."""

    delivered: bool
    kind: str                   #: home | tag | person
    object: str | None
    distance: float
    held: bool
    verdict: str

    def to_dict(self) -> dict[str, Any]:
        return {"delivered": self.delivered, "kind": self.kind, "object": self.object,
                "distance": self.distance, "held": self.held, "verdict": self.verdict}


def judge_delivery(command: Mapping[str, Any], before: Mapping[str, Any], after: Mapping[str, Any]) -> Delivery:
    """The delivery of ``command`` (a mission command's dict: ``object``, ``destination``)
    judged on ``before`` (truth when the command was given) and ``after`` (when it ended)."""
    cls = command.get("object")
    dest = command.get("destination") or {}
    kind = dest.get("kind")
    if kind not in ("home", "tag", "person"):
        raise ValueError(f"destination kind {kind!r}: expected home, tag or person")
    start = {o["name"]: o for o in before["objects"]}
    moved = [o for o in after["objects"] if o["class"] == cls and o["name"] in start
             and math.hypot(o["x"] - start[o["name"]]["x"], o["y"] - start[o["name"]]["y"]) > MOVED]
    held_name = after.get("held")
    if not moved:
        return Delivery(False, kind, None, math.inf, held_name is not None,
                        f"no {cls} has moved" + (f" (the gripper holds {held_name})" if held_name else "")
                        + " -> NOT delivered")
    judge = {"home": _home, "tag": _bin, "person": _person}[kind]
    # several of the class moved (one knocked over on the way): judge the best placed
    verdicts = [judge(o, dest, before, after, o["name"] == held_name) for o in moved]
    return min(verdicts, key=lambda v: (not v.delivered, v.distance))


def _still(held: bool) -> str:
    return ", still held" if held else ""


def _home(o, dest, before, after, held: bool) -> Delivery:
    home = before["robot"]
    d = math.hypot(o["x"] - home["x"], o["y"] - home["y"])
    on_floor = float(o.get("z", 0.0)) <= FLOOR_Z
    ok = d <= HOME_RADIUS and on_floor and not held
    where = "on the floor" if on_floor else f"{o.get('z', 0.0):.2f} m up (not on the floor)"
    return Delivery(ok, "home", o["name"], d, held,
                    f"{o['name']} is {d:.2f} m from where the command was given, {where}"
                    f"{_still(held)} -> {'delivered' if ok else 'NOT delivered'}")


def _bin(o, dest, before, after, held: bool) -> Delivery:
    bins = [b for b in after["bins"] if b["tag_id"] == dest.get("id")]
    if not bins:
        return Delivery(False, "tag", o["name"], math.inf, held,
                        f"the world has no bin with tag {dest.get('id')} -> NOT delivered")
    best = None
    for b in bins:
        inside, d = _in_footprint(o, b)
        if best is None or (inside, -d) > (best[0], -best[1]):
            best = (inside, d, b)
    inside, d, b = best
    ok = inside and not held
    return Delivery(ok, "tag", o["name"], d, held,
                    f"{o['name']} is {d:.2f} m from the centre of tag {b['tag_id']}'s bin, "
                    f"{'inside' if inside else 'outside'} its footprint{_still(held)} "
                    f"-> {'delivered' if ok else 'NOT delivered'}")


def _in_footprint(o: Mapping[str, Any], b: Mapping[str, Any]) -> tuple[bool, float]:
    """Whether the object's base point is inside bin ``b``'s footprint and below its rim, and its
    distance from the bin's centre. The bin's yaw is the direction of its tag (on its +x face)
    unless the truth gives ``yaw``; its size is ``size`` or :data:`DEFAULT_BIN_SIZE`."""
    size = tuple(b.get("size") or DEFAULT_BIN_SIZE)
    yaw = b["yaw"] if "yaw" in b else math.atan2(b["tag_y"] - b["y"], b["tag_x"] - b["x"])
    dx, dy = o["x"] - b["x"], o["y"] - b["y"]
    c, s = math.cos(yaw), math.sin(yaw)
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    inside = abs(lx) <= size[0] / 2 and abs(ly) <= size[1] / 2 and float(o.get("z", 0.0)) < size[2]
    return inside, math.hypot(dx, dy)


def _person(o, dest, before, after, held: bool) -> Delivery:
    name = str(dest.get("name", ""))
    people = [p for p in after["people"] if p["face"].casefold() == name.casefold()]
    d = min((math.hypot(o["x"] - p["x"], o["y"] - p["y"]) for p in people), default=math.inf)
    ok = d <= HANDOVER_RADIUS and not held
    return Delivery(ok, "person", o["name"], d, held,
                    f"{o['name']} is {d:.2f} m from {name}{_still(held)} -> "
                    f"{'handed over' if ok else 'NOT handed over'}")
