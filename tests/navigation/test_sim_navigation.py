"""Navigation in the simulator, through the whole daemon: find and reach targets in home-1.

Each episode runs the daemon in-process with the pybullet driver on the
lockstep clock (the sim camera paces to its reader, so runs are as fast as the
CPU allows and repeatable); success is judged on the simulator's ground truth,
which the robot's own logic never reads.
"""

from pathlib import Path

import pytest

pytest.importorskip("pybullet")

from fetchd.testing.episode import run_episode  # noqa: E402

STANDOFF = 0.35
MODEL = Path(__file__).resolve().parents[3] / "shared" / "models" / "yolov8n_coco_int8.onnx"


def test_mapped_mode_reaches_the_banana_in_home_1():
    ep = run_episode("banana")
    assert ep.result == "reached", ep.reason
    assert ep.cause is None and ep.truth_distance <= STANDOFF
    assert ep.map and ep.map.endswith(".png") and Path(ep.map).exists()


def test_an_episode_out_of_time_cancels_the_job_with_cause_timeout():
    ep = run_episode("banana", sim_timeout=1.0)
    assert (ep.result, ep.cause) == ("timeout", "timeout") and "1 s of sim time" in ep.reason


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_mapped_mode_explores_into_another_room_and_reaches_the_bottle():
    ep = run_episode("bottle")
    assert ep.result == "reached", ep.reason
    assert ep.truth_distance <= STANDOFF


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_vision_mode_reaches_a_visible_target():
    ep = run_episode("banana", mode="vision")
    assert ep.result == "reached", ep.reason
    assert ep.truth_distance <= STANDOFF + 0.05


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_mapped_mode_with_realism_knobs_still_reaches_the_target():
    ep = run_episode("banana", overrides={"sim": {"camera_latency_ms": 150.0, "misregistration_px": 4,
                                                  "odom_scale_error": 0.03,
                                                  "odom_heading_drift_deg_per_m": 2.0}})
    assert ep.result == "reached", ep.reason
    assert ep.truth_distance <= STANDOFF + 0.1


@pytest.mark.slow
@pytest.mark.timeout(1200)
@pytest.mark.skipif(not MODEL.exists(), reason=f"{MODEL} is absent")
def test_the_real_yolo_detector_drives_the_search():
    ep = run_episode("bottle", overrides={"perception": {"model": str(MODEL), "threads": 1}})
    assert ep.result == "reached", ep.reason
    assert ep.truth_distance <= STANDOFF


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_mapped_mode_reaches_the_tag_bin():
    pytest.importorskip("pupil_apriltags")
    ep = run_episode("tag:0")
    assert ep.result == "reached", ep.reason
    assert ep.truth_distance <= STANDOFF, "judged to the tag on the bin's face"


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_mapped_mode_finds_a_named_person_by_face_in_another_room(tmp_path):
    pytest.importorskip("face_recognition")
    import cv2
    from fetchd.sim_driver.textures import FACES, face_photo
    for name in FACES:                       # enrolled from the photos the face plates show
        (tmp_path / name).mkdir()
        cv2.imwrite(str(tmp_path / name / "photo.png"), cv2.cvtColor(face_photo(name), cv2.COLOR_RGB2BGR))
    ep = run_episode("person:astronaut", overrides={"faces": {"dir": str(tmp_path)}}, wall_timeout=900)
    assert ep.result == "reached", ep.reason
    # the standoff is to the face, 0.1 m in front of the person's centre, where truth measures
    assert ep.truth_distance <= 0.8 + 0.1 + 0.05


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_a_random_home_with_the_drift_knobs_on_finds_the_object_and_returns_home():
    """Issue 12's acceptance test: a seeded random home (bench/nav_worlds.py's seed 2), the realism
    knobs on (latency, misregistration, odometry scale and heading drift), localisation on: the
    approach ends within the standoff (or, the banana being on a table whose edge keeps the base
    further off, where the arm can pick it) and ``home`` within 0.3 m of the start, both by truth."""
    ep = run_episode(None, overrides={
        "sim": {"world": "random", "seed": 2, "camera_width": 320, "camera_height": 240,
                "camera_latency_ms": 150.0, "misregistration_px": 4, "odom_scale_error": 0.03,
                "odom_heading_drift_deg_per_m": 2.0},
        "navigation": {"drift_stop_px": 30, "drift_resume_px": 20}},
        wall_timeout=1500, sim_timeout=600, return_home=True)
    assert ep.result == "reached" and (ep.truth_distance <= STANDOFF or ep.arm_reach), (ep.reason, ep.truth_distance)
    assert ep.home == "reached" and ep.home_truth_distance <= 0.3, (ep.home, ep.home_truth_distance)
    assert ep.localisation["enabled"] and ep.localisation["keyframes"] > 0
    cal = ep.localisation["calibration"]        # the drift knobs' truth: 0.971 and -1.94 deg/m
    assert abs(cal["scale"] - 1 / 1.03) < 0.015 and abs(cal["drift_deg_per_m"] + 2.0 / 1.03) < 1.0, cal
