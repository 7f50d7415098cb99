"""PLAN_GRASP: a confirmed detection and its RGB-D frame → a top-down grasp, or a typed refusal.

The stages, each its own module: crop and back-project (:mod:`.cloud`), fit
the support (:mod:`.plane`), keep the object's cluster (:mod:`.cluster`),
measure it and sweep the closing yaw (:mod:`.sweep`), fall back to the rim for
a hollow object wider than the gripper (:mod:`.rim`), and check the point is
in the arm's workspace (:mod:`.reach`). Pure: no driver, clock or thread; the
same frame and settings always give the same plan (the RANSAC RNG is seeded).

Why refusals are typed: what happens next depends on why — ``out_of_reach``
means move the base and plan again, ``too_wide``/``too_narrow``/``too_low``
mean this gripper cannot take the object from the top (tell the user),
``no_points`` means look again (closer, another angle; also when the object is
partly hidden behind something nearer the camera, such as the robot's own
arm). The caller branches on :class:`RejectCause`, never on the reason's words. The checks run in that
order of permanence: what the object is (no points, too low, too wide or
narrow) before where the robot stands (out of reach), so a base move is only
asked for an object the gripper can take.
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..description import DEFAULT, RobotDescription
from ..drivers.types import RGBDFrame
from ..errors import FetchdError
from .cloud import BoxCloud, box_cloud
from .cluster import segment_object
from .params import GraspSettings
from .plane import Plane, fit_plane
from .reach import Workspace
from .rim import find_rim, rim_candidates
from .sweep import Footprint, GraspCandidate, ObjectShape, footprint, min_width_sweep, object_shape, pad_height


class RejectCause(str, enum.Enum):
    """Why no grasp was planned (the contract; the reason's words are for people)."""

    NO_POINTS = "no_points"        #: too little depth in the box, no support, or nothing standing on it
    TOO_LOW = "too_low"            #: the object rises less than ``min_height`` above its support
    TOO_WIDE = "too_wide"          #: wider than the opening at every yaw and no rim to take
    TOO_NARROW = "too_narrow"      #: thinner than the closed gripper (plus a squeeze) across some yaw
    OUT_OF_REACH = "out_of_reach"  #: outside the top-down workspace: reposition the base, plan again


class GraspRejected(FetchdError):
    """No plan: ``cause`` (a :class:`RejectCause`) and ``reason`` in words."""

    def __init__(self, cause: RejectCause, reason: str) -> None:
        super().__init__(f"{cause.value}: {reason}")
        self.cause = cause
        self.reason = reason


@dataclass(frozen=True)
class Timing:
    """Seconds spent per stage (``perf_counter``; for benchmarks and logs, never compared)."""

    cloud: float = 0.0
    plane: float = 0.0
    cluster: float = 0.0
    sweep: float = 0.0

    @property
    def total(self) -> float:
        return self.cloud + self.plane + self.cluster + self.sweep

    def to_dict(self) -> dict:
        return {"cloud_ms": self.cloud * 1e3, "plane_ms": self.plane * 1e3, "cluster_ms": self.cluster * 1e3,
                "sweep_ms": self.sweep * 1e3, "total_ms": self.total * 1e3}


@dataclass(frozen=True)
class GraspPlan:
    """A top-down grasp in ``base_link``.

    ``x, y, z`` is the finger pads' centre (the tool point of
    :func:`fetchd.description.grasp_pose`); ``yaw`` the closing axis's direction
    (as :mod:`.ik` takes it), in [−π/2, π/2); ``opening`` the aperture to open
    to before the descent; ``width`` the object's (or, for a rim grasp, the
    wall's) extent between the pads; ``kind`` ``"pinch"`` or ``"rim"``;
    ``top`` the object's top z; ``support`` the fitted plane; ``alternatives``
    the next-best grasps for a re-grasp, best first (each with its own x, y,
    yaw and opening, at the same z); ``clearance`` from the nearest neighbour
    to a finger (capped at ``clearance_cap``); ``timing`` is not part of
    equality.
    """

    x: float
    y: float
    z: float
    yaw: float
    opening: float
    width: float
    kind: str
    top: float
    support: Plane
    alternatives: tuple[GraspCandidate, ...]
    clearance: float
    shape: ObjectShape
    footprint: Footprint
    points: int
    timing: Timing = field(default=Timing(), compare=False)

    @property
    def point(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.z)

    def to_dict(self) -> dict:
        return {"kind": self.kind, "x": self.x, "y": self.y, "z": self.z, "yaw": self.yaw,
                "opening": self.opening, "width": self.width, "top": self.top, "clearance": self.clearance,
                "support": self.support.to_dict(), "points": self.points,
                "alternatives": [a.to_dict() for a in self.alternatives], "timing": self.timing.to_dict()}


#: a box core rising this far (m) above the support, with nothing clearing the threshold, is a flat object
FLAT_MIN_RISE = 0.003
#: a higher level surface replaces the support if it has this share of its inliers ...
HIGHER_SUPPORT_SHARE = 0.2
#: ... among the points this many plane thresholds above it (at most MAX_CLIMBS times, each
#: fit capped at CLIMB_ITERATIONS: a support with that share is found in a few dozen), and
#: no more than CLIMB_BELOW of the box's core lies below it by a threshold
CLIMB_THRESHOLDS = 3.0
MAX_CLIMBS = 2
CLIMB_ITERATIONS = 200
CLIMB_BELOW = 0.02
#: a top the camera looks down on by less than this (degrees) is seen edge-on
MIN_TOP_VIEW_DEG = 5.0
#: points whose local surface normal is further than 45° from vertical are not support candidates
LEVEL_COS = math.cos(math.radians(45.0))
#: the margin (outside the detection box) must hold this many points to fit the support on it alone
MIN_MARGIN_POINTS = 300


def support_points(cloud: BoxCloud) -> np.ndarray:
    """The points the support is fitted on: the level ones in the margin (see :func:`fit_support`),
    or the level ones anywhere when the margin is too small to hold a support (a box at the
    image's edge)."""
    level = np.ones(len(cloud), dtype=bool) if cloud.up is None else ~(cloud.up < LEVEL_COS)
    margin = ~cloud.in_box
    return cloud.points[(margin if margin.sum() >= MIN_MARGIN_POINTS else True) & level]


def fit_support(cloud: BoxCloud, settings: GraspSettings) -> Plane:
    """The support plane, fitted on the margin round the detection box when it holds enough points.

    Why the margin: the box hugs the object, so what lies just outside it is
    what the object stands on (and whatever stands beside it), while inside
    it a large object's own top face can outnumber the floor. Only points on
    roughly level surfaces take part (local normal within 45° of vertical,
    :func:`~.cloud.surface_up`): seen from the robot, a table's front face
    below the object can outnumber its grazing top. The box's core must lie on
    or above the plane (:func:`fit_plane`'s ``keep_above``).

    Why it climbs: an object near a table's edge has the floor below the edge
    in its margin, and the floor may hold more points than the table top. So
    after the best plane, the level points clearly above it are fitted again,
    and a horizontal plane there that the object still stands on, with at
    least ``HIGHER_SUPPORT_SHARE`` of the first one's inliers, is the support
    instead — the highest such surface under the object. "Under" is strict
    here (hardly any of the box's core below it by even a threshold), so a
    neighbour's top beside a taller object does not pass for its support.
    """
    core = cloud.points[cloud.in_core]
    pts = support_points(cloud)

    def fit(points, cap):
        return fit_plane(points, threshold=settings.plane_threshold, confidence=settings.plane_confidence,
                         max_iterations=cap, max_tilt_deg=settings.plane_max_tilt_deg,
                         min_inliers=settings.plane_min_inliers, keep_above=core, seed=settings.seed)

    plane = fit(pts, settings.plane_max_iterations)
    if plane is None:
        raise GraspRejected(RejectCause.NO_POINTS, f"no plane under the object among {len(cloud)} points")
    if not plane.horizontal:
        raise GraspRejected(RejectCause.NO_POINTS, f"no horizontal support: the best plane is "
                            f"{plane.tilt_deg:.0f}° from level (limit {settings.plane_max_tilt_deg:g}°)")
    for _ in range(MAX_CLIMBS):
        need = max(settings.plane_min_inliers, HIGHER_SUPPORT_SHARE * plane.inliers)
        pts = pts[plane.distance(pts) > CLIMB_THRESHOLDS * settings.plane_threshold]
        if pts.shape[0] < need:
            break
        higher = fit(pts, CLIMB_ITERATIONS)
        if higher is None or not higher.under_object or higher.inliers < need:
            break
        if core.shape[0] and np.mean(higher.distance(core) < -settings.plane_threshold) > CLIMB_BELOW:
            break                       # the object reaches below it: a neighbour's top, not a support
        plane = higher
    return plane


def _too_flat(cloud: BoxCloud, plane: Plane, settings: GraspSettings) -> None:
    """Raise ``too_low`` when nothing clears the plane threshold but the box's core visibly rises
    above the support (a phone lying flat), rather than calling it ``no_points``."""
    core = cloud.points[cloud.in_core]
    if core.shape[0] < settings.cluster_min_points:
        return
    rise = float(np.percentile(plane.distance(core), 90.0))
    if rise > max(3.0 * plane.rmse, FLAT_MIN_RISE):
        raise GraspRejected(RejectCause.TOO_LOW, f"the object rises about {rise * 100:.1f} cm above its "
                            f"support; a top-down grasp needs {settings.min_height * 100:.1f} cm")


def _candidates(cloud: BoxCloud, seg, shape: ObjectShape, ws: Workspace, gripper,
                settings: GraspSettings) -> tuple[str, float, tuple[GraspCandidate, ...]]:
    """``(kind, z, ranked candidates)``: a pinch from the min-width sweep, else a rim grasp."""
    z = pad_height(shape.top, shape.support_z, gripper, settings)
    tip = z - gripper.finger_length / 2
    obj, nb = seg.object_points, seg.neighbour_points
    between = obj[:, 2] >= tip
    view = np.asarray(shape.centroid[:2]) - cloud.ray_origin[:2]
    depression = math.atan2(cloud.ray_origin[2] - shape.top, float(np.linalg.norm(view)))
    sweep = min_width_sweep(obj[between], nb[nb[:, 2] >= tip], gripper, settings,
                            up=None if seg.object_up is None else seg.object_up[between], view=view,
                            top_seen=depression >= math.radians(MIN_TOP_VIEW_DEG),
                            behind=None if seg.object_behind is None else seg.object_behind[between])
    closed, opened = gripper.aperture
    if sweep.verdict == "ok":
        return "pinch", z, sweep.candidates
    if sweep.verdict == "no_points":
        raise GraspRejected(RejectCause.NO_POINTS, f"too few object points between the fingers' height "
                            f"({tip:.3f} m) and the top ({shape.top:.3f} m)")
    if sweep.verdict == "hidden":
        raise GraspRejected(RejectCause.NO_POINTS, "the object is partly hidden behind something nearer the "
                            "camera: across every closing direction its edge is where the view was cut, "
                            "so its width is unknown; look from elsewhere")
    if sweep.verdict == "too_narrow":
        raise GraspRejected(RejectCause.TOO_NARROW, f"the object is {sweep.min_width * 100:.1f} cm across at "
                            f"its narrowest; the gripper closes to {closed * 100:.1f} cm")
    rim = find_rim(obj, shape.top, settings)
    if rim is None:
        raise GraspRejected(RejectCause.TOO_WIDE, f"the object is {sweep.min_width * 100:.1f} cm across at "
                            f"its narrowest and has no rim; the gripper opens "
                            f"{opened * 100:.1f} cm (less a {settings.width_margin * 100:.1f} cm margin)")
    floor_z = max(shape.support_z, rim.floor_z) if np.isfinite(rim.floor_z) else shape.support_z
    candidates = rim_candidates(rim, obj, nb, gripper, settings, ws.waist_xy)
    if not candidates:
        raise GraspRejected(RejectCause.TOO_WIDE, f"the object is {sweep.min_width * 100:.1f} cm across "
                            "and too little of its rim was seen to grasp it")
    return "rim", pad_height(shape.top, floor_z, gripper, settings), candidates


def plan_grasp(frame: RGBDFrame, box, description: RobotDescription = DEFAULT,
               settings: GraspSettings = GraspSettings()) -> GraspPlan:
    """Plan a top-down grasp of the object in ``box`` (x1, y1, x2, y2 px) of ``frame``.

    Raises :class:`GraspRejected` with its cause when there is none, and
    ``ValueError`` for a malformed box.
    """
    t0 = time.perf_counter()
    cloud = box_cloud(frame, box, margin=settings.box_margin, max_points=settings.max_points)
    return plan_from_cloud(cloud, description, settings, _cloud_time=time.perf_counter() - t0)


def plan_from_cloud(cloud: BoxCloud, description: RobotDescription = DEFAULT,
                    settings: GraspSettings = GraspSettings(), *, support: Plane | None = None,
                    _cloud_time: float = 0.0) -> GraspPlan:
    """:func:`plan_grasp` from an already cropped cloud; ``support`` skips the plane fit
    (a benchmark's peer brings its own)."""
    gripper = description.arm.gripper
    if len(cloud) < settings.plane_min_inliers + settings.cluster_min_points:
        raise GraspRejected(RejectCause.NO_POINTS, f"{len(cloud)} points with depth in the box; need at least "
                            f"{settings.plane_min_inliers + settings.cluster_min_points}")
    t1 = time.perf_counter()
    plane = fit_support(cloud, settings) if support is None else support
    t2 = time.perf_counter()
    seg = segment_object(cloud, plane, threshold=settings.plane_threshold, eps=settings.cluster_eps,
                         min_points=settings.cluster_min_points)
    t3 = time.perf_counter()
    if seg.empty:
        _too_flat(cloud, plane, settings)
        raise GraspRejected(RejectCause.NO_POINTS, f"nothing stands on the support plane in the box "
                            f"({len(cloud)} points, {plane.inliers} on the plane)")
    shape = object_shape(seg.object_points, plane)
    if shape.height < settings.min_height:
        raise GraspRejected(RejectCause.TOO_LOW, f"the object rises {shape.height * 100:.1f} cm above its "
                            f"support; a top-down grasp needs {settings.min_height * 100:.1f} cm")
    ws = Workspace.from_description(description, margin=settings.reach_margin,
                                    body_clearance=settings.body_clearance)
    kind, z, candidates = _candidates(cloud, seg, shape, ws, gripper, settings)
    t4 = time.perf_counter()
    reachable = [c for c in candidates if ws.why_not(c.x, c.y, z) is None]
    if not reachable:
        raise GraspRejected(RejectCause.OUT_OF_REACH, ws.why_not(candidates[0].x, candidates[0].y, z))
    best = reachable[0]
    return GraspPlan(x=best.x, y=best.y, z=z, yaw=best.yaw, opening=best.opening, width=best.width, kind=kind,
                     top=shape.top, support=plane, alternatives=tuple(reachable[1:]), clearance=best.clearance,
                     shape=shape, footprint=footprint(seg.object_points, best.yaw), points=len(cloud),
                     timing=Timing(_cloud_time, t2 - t1, t3 - t2, t4 - t3))
