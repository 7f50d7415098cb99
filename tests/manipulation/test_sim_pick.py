"""`pick banana` in home-1 through the whole daemon, judged on the simulator's ground truth.

The daemon runs in-process on the lockstep clock; the manipulator's verdict is
compared with the truth it never reads: the banana is at least 5 cm above where
it started and still between both fingers after 3 s of carry.
"""

import math
from pathlib import Path

import pytest

pytest.importorskip("pybullet")

from fetchd.testing.grasp_episode import LIFT_SUCCESS, run_grasp_episode  # noqa: E402

MODEL = Path(__file__).resolve().parents[3] / "shared" / "models" / "yolov8n_coco_int8.onnx"


def _check_held(ep):
    assert ep.result == "held", f"{ep.cause}: {ep.reason}"
    assert ep.truth_held, "the manipulator said held; sim truth says the banana is not in the hand"
    assert ep.rise >= LIFT_SUCCESS
    assert ep.picture and Path(ep.picture).exists()
    phases = [e["phase"] for e in ep.events if e.get("state") == "progress"]
    assert phases.index("look") < phases.index("plan") < phases.index("descend") < phases.index("verify_fingers")


def test_pick_banana_in_home_1_with_the_ground_truth_detector():
    _check_held(run_grasp_episode("banana", "pick"))


@pytest.mark.slow
@pytest.mark.timeout(900)
@pytest.mark.skipif(not MODEL.exists(), reason=f"needs the shared YOLO model at {MODEL}")
def test_pick_banana_in_home_1_with_the_real_yolo_model():
    _check_held(run_grasp_episode("banana", "pick", overrides={"perception": {"model": str(MODEL)}}))


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_pick_then_place_the_banana_on_the_floor_beside_the_robot():
    """After a held pick, ``place`` lowers it onto the floor and opens; truth: on the floor, not held."""
    import time

    from fetchd.testing.episode import sim_daemon

    daemon = sim_daemon(prefix="fetchd-place-")
    results = []
    daemon.events.subscribe(lambda ev: results.append(ev) if ev.get("kind") == "manipulation"
                            and "result" in ev else None)
    daemon.start()
    try:
        truth = daemon.drivers.providers["sim"].truth
        daemon.manipulator.pick("banana")
        end = time.monotonic() + 600
        while not results and time.monotonic() < end:
            time.sleep(0.1)
        assert results and results[0]["result"] == "held", results
        daemon.manipulator.place(point=(0.35, -0.15, 0.0))
        while len(results) < 2 and time.monotonic() < end:
            time.sleep(0.1)
        assert results[1]["result"] == "placed", results[1]
        clock = daemon.robot.clock
        settle = clock.now() + 2.0
        while clock.now() < settle:
            time.sleep(0.05)
        final = truth.to_dict()
    finally:
        daemon.shutdown()
    banana = next(o for o in final["objects"] if o["class"] == "banana")
    assert final["held"] is None
    assert banana["z"] < 0.03                          # resting on the floor again
    assert daemon.manipulator.holding is None


def test_an_object_taken_from_a_table_is_carried_inside_the_footprint():
    """Lifted clear of its table the object is held high and out to the side; once verified it is
    lowered to the standard carry pose, so the hand rides inside the body's footprint (the raised
    hand caught table edges and door frames and spun the base while it drove)."""
    from fetchd.description import DEFAULT
    from fetchd.description.kinematics import gripper_pose

    ep = run_grasp_episode("banana", "pick", overrides={"sim": {"world": "grasp-trial", "seed": 3,
                                                                "trial_surface": "table", "trial_clutter": "no"}})
    assert ep.result == "held", f"{ep.cause}: {ep.reason}"
    assert ep.truth_held, "the manipulator said held; sim truth says the banana is not in the hand"
    phases = [e["phase"] for e in ep.events if e.get("state") == "progress"]
    assert phases.index("verify_fingers") < phases.index("tuck")      # verified where it was lifted to
    hand = gripper_pose(DEFAULT.arm, ep.final_joints)[:3, 3]
    assert math.hypot(hand[0], hand[1]) < DEFAULT.base.footprint_radius, hand
