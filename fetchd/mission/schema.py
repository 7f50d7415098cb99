"""The ``[mission]`` config section, owned by :mod:`fetchd.mission` (imports nothing heavy).

Kept apart from the machine so the schema (validation, ``fetchd
config-defaults``, the README table) is complete without importing the
mission. Times are seconds of the daemon's clock (sim time in the simulator).

Each ``<phase>_timeout`` bounds one wait of that phase: it restarts when the
phase is entered, when a recovery starts its effect again (a re-search, the
vision fallback), on each delivery step and on ``resume``. That keeps a
mapped search that ran long from eating the vision search's time, while the
re-search count still bounds the whole mission. While the arm holds the
object out to a person, ``handover_release_timeout`` governs instead.
"""

from __future__ import annotations

from ..config import Field, boolean, integer, number, one_of, register_section

SECTION = "mission"


def _timeout(default: float, what: str) -> Field:
    return Field(default, number(1.0, 3600.0), f"{what}: the mission fails with cause timeout after "
                                               "this many seconds")


FIELDS: dict[str, Field] = {
    # -- per-phase timeouts (Phase.config_key names them)
    "listen_timeout": _timeout(30.0, "LISTEN (recording, transcribing and parsing the command)"),
    "search_timeout": _timeout(600.0, "one SEARCH (find and approach the object; restarts on a re-search "
                                      "or the vision fallback)"),
    "plan_grasp_timeout": _timeout(120.0, "PLAN_GRASP (centre the object, plan on its depth, reposition)"),
    "pre_grasp_timeout": _timeout(30.0, "PRE_GRASP (open and go above the grasp point)"),
    "grasp_timeout": _timeout(30.0, "GRASP (descend, close, lift)"),
    "verify_grasp_timeout": _timeout(30.0, "VERIFY_GRASP (carry pose and the held check)"),
    "return_timeout": _timeout(600.0, "one RETURN (home, or search and approach the person or bin)"),
    "deliver_timeout": _timeout(60.0, "each DELIVER step (place, hand-over pose, release; the wait "
                                      "for the person to take the object is handover_release_timeout)"),
    # -- recovery
    "max_researches": Field(2, integer(0, 10), "searches again after the target was lost, or a grasp "
                            "ended not_held or not_found, before the mission fails (from the last sighting)"),
    "vision_fallback": Field(True, boolean, "a mapped-mode approach that fails not_found, unreachable or "
                             "lost_target is tried again in vision mode for the rest of that leg; the trip to "
                             "the destination starts in the command's mode again (besides "
                             "navigation.vision_fallback, which does it inside one navigation job)"),
    "cancel_object": Field("keep", one_of("keep", "release"), "what a cancelled mission does with an "
                           "object in the gripper: keep holding it, or open the gripper where the arm is"),
    # -- delivery
    "home_delivery": Field("floor", one_of("floor", "handover"), "delivery home: lower the object onto the "
                           "floor in front of the robot, or hold it out and release it like to a person"),
    # 0.36, not 0.30: a banana put down at 0.30 m was twice judged resting 0.11 m up, on the body's top
    # (random worlds 10 and 13); from 0.36 m even one lying lengthwise (0.1 m half-length) clears the
    # body's 0.175 m radius
    "floor_place_forward": Field(0.36, number(0.1, 1.0), "a floor delivery puts the object this far ahead "
                                 "of the base origin (base frame x, m) on the floor"),
    "handover_release_timeout": Field(20.0, number(1.0, 600.0), "seconds the arm holds the object out "
                                      "before it lets go, unless `release` or a pull comes first"),
    # -- jobs
    "queue_size": Field(4, integer(1, 64), "fetch commands waiting behind the running one; more are refused"),
}

register_section(SECTION, FIELDS, __name__)
