"""An object partly hidden behind something nearer the camera is neither too narrow nor too wide.

The case that found it: in random world seed 2 the robot stopped 0.30 m short
of a banana lying across its view, and its own stowed arm, across the bottom
of the image, hid the banana's lower half. The planner measured the visible
1.9 cm sliver of a 3.8 cm girth and refused the banana as too narrow for the
3 cm gripper — and at other yaws took the arm itself, close to the camera and
rich in points, for the object (a 1.6 cm "object" 0.13 m from the base). Here:
the occluder test on depth, the sweep's distrust of a cut extent, the cluster
choice preferring what stands on the support, and the whole plan on an
analytic frame with a floating block in front of a lying box.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fetchd.description import DEFAULT
from fetchd.manipulation.cloud import OCCLUSION_GAP, behind_occluder
from fetchd.manipulation.cluster import pick_cluster
from fetchd.manipulation.params import GraspSettings
from fetchd.manipulation.plan import GraspRejected, RejectCause, plan_grasp
from fetchd.manipulation.sweep import min_width_sweep
from fetchd.testing.grasp_scenes import Cuboid, look_at, object_box, render

GRIPPER = DEFAULT.arm.gripper
SETTINGS = GraspSettings()


def test_pixels_beside_a_nearer_surface_are_behind_an_occluder():
    """A step from 0.6 m to 0.35 m in the image: the far side's pixels within reach of it are
    behind; a smooth ramp (a limb, a grazing floor) and unknown depth are not occluders."""
    depth = np.full((10, 12), 0.60)
    depth[7:, :] = 0.35                                  # the arm across the bottom rows
    depth[:, 0] = np.nan                                 # a column without depth
    depth[:3, 4:8] = 0.60 + np.linspace(0, 0.9 * OCCLUSION_GAP, 4)[None, :]   # a steep but smooth ramp
    behind = behind_occluder(depth, 2)
    assert behind[5:7, 1:].all()                         # two rows above the step
    assert not behind[:5].any() and not behind[7:].any()  # not the occluder, not the rest
    assert not behind[:, 0].any()


def sliver(rng, cut_x):
    """The top of a lying tube of 3.8 cm girth along y at x = 0.40, seen from −x, whose near
    side (x < cut_x) is hidden: points on its upper surface up to the far limb a camera 50°
    above sees (normal 53° from vertical), with surface-up cosines."""
    n = 4000
    a = rng.uniform(-math.pi / 2, math.radians(53.0), n)   # angle from vertical, towards +x
    y = rng.uniform(-0.06, 0.06, n)
    r = 0.019
    pts = np.column_stack([0.40 + r * np.sin(a), y, r + r * np.cos(a)])
    keep = pts[:, 0] >= cut_x
    return pts[keep], np.cos(a[keep])


def test_a_sliver_cut_by_an_occluder_is_not_too_narrow():
    """Without the occluder flags the 1.6 cm sliver is refused as too narrow (what the planner
    said of the banana); with them, the yaws across it end on the cut and the sweep says
    ``hidden`` (look from elsewhere)."""
    rng = np.random.default_rng(5)
    pts, up = sliver(rng, 0.3995)
    blind = min_width_sweep(pts, np.zeros((0, 3)), GRIPPER, SETTINGS, up=up, view=(1.0, 0.0))
    assert blind.verdict == "too_narrow" and blind.min_width < 0.025
    behind = pts[:, 0] < 0.402                           # the rows beside the occluder's edge
    sweep = min_width_sweep(pts, np.zeros((0, 3)), GRIPPER, SETTINGS, up=up, view=(1.0, 0.0),
                            behind=behind)
    assert sweep.verdict == "hidden"
    assert not any(sweep.seen[:4]) and not any(sweep.seen[-3:])   # within 15° of the view: cut


def test_a_wide_trusted_extent_is_not_too_wide_when_the_narrow_way_was_cut():
    """Along the tube's length the extent (12 cm) is trusted; across it, cut by the occluder,
    the width is a lower bound that would fit: ``hidden``, not ``too_wide``."""
    rng = np.random.default_rng(6)
    pts, up = sliver(rng, 0.3995)
    # flag the cut rows except at the tube's two ends, so the yaw along the length stays trusted
    behind = (pts[:, 0] < 0.402) & (np.abs(pts[:, 1]) < 0.05)
    sweep = min_width_sweep(pts, np.zeros((0, 3)), GRIPPER, SETTINGS, up=up, view=(1.0, 0.0),
                            behind=behind)
    assert sweep.seen[18]                                # the length (yaw 90°) was trusted ...
    assert sweep.verdict == "hidden"                     # ... but the narrow way was cut


def test_a_cluster_standing_on_the_support_is_preferred_to_a_floating_one():
    """A floating slab near the ray with more in-box points (the arm, close to the camera)
    against the object standing on the floor, both within eps of the ray."""
    rng = np.random.default_rng(2)
    obj = np.column_stack([rng.uniform(0.38, 0.42, 300), rng.uniform(-0.02, 0.02, 300),
                           rng.uniform(0.01, 0.04, 300)])
    arm = np.column_stack([rng.uniform(0.13, 0.20, 900), rng.uniform(-0.045, 0.045, 900),
                           rng.uniform(0.19, 0.24, 900)])
    pts = np.concatenate([obj, arm])
    labels = np.r_[np.ones(300, dtype=np.int64), np.zeros(900, dtype=np.int64)]
    origin = np.array([-0.066, 0.0, 0.518])
    aim = np.array([0.40, 0.0, 0.045])                  # the ray grazes the object's top ...
    direction = (aim - origin) / np.linalg.norm(aim - origin)
    in_box = np.ones(pts.shape[0], dtype=bool)          # ... and the arm fills the box's bottom
    assert pick_cluster(pts, labels, origin, direction, in_box) == 0            # blind: the arm
    assert pick_cluster(pts, labels, origin, direction, in_box, heights=pts[:, 2]) == 1
    # with nothing standing, the floating cluster is still a candidate (no support seen under it)
    assert pick_cluster(arm, np.zeros(900, dtype=np.int64), origin, direction, in_box[:900],
                        heights=arm[:, 2]) == 0


def occluded_scene(edge_x):
    """A 3.8 × 3.8 cm box 14 cm long lying across the view at x = 0.40, and a floating block
    (the stowed arm: 7 × 9 × 4 cm, 20 cm up) whose far edge is at ``edge_x``."""
    objects = [Cuboid(0.40, 0.0, 0.0, 0.14, 0.038, 0.038, math.pi / 2),
               Cuboid(edge_x - 0.035, 0.0, 0.20, 0.07, 0.09, 0.04)]
    frame, labels = render(objects, look_at((0.40, 0.0, 0.02)), noise=0.002, seed=1)
    return frame, object_box(labels, 0)


@pytest.mark.parametrize("edge_x", [0.200, 0.212])
def test_an_object_half_hidden_behind_the_arm_is_looked_at_again(edge_x):
    """The block hides the box's near side and the near edge of its top (at 0.212 all but a
    1 cm strip of it): before, the plan said too narrow (1.1 cm, final) or, at 0.200, planned a
    pinch on a 3.3 cm width centred 5 mm off; now it is ``no_points`` (look from elsewhere),
    saying why."""
    frame, box = occluded_scene(edge_x)
    with pytest.raises(GraspRejected) as err:
        plan_grasp(frame, box)
    assert err.value.cause is RejectCause.NO_POINTS
    assert "hidden" in err.value.reason


def test_an_object_the_block_does_not_hide_is_still_planned():
    frame, box = occluded_scene(0.185)
    plan = plan_grasp(frame, box)
    assert plan.kind == "pinch"
    assert plan.width == pytest.approx(0.038, abs=0.005)
    assert math.hypot(plan.x - 0.40, plan.y) < 0.01


def test_the_simulators_banana_behind_the_stowed_arm():
    """The seed-2 view in pybullet (320×240): a banana 0.30 m straight ahead lying across the
    view, its lower half behind the robot's stowed arm. Before: too narrow (1.9 cm; at 75° the
    arm itself, 1.6 cm); now: look from elsewhere. From 0.35 m, clear of the arm, it is pinched
    across its 3.8 cm girth."""
    pytest.importorskip("pybullet")
    import pybullet as p

    from fetchd.sim_driver.camera import SimCamera
    from fetchd.sim_driver.engine import Simulation
    from fetchd.sim_driver.head import SimHead
    from fetchd.sim_driver.params import SimParams
    from fetchd.sim_driver.world_spec import ObjectSpec, WorldSpec, walls
    from fetchd.testing.grasp_scenes import head_angles

    spec = WorldSpec("lab", 0, (6.0, 6.0), ((0.0, 0.0, 6.0, 6.0),), (), (walls((6.0, 6.0), []),),
                     (ObjectSpec("banana_1", "banana", 3.30, 3.0, 0.0, 0.0),), (), (), (3.0, 3.0, 0.0))
    sim = Simulation(SimParams.with_overrides(camera_width=320, camera_height=240), spec)
    outcomes = {}
    try:
        head, camera = SimHead(sim, sim.clock), SimCamera(sim, sim.clock)
        camera.keep_segmentation = True
        head.open()
        camera.open()
        uid = sim.world.objects["banana_1"][0]
        z0 = p.getBasePositionAndOrientation(uid, physicsClientId=sim.cid)[0][2]
        for distance, yaw_deg in ((0.30, 90), (0.30, 75), (0.35, 90)):
            p.resetBasePositionAndOrientation(uid, (3.0 + distance, 3.0, z0),
                                              p.getQuaternionFromEuler((0, 0, math.radians(yaw_deg))),
                                              physicsClientId=sim.cid)
            head.set_target(*head_angles((distance, 0.0, 0.03)), sim.clock.now() + 2.0)
            sim.clock.sleep_until(sim.clock.now() + 1.0)
            frame = camera.read(1.0)
            v, u = np.nonzero(camera.segmentation(frame.seq) == uid)
            try:
                outcomes[distance, yaw_deg] = plan_grasp(frame, (u.min() - 0.5, v.min() - 0.5,
                                                                 u.max() + 0.5, v.max() + 0.5))
            except GraspRejected as exc:
                outcomes[distance, yaw_deg] = exc
    finally:
        sim.close()
    for key in ((0.30, 90), (0.30, 75)):
        assert isinstance(outcomes[key], GraspRejected), key
        assert outcomes[key].cause is RejectCause.NO_POINTS and "hidden" in outcomes[key].reason
    clear = outcomes[0.35, 90]
    assert not isinstance(clear, GraspRejected), clear
    assert clear.kind == "pinch" and 0.030 <= clear.width <= 0.045
    assert math.hypot(clear.x - 0.35, clear.y) < 0.03


def test_a_sliver_mostly_behind_an_occluder_is_hidden_even_where_its_ends_are_not():
    """Seen past the robot's own arm, a banana showed a sliver with a third of it just behind the
    arm but neither end of the extent on the cut, and the sweep called it too narrow (1.9 cm).
    A sliver that much hidden proves nothing about its girth: hidden (look again)."""
    from fetchd.manipulation.sweep import OCCLUDED_SHARE

    rng = np.random.default_rng(5)
    pts, up = sliver(rng, 0.3995)
    blind = min_width_sweep(pts, np.zeros((0, 3)), GRIPPER, SETTINGS, up=up, view=(1.0, 0.0))
    assert blind.verdict == "too_narrow"
    # the middle of the sliver, clear of both ends, borders the occluder
    lo, hi = np.percentile(pts[:, 0], [20, 80])
    middle = (pts[:, 0] > lo + 0.001) & (pts[:, 0] < hi - 0.001)
    assert middle.mean() > OCCLUDED_SHARE
    sweep = min_width_sweep(pts, np.zeros((0, 3)), GRIPPER, SETTINGS, up=up, view=(1.0, 0.0), behind=middle)
    assert sweep.verdict == "hidden"
    few = middle & (rng.uniform(size=len(pts)) < 0.2)
    assert min_width_sweep(pts, np.zeros((0, 3)), GRIPPER, SETTINGS, up=up, view=(1.0, 0.0),
                           behind=few).verdict == "too_narrow"
