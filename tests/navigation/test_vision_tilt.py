"""Vision mode's head tilt follows the target's row with 60/40 px hysteresis (a pure function of the
row and the tilt at capture), and with it a target on a table stays in the image down to the
standoff — which the old two fixed tilts (far and within 1.2 m) did not manage."""

import math

import numpy as np
import pytest

from fetchd.description import DEFAULT
from fetchd.description.kinematics import camera_in_base
from fetchd.drivers.types import Intrinsics, Pose2D, RGBDFrame
from fetchd.navigation.sighting import Sighting
from fetchd.navigation.target_kinds import LOW_NEAR_TILT, LOW_TILT, NEAR_RANGE
from fetchd.navigation.vision import VisionNavigator
from fetchd.navigation.vision_tilt import TiltTracker, box_row, camera_pitch, track_tilt

from nav_helpers import cfg

INTR = Intrinsics(320, 240, 307.0, 307.0, 159.5, 119.5)   # the bench's 320x240 D435-like camera


def test_tilt_holds_inside_the_dead_band_and_recentres_with_hysteresis():
    args = dict(cy=120.0, fy=300.0, stop_px=30, resume_px=20, lower=-1.2, upper=0.8)
    assert track_tilt(150.0, tilt=-0.3, centring=False, **args) == (None, False), "30 px: hold"
    aim, centring = track_tilt(151.0, tilt=-0.3, centring=False, **args)
    assert centring and aim == pytest.approx(-0.3 - math.atan2(31.0, 300.0)), "below: look further down"
    aim, centring = track_tilt(95.0, tilt=-0.3, centring=True, **args)
    assert centring and aim == pytest.approx(-0.3 + math.atan2(25.0, 300.0)), \
        "still re-aiming until within 20 px, upwards for a row above the centre"
    assert track_tilt(100.0, tilt=-0.2, centring=True, **args) == (None, False), "20 px: centred"
    assert track_tilt(239.0, tilt=-1.1, centring=False, **args)[0] == -1.2, "clamped to the range"
    assert track_tilt(0.0, tilt=0.75, centring=False, **args)[0] == 0.8


def test_tilt_rejects_bad_input():
    args = dict(cy=120.0, tilt=0.0, centring=False, lower=-1.0, upper=1.0)
    with pytest.raises(ValueError, match="fy"):
        track_tilt(100.0, fy=0.0, stop_px=30, resume_px=20, **args)
    with pytest.raises(ValueError, match="resume_px"):
        track_tilt(100.0, fy=300.0, stop_px=20, resume_px=30, **args)
    with pytest.raises(ValueError, match="row"):
        track_tilt(math.nan, fy=300.0, stop_px=30, resume_px=20, **args)
    with pytest.raises(ValueError, match="outside"):
        TiltTracker(search=-1.5, stop_px=30, resume_px=20)
    with pytest.raises(ValueError, match="x1, y1, x2, y2"):
        box_row((1.0, 2.0))
    with pytest.raises(ValueError, match="4x4"):
        camera_pitch(np.eye(3))


@pytest.mark.parametrize("tilt", [-1.0, -0.35, 0.0, 0.45])
def test_camera_pitch_is_the_head_tilt_of_the_robot_description(tilt):
    assert camera_pitch(camera_in_base(DEFAULT.head, 0.0, tilt)) == pytest.approx(tilt, abs=1e-9)
    assert camera_pitch(camera_in_base(DEFAULT.head, 0.4, tilt)) == pytest.approx(tilt, abs=1e-9), \
        "pan does not change the pitch"


def project_row(distance: float, height: float, tilt: float) -> float | None:
    """The row of a point ``distance`` m ahead of the base centre and ``height`` m up, seen at
    ``tilt``; None outside the image."""
    cam = camera_in_base(DEFAULT.head, 0.0, tilt)
    p = np.linalg.inv(cam) @ np.array([distance, 0.0, height, 1.0])
    if p[2] <= 0.0:
        return None
    row = INTR.cy + INTR.fy * p[1] / p[2]
    return row if 0.0 <= row < INTR.height else None


def frame_at(tilt: float, stamp: float) -> RGBDFrame:
    return RGBDFrame(np.zeros((1, 1, 3), np.uint8), np.zeros((1, 1), np.float32), INTR,
                     camera_in_base(DEFAULT.head, 0.0, tilt), stamp)


def approach_rows(height: float, tracking: bool) -> list[float | None]:
    """Drive from 3 m to 0.35 m at a target ``height`` m up, the head tracking it (``tracking``)
    or at the old fixed tilts (far / within NEAR_RANGE); the target's row at each step."""
    v = VisionNavigator(cfg(drift_stop_px=30, drift_resume_px=20))
    tilt, rows = LOW_TILT, []
    for k, distance in enumerate(np.linspace(3.0, 0.35, 60)):
        row = project_row(distance, height, tilt)
        rows.append(row)
        box = None if row is None else (150.0, row - 5.0, 170.0, row + 5.0)
        s = (None if row is None
             else Sighting(k * 0.2, 160.0, INTR.cx, INTR.fx, (distance, 0.0), distance, box))
        v.update(k * 0.2, Pose2D(), s, clearance=math.inf)
        if tracking:
            tilt = v.head_tilt(s, frame_at(tilt, k * 0.2))   # the head gets there before the next frame
        else:
            tilt = LOW_NEAR_TILT if distance < NEAR_RANGE else LOW_TILT
    return rows


@pytest.mark.parametrize("height", [0.0, 0.2, 0.47])
def test_tracking_keeps_a_floor_or_table_target_in_view_to_the_standoff(height):
    rows = approach_rows(height, tracking=True)
    assert all(r is not None for r in rows), f"lost at step {rows.index(None)}"
    assert max(abs(r - INTR.cy) for r in rows[10:]) < 60, "kept near the centre row"


def test_the_fixed_near_tilt_loses_a_table_target_at_the_near_range():
    rows = approach_rows(0.47, tracking=False)
    assert any(r is None for r in rows), "the old rule drops a table object out of the top of the view"


def test_head_goes_back_to_the_search_tilt_while_scanning_and_holds_between_sightings():
    v = VisionNavigator(cfg(drift_stop_px=30, drift_resume_px=20), search_tilt=-0.35)
    assert v.head_tilt(None, frame_at(-0.35, 0.0)) == -0.35 and v.state == "scanning"
    s = Sighting(0.0, 160.0, INTR.cx, INTR.fx, (2.0, 0.0), 2.0, (150.0, 10.0, 170.0, 30.0))
    v.update(0.0, Pose2D(), s)
    up = v.head_tilt(s, frame_at(-0.35, 0.0))
    assert v.state == "driving" and up > -0.35 + 0.25, "a row near the top: look up"
    v.update(0.2, Pose2D(), None)
    assert v.head_tilt(None, frame_at(up, 0.2)) == up, "no sighting this frame: hold"
    v.update(10.0, Pose2D(-2.0, 0.0, 0.0), None)       # lost far from it: scanning again
    assert v.state == "scanning" and v.head_tilt(None, frame_at(up, 10.0)) == -0.35
