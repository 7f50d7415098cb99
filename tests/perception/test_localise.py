"""Localisation with injected camera latency and misregistration, and the target tracker.

Synthetic part:

The scene is synthetic and exact: a robot turning on the spot at 1.5 rad/s
with odometry at 50 Hz, a camera on a mast looking forward, one object (a
camera-facing patch 12 cm across) 3 m away in front of a wall at 6 m. The
frame is captured 200 ms before the newest odometry sample, as a lagging
camera delivers it. The naive approach (newest pose, depth taken as
registered) misplaces the object by a turn of 0.3 rad at 3 m, ~0.9 m; the
buffered one must stay within BOUND.

Simulator part (skipped without pybullet): the same comparison on rendered
frames with the sim's own fault knobs, ``camera_latency_ms`` and
``misregistration_px``, boxes from the sim's ground-truth segmentation.
"""

from __future__ import annotations


import numpy as np
import pytest

from fetchd.drivers.types import Intrinsics, Odometry, Pose2D, RGBDFrame
from fetchd.perception import geometry as g
from fetchd.perception.localise import (LocalisationError, TargetTracker, localise_box,
                                        localise_detection, register_frame)
from fetchd.perception.pose_buffer import PoseBuffer
from fetchd.perception.results import Detection

BOUND = 0.03            # m: the buffered, registered localisation must land this close
NAIVE_AT_LEAST = 0.3    # m: the naive one is worse than this (a stated, checked gap)
INTR = Intrinsics(640, 480, 614.0, 614.0, 319.5, 239.5)
OPTICAL_IN_BASE = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
CAMERA_POSE = np.eye(4)
CAMERA_POSE[:3, :3] = OPTICAL_IN_BASE
CAMERA_POSE[:3, 3] = (0.1, 0.0, 0.55)
OMEGA = 1.5             # rad/s, turning left on the spot
LATENCY = 0.2           # s between capture and the newest pose


def _true_pose(t: float) -> Pose2D:
    return Pose2D(1.0, 2.0, -0.8 + OMEGA * t)


def _buffer(t_end: float) -> PoseBuffer:
    buf = PoseBuffer()
    for i in range(int(round(t_end * 50)) + 1):
        t = i / 50
        buf.add(Odometry(_true_pose(t), 0.0, OMEGA, t))
    return buf


def _render(obj_world: np.ndarray, pose: Pose2D, stamp: float, shift_px: int = 0,
            half_size: float = 0.06) -> tuple[RGBDFrame, tuple[float, float, float, float], np.ndarray]:
    """The frame seen at ``pose``, a detection box around the object, and its true optical point."""
    world_from_cam = g.camera_to_world(CAMERA_POSE, pose)
    p_cam = g.transform_points(g.invert_transform(world_from_cam), obj_world)
    u, v, z = g.project(p_cam, INTR)
    r = half_size * INTR.fx / z
    depth = np.full((INTR.height, INTR.width), 6.0, np.float32)
    uu, vv = np.meshgrid(np.arange(INTR.width), np.arange(INTR.height))
    depth[(np.abs(uu - u) <= r) & (np.abs(vv - v) <= r)] = z
    if shift_px:                                   # the sim's misregistration knob
        moved = np.full_like(depth, np.nan)
        moved[:, shift_px:] = depth[:, :-shift_px]
        depth = moved
    color = np.zeros((INTR.height, INTR.width, 3), np.uint8)
    frame = RGBDFrame(color, depth, INTR, CAMERA_POSE, stamp, seq=1)
    frame.validate()
    pad = 1.25 * r
    return frame, (u - pad, v - pad, u + pad, v + pad), p_cam


def _scene(shift_px: int = 0):
    t_latest = 3.0
    t_capture = t_latest - LATENCY
    pose_c = _true_pose(t_capture)
    # the object lies 3 m straight ahead of the camera at capture, a little to its left
    ahead = g.camera_to_world(CAMERA_POSE, pose_c)
    obj = g.transform_points(ahead, [-0.2, 0.1, 3.0])
    frame, box, _ = _render(obj, pose_c, t_capture, shift_px)
    return frame, box, obj, _buffer(t_latest)


def test_buffered_pose_stays_within_bound_that_latest_pose_exceeds():
    frame, box, obj, buf = _scene()
    good = localise_box(frame, box, buf)
    naive = localise_box(frame, box, buf.latest().pose)
    err_good = np.linalg.norm(np.array(good.world) - obj)
    err_naive = np.linalg.norm(np.array(naive.world) - obj)
    assert err_good < BOUND, err_good
    assert err_naive > NAIVE_AT_LEAST, err_naive
    assert good.base_pose.theta == pytest.approx(_true_pose(frame.stamp).theta)
    assert good.n_valid > 0 and 0.9 < good.confidence <= 1.0


