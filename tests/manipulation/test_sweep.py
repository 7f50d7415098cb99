"""The min-width sweep, the object's shape and rim grasps, on point sets of known shapes.

Boxes at known yaws must be closed on across their narrow side (the closing
axis perpendicular to the long side, within one 5° step), a 6 cm cylinder
measures 6 cm at every yaw, a hollow 9 cm ring gets a rim grasp on the side
facing the arm, and neighbouring points steer the yaw away from them. Point
sets are sampled surfaces with 1 mm of depth noise along a camera ray (the
head camera looks down at about 50°), seeded. Noise spreads an edge outwards,
so widths may read up to ~2 noise sigmas wide per side (the safe direction:
the opening grows with it); the tolerances allow for that.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fetchd.description import DEFAULT
from fetchd.manipulation.params import GraspSettings
from fetchd.manipulation.plane import Plane
from fetchd.manipulation.rim import find_rim, rim_candidates
from fetchd.manipulation.sweep import (footprint, min_width_sweep, object_shape, pad_height, rank,
                                       GraspCandidate, wrap_yaw)

GRIPPER = DEFAULT.arm.gripper
SETTINGS = GraspSettings()
FLOOR = Plane((0.0, 0.0, 1.0), 0.0, 1000, 32, 0.002, True, True)
NOISE = 0.001
#: widths within this of the truth (m)
WIDTH_TOL = 0.004
#: the direction depth noise moves a point: along the ray of a camera behind and above
RAY = np.array([0.47, 0.0, -0.55]) / np.linalg.norm([0.47, 0.0, -0.55])


def noisy(rng, pts):
    return pts + rng.normal(0, NOISE, (pts.shape[0], 1)) * RAY


def box_points(rng, cx, cy, length, width, height, yaw, n=6000):
    """Top face and the four sides of a box (long side ``length`` along ``yaw``)."""
    area = np.array([length * width, length * height, length * height, width * height, width * height])
    k = rng.choice(5, size=n, p=area / area.sum())
    s, t = rng.uniform(-0.5, 0.5, n), rng.uniform(0.0, 1.0, n)
    local = np.zeros((n, 3))
    top, a, b, c, d = (k == i for i in range(5))
    local[top] = np.column_stack([s[top] * length, (t[top] - 0.5) * width, np.full(top.sum(), height)])
    local[a] = np.column_stack([s[a] * length, np.full(a.sum(), width / 2), t[a] * height])
    local[b] = np.column_stack([s[b] * length, np.full(b.sum(), -width / 2), t[b] * height])
    local[c] = np.column_stack([np.full(c.sum(), length / 2), s[c] * width, t[c] * height])
    local[d] = np.column_stack([np.full(d.sum(), -length / 2), s[d] * width, t[d] * height])
    cy_, sy = math.cos(yaw), math.sin(yaw)
    xy = local[:, :2] @ np.array([[cy_, sy], [-sy, cy_]])
    pts = np.column_stack([xy[:, 0] + cx, xy[:, 1] + cy, local[:, 2]])
    return noisy(rng, pts)


def cylinder_points(rng, cx, cy, radius, height, n=6000):
    k = rng.uniform(size=n) < radius / (radius + 2 * height)     # top disc vs side
    r = np.where(k, radius * np.sqrt(rng.uniform(size=n)), radius)
    a = rng.uniform(0, 2 * math.pi, n)
    z = np.where(k, height, rng.uniform(0, height, n))
    pts = np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a), z])
    return noisy(rng, pts)


def ring_points(rng, cx, cy, outer, inner, height, bottom, n=8000):
    """A cup: outer wall, rim annulus, inner wall and the inside floor."""
    parts = rng.choice(4, size=n, p=[0.35, 0.1, 0.35, 0.2])
    a = rng.uniform(0, 2 * math.pi, n)
    r = np.select([parts == 0, parts == 1, parts == 2],
                  [np.full(n, outer), np.sqrt(rng.uniform(inner ** 2, outer ** 2, n)), np.full(n, inner)],
                  inner * np.sqrt(rng.uniform(size=n)))
    z = np.select([parts == 0, parts == 1, parts == 2],
                  [rng.uniform(0, height, n), np.full(n, height), rng.uniform(bottom, height, n)],
                  np.full(n, bottom))
    pts = np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a), z])
    return noisy(rng, pts)


def yaw_diff_deg(a: float, b: float) -> float:
    return abs(math.degrees(wrap_yaw(a - b)))


@pytest.mark.parametrize("box_yaw_deg", [0.0, 30.0, 75.0, -45.0, 120.0])
def test_a_box_is_closed_on_across_its_narrow_side(box_yaw_deg):
    """A 4 × 12 cm box whose long side points at ``box_yaw``: the fingers' pads lie along
    the long side, so the closing axis (the plan's yaw) is box_yaw + 90°, and the width 4 cm."""
    rng = np.random.default_rng(int(box_yaw_deg) + 100)
    yaw = math.radians(box_yaw_deg)
    pts = box_points(rng, 0.4, 0.05, 0.12, 0.04, 0.05, yaw)
    sweep = min_width_sweep(pts, np.zeros((0, 3)), GRIPPER, SETTINGS)
    assert sweep.verdict == "ok"
    best = sweep.candidates[0]
    assert yaw_diff_deg(best.yaw, yaw + math.pi / 2) <= 5.0 + 1e-6
    assert best.width == pytest.approx(0.04, abs=WIDTH_TOL)
    assert best.opening == pytest.approx(best.width + SETTINGS.width_margin)
    assert math.hypot(best.x - 0.4, best.y - 0.05) < 0.005     # centred on the box
    # the long way round is 12 cm: too wide for a 7.4 cm gripper
    along = int(round(wrap_yaw(yaw) / math.radians(5.0))) % 36
    assert sweep.widths[along] > 0.1


def test_the_sweep_steps_36_yaws_over_half_a_turn():
    rng = np.random.default_rng(1)
    sweep = min_width_sweep(box_points(rng, 0.4, 0.0, 0.12, 0.04, 0.05, 0.0), np.zeros((0, 3)), GRIPPER, SETTINGS)
    assert len(sweep.yaws) == len(sweep.widths) == 36
    steps = np.diff(np.sort(np.degrees(sweep.yaws)))
    assert steps == pytest.approx(np.full(35, 5.0))
    assert all(-math.pi / 2 <= y < math.pi / 2 for y in sweep.yaws)


@pytest.mark.parametrize("seed", [2, 3])
def test_a_6cm_cylinder_is_6cm_wide_at_every_yaw(seed):
    rng = np.random.default_rng(seed)
    pts = cylinder_points(rng, 0.38, -0.04, 0.03, 0.10)
    sweep = min_width_sweep(pts, np.zeros((0, 3)), GRIPPER, SETTINGS)
    assert sweep.verdict == "ok"
    widths = np.array(sweep.widths)
    assert widths == pytest.approx(np.full(36, 0.06), abs=WIDTH_TOL)
    best = sweep.candidates[0]
    assert best.width == pytest.approx(0.06, abs=WIDTH_TOL)
    assert math.hypot(best.x - 0.38, best.y + 0.04) < 0.005


def test_a_one_sided_view_does_not_shift_the_band_off_the_object():
    """Only the top and the near half of the wall are seen (as from a camera at −x): the
    points' mean moves towards the camera, but the width stays the diameter."""
    rng = np.random.default_rng(4)
    pts = cylinder_points(rng, 0.4, 0.0, 0.03, 0.10, n=9000)
    seen = pts[(pts[:, 2] > 0.099) | (pts[:, 0] < 0.4)]
    sweep = min_width_sweep(seen, np.zeros((0, 3)), GRIPPER, SETTINGS)
    assert np.nanmin(sweep.widths) == pytest.approx(0.06, abs=0.004)
    assert math.hypot(sweep.candidates[0].x - 0.4, sweep.candidates[0].y) < 0.006


def test_a_shell_seen_from_the_side_is_not_called_too_narrow():
    """A tall cylinder seen from −x with its top out of view: only the near half of its wall
    (a 1–2 cm deep shell along x). Along the view its extent is a lower bound, since the far
    end lies on a wall facing the camera; across the view it is the diameter."""
    rng = np.random.default_rng(11)
    pts = cylinder_points(rng, 0.4, 0.0, 0.028, 0.15, n=9000)
    shell = pts[(pts[:, 0] < 0.4) & (pts[:, 2] < 0.149)]
    up = np.zeros(shell.shape[0])                       # wall normals are horizontal
    blind = min_width_sweep(shell, np.zeros((0, 3)), GRIPPER, SETTINGS)
    assert blind.verdict == "too_narrow"
    sweep = min_width_sweep(shell, np.zeros((0, 3)), GRIPPER, SETTINGS, up=up, view=(1.0, 0.0))
    assert sweep.verdict == "ok"
    best = sweep.candidates[0]
    assert yaw_diff_deg(best.yaw, math.pi / 2) <= 10.0 + 1e-6   # closing across the view
    assert best.width == pytest.approx(0.056, abs=WIDTH_TOL)
    assert not all(sweep.seen) and sweep.seen[18]        # yaw 90° (index 18) was trusted
    # a top seen edge-on proves nothing either: the same with the top's points but top_seen False
    top = np.column_stack([shell[:, :2], np.full(shell.shape[0], 0.15)])
    edge_on = min_width_sweep(top, np.zeros((0, 3)), GRIPPER, SETTINGS, up=np.ones(top.shape[0]),
                              view=(1.0, 0.0), top_seen=False)
    assert edge_on.verdict == "ok" and yaw_diff_deg(edge_on.candidates[0].yaw, math.pi / 2) <= 10.0 + 1e-6


def test_neighbouring_points_steer_the_yaw_to_clearance():
    """A 5 cm cylinder fits at every yaw; a wall of points 1.5 cm beyond its +x side would
    be under a finger closing along x, so the plan closes along y and is clear."""
    rng = np.random.default_rng(5)
    pts = cylinder_points(rng, 0.4, 0.0, 0.025, 0.08)
    wall = np.column_stack([np.full(800, 0.44), rng.uniform(-0.04, 0.04, 800), rng.uniform(0.01, 0.08, 800)])
    free = min_width_sweep(pts, np.zeros((0, 3)), GRIPPER, SETTINGS).candidates[0]
    sweep = min_width_sweep(pts, wall, GRIPPER, SETTINGS)
    best = sweep.candidates[0]
    assert best.clearance > 0.0
    assert yaw_diff_deg(best.yaw, math.pi / 2) <= 30.0
    along_x = [c for c in sweep.candidates if yaw_diff_deg(c.yaw, 0.0) <= 10.0]
    assert all(c.clearance < 0 for c in along_x)
    assert free.clearance == SETTINGS.clearance_cap


def test_alternatives_are_ranked_and_spread_apart():
    rng = np.random.default_rng(6)
    sweep = min_width_sweep(cylinder_points(rng, 0.4, 0.0, 0.028, 0.08), np.zeros((0, 3)), GRIPPER, SETTINGS)
    cands = sweep.candidates
    assert 2 <= len(cands) <= SETTINGS.max_alternatives + 1
    assert [c.cost for c in cands] == sorted(c.cost for c in cands)
    for i, a in enumerate(cands):
        for b in cands[i + 1:]:
            assert yaw_diff_deg(a.yaw, b.yaw) >= SETTINGS.alternative_separation_deg - 1e-9
    same = [GraspCandidate(0.4, 0.0, 0.0, 0.04, 0.05, 0.03, 0.0),
            GraspCandidate(0.4, 0.0, math.radians(10), 0.04, 0.05, 0.03, 0.001),
            GraspCandidate(0.4, 0.0, math.radians(40), 0.05, 0.06, 0.03, 0.01)]
    assert [round(math.degrees(c.yaw)) for c in rank(same, 20.0, 4)] == [0, 40]


def test_too_wide_and_too_narrow_verdicts():
    rng = np.random.default_rng(7)
    wide = min_width_sweep(box_points(rng, 0.4, 0.0, 0.10, 0.10, 0.06, 0.3), np.zeros((0, 3)), GRIPPER, SETTINGS)
    assert wide.verdict == "too_wide" and not wide.candidates
    assert wide.min_width > GRIPPER.aperture[1] - SETTINGS.width_margin
    stick = min_width_sweep(box_points(rng, 0.4, 0.0, 0.14, 0.02, 0.03, 1.0), np.zeros((0, 3)), GRIPPER, SETTINGS)
    assert stick.verdict == "too_narrow"
    assert stick.min_width == pytest.approx(0.02, abs=0.003)
    assert min_width_sweep(np.zeros((2, 3)), np.zeros((0, 3)), GRIPPER, SETTINGS).verdict == "no_points"


def test_a_9cm_ring_gets_a_rim_grasp_on_the_side_facing_the_arm():
    rng = np.random.default_rng(8)
    cup = ring_points(rng, 0.42, 0.06, 0.045, 0.040, 0.09, 0.01)
    sweep = min_width_sweep(cup, np.zeros((0, 3)), GRIPPER, SETTINGS)
    assert sweep.verdict == "too_wide"                  # 9 cm at every yaw
    assert sweep.min_width == pytest.approx(0.09, abs=0.004)
    shape = object_shape(cup, FLOOR)
    rim = find_rim(cup, shape.top, SETTINGS)
    assert rim is not None
    assert rim.centre == pytest.approx((0.42, 0.06), abs=0.003)
    assert rim.radius == pytest.approx(0.0425, abs=0.003)
    assert rim.z == pytest.approx(0.09, abs=0.003)
    assert rim.floor_z == pytest.approx(0.01, abs=0.004)
    toward = (0.06, 0.0)                                 # the arm's waist
    cands = rim_candidates(rim, cup, np.zeros((0, 3)), GRIPPER, SETTINGS, toward)
    best = cands[0]
    facing = math.atan2(toward[1] - 0.06, toward[0] - 0.42)
    on_rim = (0.42 + 0.0425 * math.cos(facing), 0.06 + 0.0425 * math.sin(facing))
    assert math.hypot(best.x - on_rim[0], best.y - on_rim[1]) < 0.01
    assert yaw_diff_deg(best.yaw, facing) <= 10.0       # closing radially, across the wall
    assert GRIPPER.aperture[0] <= best.opening <= GRIPPER.aperture[1]
    assert best.width == pytest.approx(0.005, abs=0.004)


def test_a_solid_wide_box_has_no_rim():
    rng = np.random.default_rng(9)
    box = box_points(rng, 0.4, 0.0, 0.10, 0.10, 0.06, 0.0)
    assert find_rim(box, object_shape(box, FLOOR).top, SETTINGS) is None


def test_shape_footprint_and_pad_height():
    rng = np.random.default_rng(10)
    pts = box_points(rng, 0.4, 0.05, 0.12, 0.04, 0.05, math.radians(30))
    shape = object_shape(pts, FLOOR)
    assert shape.top == pytest.approx(0.05, abs=0.004)
    assert shape.height == pytest.approx(shape.top)
    assert shape.centroid[:2] == pytest.approx((0.4, 0.05), abs=0.01)
    fp = footprint(pts, math.radians(120))
    assert (fp.across, fp.along) == pytest.approx((0.04, 0.12), abs=0.006)
    assert (fp.x, fp.y) == pytest.approx((0.4, 0.05), abs=0.003)
    half = GRIPPER.finger_length / 2
    # a low object: the finger tips stop plane_clearance above the support
    assert pad_height(0.035, 0.0, GRIPPER, SETTINGS) == pytest.approx(SETTINGS.plane_clearance + half)
    # a tall one: the palm stops palm_clearance above the top
    z = pad_height(0.20, 0.0, GRIPPER, SETTINGS)
    assert z + half + GRIPPER.finger_offset == pytest.approx(0.20 + SETTINGS.palm_clearance)
    assert pad_height(0.46, 0.40, GRIPPER, SETTINGS) - half >= 0.40 + SETTINGS.plane_clearance


def test_a_width_just_under_the_closed_gripper_is_grasped_fully_closed_when_the_view_is_known():
    """A 3.2 cm cylinder (a banana's measured width from a slant; the gripper closes to 3.0 cm,
    so the old rule's 3.3 cm refused it) is grasped with the fingers closing fully; a 2 cm one
    is still too narrow, and so is the 3.2 cm one when the view is unknown."""
    rng = np.random.default_rng(21)
    closed = GRIPPER.aperture[0]
    for radius, verdict in ((0.016, "ok"), (0.010, "too_narrow")):
        pts = cylinder_points(rng, 0.4, 0.0, radius, 0.03, n=6000)
        up = np.where(pts[:, 2] > 0.029, 1.0, 0.0)
        sweep = min_width_sweep(pts, np.zeros((0, 3)), GRIPPER, SETTINGS, up=up, view=(1.0, 0.0))
        assert sweep.verdict == verdict, (radius, sweep.min_width)
        if verdict == "ok":
            assert sweep.candidates[0].width == pytest.approx(closed + SETTINGS.min_squeeze)
    blind = min_width_sweep(cylinder_points(rng, 0.4, 0.0, 0.016, 0.03, n=6000), np.zeros((0, 3)),
                            GRIPPER, SETTINGS)
    assert blind.verdict == "too_narrow"
