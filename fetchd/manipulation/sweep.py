"""The object's shape and the min-width sweep: at which yaw the fingers close across it.

Why a sweep and not a fitted box: a banana, a bottle seen from above, a toy
— no model fits them all, but the question a parallel gripper asks is simple:
*how wide is the object between my fingers if I close along this direction?*
For each of ``yaw_steps`` yaws over 180° (a parallel gripper is symmetric),
the points inside a band as wide as the finger pads, along the closing axis
through the middle of the object's extent along the fingers, are projected
onto that axis; their extent (less the outermost 1 % at each end, against
stray pixels and noise) is the width the fingers meet. The narrowest width
that fits — wider than the closed gripper plus a squeeze, narrower than
its opening minus a margin — is the grasp; yaws whose fingers would land on a
neighbour's points rank last, and more free space beside the fingers buys up
to ``clearance_gain × clearance_cap`` of width (5 mm by default), so between
near-equal widths the one with room around it wins.

The object is measured from above on a 2 mm grid (:func:`top_view`), which
bounds the sweep's cost whatever the object's size in the image.

Only the points the fingers can meet count: a top-down grasp descends until
the palm is just above the object's top, or the finger tips just above the
support, whichever comes first (:func:`pad_height`), and only points above the
tips are between the fingers — so a bottle is measured at its shoulders, where
the fingers close, not at its body, which they cannot reach.

A camera sees one side of an object: along the viewing direction the far
side may be hidden, and the extent there is only a lower bound — a tall bottle
seen from the side looks like a 1 cm shell. A yaw whose far end lies on a wall
facing the camera, rather than on the edge of a top seen from above, is
therefore not trusted (:func:`_far_side_seen`). Nor is a yaw whose either end
lies just behind an occluder, something nearer the camera beside it in the image
(:func:`_end_behind`): a banana half hidden behind the robot's own arm showed a
1.9 cm sliver of its 3.8 cm girth. And with the view known, each yaw's extent
is completed by symmetry about the object's crest (:func:`_mirror_about_crest`):
from a camera barely above a lying banana, the far flank beyond the grazing
line of sight is hidden even where the surface there faces up. What remains
unsolved: an object wider below than at its top (a bottle's shoulders under its
cap) seen from above hides its far shoulder under the cap's edge, which *is*
trusted.

Conventions (those of :mod:`.ik`): ``yaw`` is the direction of the closing
axis (the line through the finger pads) in ``base_link``, counter-clockwise
from +x, in [−π/2, π/2); ``z`` is the finger pads' centre (the tool point).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..description.model import Gripper
from .params import GraspSettings
from .plane import Plane

#: points ignored at each end of an extent (stray pixels at an edge) ...
TRIM = 2
#: ... or this fraction of them, if more (depth noise spreads an edge)
TRIM_FRACTION = 0.01
#: a yaw needs at least this many points in its band to be measured
MIN_BAND_POINTS = 2 * TRIM + 3
#: the sweep measures the object on a top-view grid of this cell (m): widths to about a millimetre
OBJECT_CELL = 0.002
#: neighbours are checked for finger clearance on this coarser grid (m)
NEIGHBOUR_CELL = 0.005
#: a closing axis pointing away from the camera by more than this (sine of 10°) has a far end
FAR_SIDE_SIN = math.sin(math.radians(10.0))
#: the far end's points are those within this (m) of the extent's end
FAR_EDGE = 0.004
#: a far end on a surface whose normal is more than ~66° from vertical is on a wall; a round
#: object's far limb seen from 50° above (normal 40° above horizontal, cos 0.64) is not
WALL_COS = 0.4
#: an extent end whose points are this share behind an occluder (:func:`~.cloud.behind_occluder`)
#: is only a lower bound
BEHIND_SHARE = 0.25
#: an object with this share of its top-view cells just behind an occluder is never called too
#: narrow: a banana 60 % hidden behind the robot's own arm showed a 1.9 cm sliver across the view
OCCLUDED_SHARE = 0.2
#: the object's top is this percentile of its heights (a stray pixel is not the top)
TOP_PERCENTILE = 98.0
#: two candidates within this distance (m) and the separation in yaw are the same grasp
SAME_PLACE = 0.03


def wrap_yaw(a):
    """A closing-axis direction (float or array) folded into [−π/2, π/2): yaw and yaw + π are
    one grasp."""
    return (a + math.pi / 2) % math.pi - math.pi / 2


def _cell_index(xy: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Each point's top-view cell (an index into the occupied cells, in a fixed order) and the
    cells' point counts."""
    ij = np.floor(xy / cell).astype(np.int64)
    ij -= ij.min(axis=0)
    key = ij[:, 0] * (int(ij[:, 1].max()) + 1) + ij[:, 1]
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    return inverse.reshape(-1), counts