def test_registration_and_latency_together_naive_fails_fetchd_holds():
    shift = 30
    frame, box, obj, buf = _scene(shift_px=shift)
    reg = g.DepthRegistration(g.shifted_depth_intrinsics(INTR, shift))
    tracker = TargetTracker()
    det = Detection("banana", 46, 0.9, *box)
    [tracked] = tracker.observe(frame, [det], buf, registration=reg)
    err_good = np.linalg.norm(np.array(tracked.position) - obj)
    assert err_good < BOUND, err_good
    # naive: newest pose, depth used as if registered
    naive = localise_detection(frame, det, buf.latest().pose)
    assert np.linalg.norm(np.array(naive.world) - obj) > NAIVE_AT_LEAST
    # registration alone matters too: with the right pose but unregistered depth the
    # box core holds only wall (the 25 px patch moved 30 px right), so the object
    # lands on the wall 3 m further away
    unreg = localise_detection(frame, det, buf)
    assert np.linalg.norm(np.array(unreg.world) - obj) > 1.0


def test_stale_frame_is_a_clear_error_not_a_smeared_detection():
    frame, box, _, _ = _scene()
    buf = PoseBuffer(capacity=5)      # 80 ms of odometry: the frame is older than that
    for i in range(5):
        t = 2.92 + i * 0.02
        buf.add(Odometry(_true_pose(t), 0.0, OMEGA, t))
    with pytest.raises(LocalisationError, match="before the oldest odometry"):
        localise_box(frame, box, buf)


def test_no_depth_is_a_clear_error():
    frame, box, _, buf = _scene()
    frame.depth[:] = np.nan
    with pytest.raises(LocalisationError, match="no depth in the core of box"):
        localise_box(frame, box, buf)


def _loc_at(world, stamp, conf=1.0, pose=Pose2D()):
    from fetchd.perception.localise import Localisation
    return Localisation(tuple(world), (0, 0, 0), (0, 0, 0), pose, stamp, 100, 100, 0.0, conf)


def test_a_track_says_where_the_robot_stood_at_its_last_sighting():
    """What a drop compares with where the robot is now, however long ago the tag was seen."""
    tr = TargetTracker(frames=2, window=2.0, gate=0.3)
    det = Detection("tag:0", -1, 0.9, 0, 0, 10, 10)
    tr.update(0.0, [(det, _loc_at((2.0, 1.0, 0.15), 0.0, pose=Pose2D(0.0, 0.0, 0.0)))])
    tr.update(0.5, [(det, _loc_at((2.0, 1.0, 0.15), 0.5, pose=Pose2D(0.4, 0.1, 0.2)))])
    best = tr.best("tag:0")
    assert best.last_stamp == 0.5 and best.seen_from == Pose2D(0.4, 0.1, 0.2)


def test_tracker_confirms_per_object_and_fuses_by_median():
    tr = TargetTracker(frames=2, window=2.0, gate=0.3)
    a, b = np.array([2.0, 1.0, 0.4]), np.array([3.0, 1.0, 0.4])
    det = Detection("banana", 46, 0.8, 0, 0, 10, 10)
    out = tr.update(0.0, [(det, _loc_at(a, 0.0)), (det, _loc_at(b, 0.0))])
    assert len(out) == 2 and not any(t.confirmed for t in out)       # two objects, two tracks
    tr.update(0.5, [(det, _loc_at(a + [0.02, 0, 0], 0.5))])
    tr.update(1.0, [(det, _loc_at(a + [0.25, 0, 0], 1.0))])            # an outlier placement
    [best] = tr.targets("banana", confirmed_only=True)
    assert best.n_observations == 3
    assert best.position == pytest.approx((2.02, 1.0, 0.4))           # median, not mean
    assert tr.best("banana").track_id == best.track_id
    # the unconfirmed second object expires after the window; the confirmed one stays
    tr.update(3.5, [])
    assert [t.track_id for t in tr.targets("banana")] == [best.track_id]
    tr.reset("banana")
    assert tr.targets() == [] and tr.best("banana") is None


def test_tracker_counts_a_frame_once_and_keeps_failures():
    frame, box, _, buf = _scene()
    tr = TargetTracker(frames=2, window=2.0)
    det = Detection("cup", 41, 0.7, *box)
    nowhere = Detection("cup", 41, 0.6, 0.0, 0.0, 4.0, 4.0)
    nan_frame = frame
    nan_frame.depth[0:10, 0:10] = np.nan
    [t1] = tr.observe(nan_frame, [det, nowhere], buf)
    assert not t1.confirmed and len(tr.failures) == 1
    assert "no depth" in str(tr.failures[0][1])
    later = RGBDFrame(frame.color, frame.depth, INTR, CAMERA_POSE, frame.stamp, seq=2)
    [t2] = tr.observe(later, [det], buf)          # same stamp: not a second frame
    assert not t2.confirmed


