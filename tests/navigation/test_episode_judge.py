"""The navigation bench's judge of an approach that stopped at a table: is the object within the arm's reach?

Why: an object on a table stands up to 0.15 m in from the edge, and the base stops with
the edge 0.035 m past its clearance radius, so its centre ends 0.36-0.45 m from the
object, outside the 0.35 m standoff, though the grasp can pick it from there (the mission
treats such a stop as reached). The bench judged these "short of the standoff".
"""

import math
from types import SimpleNamespace

from fetchd.description import DEFAULT
from fetchd.manipulation.ik import TopDownIK
from fetchd.testing.episode import _in_arm_reach

DAEMON = SimpleNamespace(manipulator=SimpleNamespace(ik=TopDownIK(DEFAULT.arm)))


def _truth(distance, bearing_deg, z, theta=0.3):
    b = theta + math.radians(bearing_deg)
    return {"robot": {"x": 1.0, "y": 2.0, "theta": theta},
            "objects": [{"class": "banana", "x": 1.0 + distance * math.cos(b), "y": 2.0 + distance * math.sin(b),
                         "z": z}]}


def test_an_object_on_a_table_a_little_beyond_the_standoff_is_within_reach():
    assert _in_arm_reach(DAEMON, _truth(0.40, 0.0, 0.34), "banana")
    assert _in_arm_reach(DAEMON, _truth(0.40, 35.0, 0.34), "banana"), "after the base turns to face it"


def test_too_far_too_high_or_another_class_is_not():
    assert not _in_arm_reach(DAEMON, _truth(0.70, 0.0, 0.34), "banana")
    assert not _in_arm_reach(DAEMON, _truth(0.40, 0.0, 0.90), "banana")
    assert not _in_arm_reach(DAEMON, _truth(0.40, 0.0, 0.34), "cup")
    assert not _in_arm_reach(DAEMON, _truth(0.40, 0.0, 0.34), "person:astronaut")
    assert not _in_arm_reach(SimpleNamespace(manipulator=None), _truth(0.40, 0.0, 0.34), "banana")