def top_view_max(xy: np.ndarray, cell: float, values: np.ndarray) -> np.ndarray:
    """The largest of ``values`` per cell of :func:`top_view` (same cells, same order): the top
    of each column of the object, where a mean would mix a round side's upper and lower
    surfaces seen through one column."""
    if xy.shape[0] == 0:
        return np.zeros(0)
    inverse, counts = _cell_index(xy, cell)
    out = np.full(counts.size, -np.inf)
    np.maximum.at(out, inverse, np.asarray(values, dtype=np.float64))
    return out


def top_view(xy: np.ndarray, cell: float, values: np.ndarray | None = None):
    """The mean (x, y) of the points in each occupied ``cell``-sized square: the object seen
    from above, at a fixed resolution however many pixels it covers (a close object's 10k
    points become a few hundred cells, each within half a cell of its points).

    With ``values`` (one per point, NaN allowed), also returns their mean per cell.
    """
    if xy.shape[0] == 0:
        empty = xy.reshape(0, 2)
        return empty if values is None else (empty, np.zeros(0))
    inverse, counts = _cell_index(xy, cell)
    sums = np.stack([np.bincount(inverse, weights=xy[:, 0]), np.bincount(inverse, weights=xy[:, 1])], axis=1)
    cells = sums / counts[:, None]
    if values is None:
        return cells
    known = np.isfinite(values)
    n_known = np.bincount(inverse, weights=known.astype(np.float64), minlength=counts.size)
    total = np.bincount(inverse, weights=np.where(known, values, 0.0), minlength=counts.size)
    with np.errstate(invalid="ignore", divide="ignore"):
        return cells, np.where(n_known > 0, total / n_known, np.nan)


@dataclass(frozen=True)
class ObjectShape:
    """Where the object is and how tall: ``centroid`` (x, y, z), ``top`` (z of its top),
    ``support_z`` (the support plane's z under the centroid), ``height`` (top above it),
    ``points`` (how many)."""

    centroid: tuple[float, float, float]
    top: float
    support_z: float
    height: float
    points: int


def object_shape(points, plane: Plane) -> ObjectShape:
    pts = np.asarray(points, dtype=np.float64)
    c = pts.mean(axis=0)
    top = float(np.percentile(pts[:, 2], TOP_PERCENTILE))
    support = plane.height_at(float(c[0]), float(c[1]))
    return ObjectShape((float(c[0]), float(c[1]), float(c[2])), top, support, top - support, int(pts.shape[0]))


@dataclass(frozen=True)
class Footprint:
    """The object's extent seen from above at a yaw: ``across`` the closing axis's direction
    (the fingers' width) and ``along`` the perpendicular, centred on (x, y)."""

    x: float
    y: float
    yaw: float
    across: float
    along: float


def footprint(points, yaw: float) -> Footprint:
    """The axis-aligned extent of all the object's points (x, y) in the frame of ``yaw``."""
    xy = np.asarray(points, dtype=np.float64)[:, :2]
    a = np.array([math.cos(yaw), math.sin(yaw)])
    f = np.array([-a[1], a[0]])
    pa, pf = xy @ a, xy @ f
    ma, mf = (pa.max() + pa.min()) / 2, (pf.max() + pf.min()) / 2
    centre = ma * a + mf * f
    return Footprint(float(centre[0]), float(centre[1]), yaw, float(pa.max() - pa.min()),
                     float(pf.max() - pf.min()))


def pad_height(top: float, floor_z: float, gripper: Gripper, settings: GraspSettings) -> float:
    """z of the finger pads' centre for a top-down grasp of an object whose top is at ``top``.

    As deep as the palm allows (palm ``palm_clearance`` above the top), but the
    finger tips never below ``floor_z + plane_clearance`` (the support, or a
    cup's inside floor for a rim grasp).
    """
    half = gripper.finger_length / 2
    deepest = top + settings.palm_clearance - gripper.finger_offset - half
    return max(deepest, floor_z + settings.plane_clearance + half)