# ---------------------------------------------------------------- in the simulator

SIM_BOUND = 0.05          # m, in the world plane: the visible surface is ~3 cm before the centre
SIM_NAIVE_AT_LEAST = 0.2  # m: 0.2 s at 1 rad/s turns a point 1.4 m away by ~0.28 m
SIM_SHIFT = 10            # px of depth misregistration at 320 px wide


def test_in_the_simulator_with_latency_and_misregistration_injected():
    """Turning at 1 rad/s past a bottle 1.4 m away, frames 200 ms late and depth 10 px off.

    A reader thread blocks in ``camera.read`` as the daemon's perception worker
    does, while this thread paces the sim at 50 Hz and records odometry; each
    frame is localised as it arrives, against the ground-truth bottle centre in
    the odometry frame.
    """
    pytest.importorskip("pybullet", reason="the simulator needs pybullet (pip install 'fetchd[sim]')")
    import threading

    from fetchd.errors import DriverError
    from fetchd.sim_driver.base import SimBase
    from fetchd.sim_driver.camera import SimCamera
    from fetchd.sim_driver.engine import Simulation
    from fetchd.sim_driver.groundtruth_detector import SimGroundTruthDetector
    from fetchd.sim_driver.head import SimHead
    from fetchd.sim_driver.params import SimParams
    from fetchd.sim_driver.truth import GroundTruth
    from fetchd.sim_driver.world_spec import ObjectSpec, WorldSpec, walls

    size = 6.0
    spec = WorldSpec("lab", 0, (size, size), ((0.0, 0.0, size, size),), (), (walls((size, size), []),),
                     (ObjectSpec("bottle_1", "bottle", 4.3, 3.5, 0.0, 0.0),), (), (), (3.0, 3.0, 0.0))
    params = SimParams.with_overrides(camera_width=320, camera_height=240, camera_rate_hz=10.0,
                                      camera_latency_ms=200.0, misregistration_px=SIM_SHIFT)
    sim = Simulation(params, spec)
    clock = sim.clock
    base, cam, head = SimBase(sim, clock), SimCamera(sim, clock), SimHead(sim, clock)
    stop = threading.Event()
    frames: list[RGBDFrame] = []

    def reader():
        while not stop.is_set():
            try:
                frames.append(cam.read(0.5))
            except DriverError:      # a timeout while the main thread finishes
                continue

    try:
        for dev in (base, cam, head):
            dev.open()
        gt = SimGroundTruthDetector(cam)
        truth = GroundTruth(sim)
        head.set_target(0.0, -0.3, clock.now() + 2.0)
        clock.sleep_until(clock.now() + 1.0)
        bottle = g.transform_points(g.invert_transform(truth.robot_world()), truth.object_center("bottle_1"))
        buf = PoseBuffer()
        buf.add(base.odometry())
        th = threading.Thread(target=reader, daemon=True)
        th.start()
        errors = []
        seen, end = 0, clock.now() + 1.2
        while clock.now() < end:
            base.set_velocity(0.0, 1.0, clock.now() + 0.5)
            clock.sleep_until(clock.now() + 0.02)
            buf.add(base.odometry())
            for frame in frames[seen:]:
                seen += 1
                dets = [d for d in gt.boxes(frame) if d.class_name == "bottle"]
                if not dets:
                    continue
                reg = g.DepthRegistration(g.shifted_depth_intrinsics(frame.intrinsics, SIM_SHIFT))
                good = localise_detection(register_frame(frame, reg), dets[0], buf)
                # naive: the newest pose when the frame arrives (taken at the delivery time
                # itself, so thread timing cannot change the figure), depth as delivered
                naive = localise_detection(frame, dets[0], buf.pose_at(frame.stamp + 0.2))
                errors.append([float(np.linalg.norm(np.array(loc.world)[:2] - bottle[:2]))
                               for loc in (good, naive)])
        stop.set()
        base.stop()
        while th.is_alive():                 # keep time moving until the reader's read returns
            clock.sleep_until(clock.now() + 0.05)
            th.join(timeout=0.001)
    finally:
        stop.set()
        sim.close()
    errs = np.array(errors)
    assert len(errs) >= 4, f"the bottle was localised in only {len(errs)} frames"
    assert errs[:, 0].max() < SIM_BOUND, errs
    assert errs[:, 1].min() > SIM_NAIVE_AT_LEAST, errs