@dataclass(frozen=True)
class GraspCandidate:
    """One way to close on the object: the fingers' midpoint (x, y), ``yaw``, the object's
    ``width`` between the pads, the ``opening`` to open to, ``clearance`` from the nearest
    neighbouring point to a finger's outside (capped; negative: a finger lands on it) and the
    ranking ``cost`` (lower is better)."""

    x: float
    y: float
    yaw: float
    width: float
    opening: float
    clearance: float
    cost: float

    def to_dict(self) -> dict:
        return {"x": self.x, "y": self.y, "yaw": self.yaw, "width": self.width,
                "opening": self.opening, "clearance": self.clearance}


def finger_clearance(neighbours_xy: np.ndarray, centres: np.ndarray, yaws: np.ndarray,
                     openings: np.ndarray, gripper: Gripper, cap: float) -> np.ndarray:
    """Per candidate: the smallest gap between a neighbour point and either finger's outside.

    A neighbour counts when it lies beside the pads' width (plus one finger
    thickness of slop) along the finger axis; a point between the fingers
    counts as negative too (the grasp would take it). ``cap`` when none is
    near.
    """
    k = yaws.size
    if neighbours_xy.shape[0] == 0 or k == 0:
        return np.full(k, cap)
    a = np.stack([np.cos(yaws), np.sin(yaws)], axis=1)
    f = np.stack([-a[:, 1], a[:, 0]], axis=1)
    q = neighbours_xy[:, None, :] - centres[None, :, :]              # L×K×2
    t = np.abs(np.einsum("lkj,kj->lk", q, a))
    side = np.abs(np.einsum("lkj,kj->lk", q, f)) <= gripper.finger_height / 2 + gripper.finger_thickness
    gap = t - (openings / 2 + gripper.finger_thickness)[None, :]
    gap = np.where(side, gap, np.inf).min(axis=0)
    return np.minimum(gap, cap)


def rank(candidates: list[GraspCandidate], separation_deg: float, limit: int) -> tuple[GraspCandidate, ...]:
    """The best candidate, then up to ``limit`` alternatives each unlike every one kept before
    (yaw at least ``separation_deg`` apart, or the midpoint ``SAME_PLACE`` away)."""
    sep = math.radians(separation_deg)
    kept: list[GraspCandidate] = []
    for c in sorted(candidates, key=lambda c: c.cost):
        if len(kept) > limit:
            break
        if all(abs(wrap_yaw(c.yaw - k.yaw)) >= sep or math.hypot(c.x - k.x, c.y - k.y) >= SAME_PLACE
               for k in kept):
            kept.append(c)
    return tuple(kept)


@dataclass(frozen=True)
class Sweep:
    """The sweep's result: ``verdict`` is ``ok`` (``candidates`` ranked, best first, spread out
    for re-grasps), ``too_wide``, ``too_narrow``, ``no_points`` or ``hidden`` (every yaw's
    extent ends behind an occluder: look from elsewhere); ``yaws`` and ``widths``
    per step (NaN where the band held too few points) for pictures and reasons."""

    verdict: str
    candidates: tuple[GraspCandidate, ...]
    yaws: tuple[float, ...]
    widths: tuple[float, ...]
    seen: tuple[bool, ...] = ()

    @property
    def min_width(self) -> float:
        """The narrowest width among the yaws whose far side was seen (all, if none was)."""
        trusted = [w for w, ok in zip(self.widths, self.seen or (True,) * len(self.widths))
                   if ok and math.isfinite(w)]
        w = trusted or [x for x in self.widths if math.isfinite(x)]
        return min(w) if w else math.nan


#: a middle band holding less than this share of the fullest shifted band is moved to it
SPARSE_BAND = 0.6
#: a narrowest width down to this much below the closed gripper is taken as the measurement's
#: error, not the object's: the fingers close fully on it (m)
NARROW_TOLERANCE = 0.008


def _extent(values: np.ndarray, mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per column of ``values`` (M×K): the min and max of the entries where ``mask``, ignoring
    the most extreme ``TRIM`` points, or ``TRIM_FRACTION`` of a typical column's, at each end
    (a partition, not a sort: O(M))."""
    count = values.shape[0] if mask is None else int(np.median(mask.sum(axis=0)))
    k = min(max(TRIM, int(count * TRIM_FRACTION)), values.shape[0] - 1)
    low = values if mask is None else np.where(mask, values, np.inf)
    high = -values if mask is None else np.where(mask, -values, np.inf)
    lo = np.partition(low, k, axis=0)[k]
    hi = -np.partition(high, k, axis=0)[k]
    return lo, hi


def _far_side_seen(pa, band, lo, hi, a, up, view, top_seen: bool = True) -> np.ndarray:
    """Per yaw: True unless the end of the extent away from the camera lies on a wall.

    The camera sees the near side of an object. Where the closing axis points
    away from it (more than ``FAR_SIDE_SIN``), the far end of the measured extent
    is trustworthy only if it lies on a surface facing up enough (the edge of a
    top seen from above, a round object's far limb: normal within ~66° of
    vertical, ``WALL_COS``); on a near-vertical wall facing the camera (a tall
    bottle seen from the side), the object goes on behind it unseen and the
    width there is only a lower bound. A top seen edge-on (``top_seen`` False: the camera
    barely above it) proves nothing either: only the sides are trusted then.
    """
    k = a.shape[0]
    if up is None or view is None:
        return np.ones(k, dtype=bool)
    along = a @ view                                                 # K: > 0: + end is far
    far_end = np.where(along > 0, hi, lo)
    near_far = band & (np.abs(pa - far_end[None, :]) <= FAR_EDGE) & np.isfinite(up)[:, None]
    n = near_far.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        level = (near_far * np.nan_to_num(up)[:, None]).sum(axis=0) / n
    return (np.abs(along) <= FAR_SIDE_SIN) | (top_seen & ((n == 0) | (level >= WALL_COS)))


def _end_behind(pa, band, lo, hi, behind) -> np.ndarray:
    """Per yaw: True when either end of the extent lies behind an occluder.

    ``behind`` (M, per top-view cell) is the share of the cell's points that a
    nearer surface borders in the image, on a surface that is not a wall (see
    :func:`min_width_sweep`). An end whose points (within ``FAR_EDGE`` of it, in
    the band) are ``BEHIND_SHARE`` or more of that kind is where the view was
    cut, not where the object ends — on the near side as much as on the far
    one, so both ends are checked.
    """
    k = pa.shape[1]
    if behind is None:
        return np.zeros(k, dtype=bool)
    b = np.nan_to_num(behind)[:, None]
    out = np.zeros(k, dtype=bool)
    for end in (lo, hi):
        at = band & (np.abs(pa - end[None, :]) <= FAR_EDGE)
        n = at.sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            share = (at * b).sum(axis=0) / n
        out |= (n > 0) & (share >= BEHIND_SHARE)
    return out


#: the band's top profile: cells within this (m) of its highest, but no more than TOP_SHARE of the
#: band's rise above the finger tips, trace the object's crest
TOP_DEPTH = 0.006
TOP_SHARE = 0.5
#: a profile needs this many cells, and its parabola this fall (m) over them, to place the crest
#: at the vertex
MIN_TOP_CELLS = 5
MIN_CREST_DROP = 0.003
#: a mirrored end this little (m) past the seen one is the crest's noise, not a hidden side
MIRROR_MIN = 0.004


def _crest(pa, band, z) -> np.ndarray:
    """Per yaw: where along the closing axis the object's top is highest in the band.

    A lying round object's top (a banana's, a can's) is its middle: a parabola
    fitted to the top of its profile, ``z`` against the position along the
    axis, peaks there even when only the near part of the crest is seen (the
    camera low beside it). A flat top has no peak: its crest is the middle of
    its highest cells. NaN where the band holds no heights.
    """
    k = pa.shape[1]
    out = np.full(k, np.nan)
    if z is None:
        return out
    known = np.isfinite(z)
    for j in range(k):
        m = band[:, j] & known
        if m.sum() < MIN_TOP_CELLS:
            continue
        s, h = pa[m, j], z[m]
        hi, lo = float(h.max()), float(h.min())
        top = h >= hi - min(TOP_DEPTH, TOP_SHARE * (hi - lo))
        st, ht = s[top], h[top]
        out[j] = float(np.mean(st))
        if st.size >= MIN_TOP_CELLS and np.ptp(st) > 0:
            d = st - out[j]
            a2, a1, _ = np.polyfit(d, ht, 2)
            if a2 < 0:
                vertex = float(np.clip(-a1 / (2 * a2), d.min(), d.max()))
                drop = -a2 * float(np.max((d - vertex) ** 2))
                # a real crest: the parabola falls by most of the top's height range and by more
                # than noise; a flat top's noise fits a shallow one whose vertex means nothing
                if drop >= max(MIN_CREST_DROP, 0.5 * float(np.ptp(ht))):
                    out[j] += vertex
    return out


def _mirror_about_crest(lo, hi, crest) -> tuple[np.ndarray, np.ndarray]:
    """Per yaw: the extent widened to be symmetric about the crest (each end at least as far
    from it as the other).

    Why: from a camera low beside a round object, the limb where the line of
    sight grazes the surface hides everything behind it — 10° above a lying
    banana the far side shows a sixth of its half-girth, and the extent across
    it came out 1.8 cm of its 3.7 — yet the surface there faces up enough to
    pass for a seen edge. And "far" is not only along the view: a banana lying
    20° off the line of sight hides its far flank from a closing axis straight
    across the view (2.0 cm measured). Household objects are near-symmetric
    about their crest, so the side the camera sees, mirrored about the crest,
    bounds the side it does not where the mirror reaches ``MIRROR_MIN`` past it
    (symmetry completion, as in Bohg et al., "Mind the gap", ICRA 2011). It only
    ever widens an extent, so a seen side reaching past the mirror is kept, and
    a symmetric object seen whole is unchanged.
    """
    ok = np.isfinite(crest)
    c = np.where(ok, crest, 0.0)
    low, high = 2 * c - hi, 2 * c - lo                              # each end mirrored about the crest
    return (np.where(ok & (low < lo - MIRROR_MIN), low, lo),
            np.where(ok & (high > hi + MIRROR_MIN), high, hi))


def min_width_sweep(points, neighbours, gripper: Gripper, settings: GraspSettings, *,
                    up=None, view=None, top_seen: bool = True, behind=None) -> Sweep:
    """Sweep ``yaw_steps`` closing directions across the object.

    For each yaw the band runs along the closing axis through the middle of the
    object's extent along the fingers (not through the points' mean, which a
    one-sided view pulls towards the camera), and the grasp point is the middle
    of the in-band extent.

    ``points`` are the object's (K×3, those between the fingers), ``neighbours``
    everything else standing on the support (L×3) that a finger could hit.
    ``up`` (K, optional) is each point's surface-normal cosine with vertical
    (:func:`~.cloud.surface_up`) and ``view`` the camera's horizontal viewing
    direction (x, y) at the object: with both, yaws whose far side was not seen
    (:func:`_far_side_seen`) neither make a grasp nor a ``too_narrow`` verdict;
    ``top_seen`` False says the camera saw the object's top edge-on. ``behind``
    (K bool, optional: :attr:`~.cloud.BoxCloud.behind`) marks points an occluder
    borders in the image; a yaw whose extent ends on them is not trusted either
    (:func:`_end_behind`) — unless they lie on a wall (normal within ``WALL_COS``
    of horizontal, when ``up`` is given): a box's front face whose foot is hidden
    still bounds the box, where the upper half of a round object (a banana's
    girth) goes on outwards below the cut.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    cell_up = None
    if up is not None and view is not None:
        xy, cell_up = top_view(pts[:, :2], OBJECT_CELL, np.asarray(up, dtype=np.float64))
        view = np.asarray(view, dtype=np.float64) / (np.linalg.norm(view) or 1.0)
    else:
        xy = top_view(pts[:, :2], OBJECT_CELL)
    cell_behind, occluded = None, 0.0
    if behind is not None:
        cut_points = np.asarray(behind, dtype=bool)
        _, cell_occluded = top_view(pts[:, :2], OBJECT_CELL, cut_points.astype(np.float64))
        occluded = float(np.nanmean(cell_occluded)) if cell_occluded.size else 0.0
        if up is not None:
            cut_points = cut_points & ~(np.asarray(up, dtype=np.float64) < WALL_COS)
        _, cell_behind = top_view(pts[:, :2], OBJECT_CELL, cut_points.astype(np.float64))
    nb = top_view(np.asarray(neighbours, dtype=np.float64).reshape(-1, 3)[:, :2], NEIGHBOUR_CELL)
    steps = int(settings.yaw_steps)
    yaws = np.arange(steps) * (math.pi / steps)
    if xy.shape[0] < MIN_BAND_POINTS:
        return Sweep("no_points", (), tuple(wrap_yaw(yaws).tolist()), (math.nan,) * steps)
    c = xy.mean(axis=0)
    a = np.stack([np.cos(yaws), np.sin(yaws)], axis=1)
    f = np.stack([-a[:, 1], a[:, 0]], axis=1)
    q = xy - c
    pa, pf = q @ a.T, q @ f.T                                        # M×K
    # the band runs through the middle of the object's extent along the fingers, per yaw
    # (the mean is pulled towards the camera, which sees one side of the object)
    f_lo, f_hi = _extent(pf)
    half = gripper.finger_height / 2
    f_mid = (f_lo + f_hi) / 2
    # a curved object (a banana's crescent) may have little of itself at the middle of its extent:
    # where the middle band holds less than SPARSE_BAND of the fullest band a finger's height or two
    # either side, slide it there (a box or a cylinder, full in the middle, is measured as before)
    shifts = np.array([0.0, -1.0, 1.0, -2.0, 2.0]) * half
    counts = np.stack([(np.abs(pf - (f_mid + d)) <= half).sum(axis=0) for d in shifts])
    best = np.argmax(counts, axis=0)
    sparse = counts[0] < SPARSE_BAND * counts[best, np.arange(counts.shape[1])]
    f_mid = f_mid + np.where(sparse, shifts[best], 0.0)
    band = np.abs(pf - f_mid) <= half
    lo, hi = _extent(pa, band)
    seen_lo, seen_hi = lo, hi
    if view is not None:                   # a one-sided view: complete the hidden side by symmetry
        crest = _crest(pa, band, top_view_max(pts[:, :2], OBJECT_CELL, pts[:, 2]))
        lo, hi = _mirror_about_crest(lo, hi, crest)
    measured = band.sum(axis=0) >= MIN_BAND_POINTS
    width = np.where(measured, hi - lo, np.nan)
    yaw_out = tuple(wrap_yaw(yaws).tolist())
    if not measured.any():
        return Sweep("no_points", (), yaw_out, tuple(width.tolist()))
    cut = measured & _end_behind(pa, band, seen_lo, seen_hi, cell_behind)   # a lower bound: cut by an occluder
    seen = _far_side_seen(pa, band, seen_lo, seen_hi, a, cell_up, view, top_seen) & measured & ~cut
    if not seen.any():                                             # nothing trusted: use what there is
        seen = measured & ~cut
    out = (yaw_out, tuple(width.tolist()), tuple(bool(x) for x in seen))
    if not seen.any():
        # every extent ends where something nearer cut the view: the object was not seen whole,
        # and a sliver of it is neither a grasp nor proof that it is too narrow
        return Sweep("hidden", (), *out)
    closed, opened = gripper.aperture
    narrowest = float(np.nanmin(np.where(seen, width, np.nan)))
    # with the view known (far sides checked), a narrowest width within NARROW_TOLERANCE of the
    # closed gripper is the measurement's error on a rounded object (a banana seen at a slant
    # measured 3.2 cm of its 3.7): the fingers close fully on it, and the verification tells a
    # grasp that held from one that slipped. Blind, a shallow shell could be a wide object.
    tolerance = NARROW_TOLERANCE if cell_up is not None else -settings.min_squeeze
    if narrowest < closed - tolerance:
        if occluded >= OCCLUDED_SHARE:
            # much of the object lies just behind something nearer: what is seen of it is a
            # sliver, and a sliver proves nothing about its girth (look again, from elsewhere)
            return Sweep("hidden", (), *out)
        return Sweep("too_narrow", (), *out)
    width = np.where(seen, np.maximum(width, closed + settings.min_squeeze), width)
    fits = seen & (width + settings.width_margin <= opened)
    if not fits.any():
        # a width cut by an occluder is a lower bound: one that would fit may hide the narrow way
        hidden = (cut & (width + settings.width_margin <= opened)).any()
        return Sweep("hidden" if hidden else "too_wide", (), *out)
    idx = np.flatnonzero(fits)
    mids = c[None, :] + ((lo[idx] + hi[idx]) / 2)[:, None] * a[idx] + f_mid[idx, None] * f[idx]
    openings = width[idx] + settings.width_margin
    clear = finger_clearance(nb, mids, yaws[idx], openings, gripper, settings.clearance_cap)
    cost = width[idx] - settings.clearance_gain * np.maximum(clear, 0.0) + (clear < 0)
    cands = [GraspCandidate(float(m[0]), float(m[1]), float(wrap_yaw(float(y))), float(w), float(o),
                            float(cl), float(co))
             for m, y, w, o, cl, co in zip(mids, yaws[idx], width[idx], openings, clear, cost)]
    ranked = rank(cands, settings.alternative_separation_deg, settings.max_alternatives)
    return Sweep("ok", ranked, *out)
