"""Scan matching: where does a scan fit best in a likelihood field, and can that be trusted?

Why two stages: the refinement (least squares, point to line against the
field's nearest map points) is accurate to millimetres but only finds the
nearest minimum, and the odometry prior can be tens of centimetres and several
degrees off. So a correlative search first finds the best pose on a lattice over
the window (x, y, θ) around the prior — by Cartographer's branch and bound over
``levels`` max-pooled rasters, which finds exactly what scoring every lattice
pose would (:mod:`.correlative`; ``levels = 1`` scores them all, the reference)
— and scipy's Levenberg-Marquardt (MINPACK, :func:`scipy.optimize.leastsq`)
then polishes the winner, reweighted by a Cauchy loss so points on things the
map has not seen yet do not drag it.

Why the checks: a wrong match is worse than none, because the pose graph
believes it. A match is ``ok`` only if its points score well (mean
likelihood), most of them are inliers, the best pose is not on the window's
edge (the true one may lie outside), and it is *constrained*: the information
matrix ``JᵀJ`` of the refinement, per inlier and with heading scaled by the
scan's range, has no small eigenvalue. A single straight wall or a corridor
fixes nothing along itself, and that direction's eigenvalue is ~0. Such a match
is ``partial``: its covariance is "unknown" along the weak direction and
honest across it, so a pose graph can still use what it does fix (the distance
to the wall, the heading).

Why an ambiguity beside the information: the information is the curvature of
the one peak the refinement sits in, and says nothing of a second place in the
window where the scan fits nearly as well (a post further along a row, a slide
along a wall that a far corner barely stops, the first, half-seen views of a
spin in place). The search's score surface does: :attr:`ScanMatch.ambiguity`
is the spread of the lattice poses outside the best's own peak that score
within ``ambiguity_margin`` of it, which the pose graph adds to the match's
covariance. Loop closures keep their stricter thresholds and no ambiguity.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any

import numpy as np
from scipy.optimize import leastsq

from .. import settings
from ..drivers.types import Pose2D, wrap_angle
from . import correlative
from .likelihood import LikelihoodField
from .se2 import require_points, require_pose, transform_points

#: covariance reported for a match that could not be made (no points): effectively unknown
UNKNOWN_VARIANCE = 1e6
#: coarsest angular step the search uses, whatever the scan's range (rad)
MAX_ANGLE_STEP = math.radians(1.0)


@dataclass(frozen=True)
class MatchConfig:
    """The search window and acceptance thresholds of one kind of match (keyframe or loop closure)."""

    search_xy: float
    search_theta: float          # rad
    levels: int                  # branch-and-bound levels; 1: the exhaustive search
    min_points: int
    min_score: float
    inlier_distance: float
    min_inlier_fraction: float
    min_constraint: float
    #: lattice poses scoring within this of the best, outside its own peak, are places the scan fits
    #: as well: their spread about the match is its :attr:`ScanMatch.ambiguity` (0: not computed)
    ambiguity_margin: float = 0.0
    #: lattice steps (cells, headings) each way around the best that are its own peak, whose width the
    #: refinement's information already covers
    ambiguity_peak: int = 2

    def __post_init__(self) -> None:
        if self.search_xy < 0 or self.search_theta < 0:
            raise ValueError(f"search window must be >= 0, got xy {self.search_xy}, theta {self.search_theta}")
        if self.levels < 1 or self.min_points < 3:
            raise ValueError(f"levels must be >= 1 and min_points >= 3, got {self.levels}, {self.min_points}")
        if self.inlier_distance <= 0:
            raise ValueError(f"inlier_distance must be > 0, got {self.inlier_distance}")

    @classmethod
    def of(cls, cfg: Any) -> "MatchConfig":
        """A keyframe match's config from a :class:`MatchConfig`, or the ``[localisation]`` settings
        (a whole config, the section, part of it, or settings already built)."""
        if isinstance(cfg, MatchConfig):
            return cfg
        loc = settings.section({} if cfg is None else cfg, "localisation")
        return cls(loc.search_xy, math.radians(loc.search_theta_deg), loc.search_levels, loc.min_points,
                   loc.min_score, loc.inlier_distance, loc.min_inlier_fraction, loc.min_constraint,
                   loc.ambiguity_margin, loc.ambiguity_peak)

    @classmethod
    def loop(cls, cfg: Any) -> "MatchConfig":
        """A loop closure's config: the wider window and stricter thresholds of the ``loop_`` keys."""
        loc = settings.section(cfg, "localisation")
        return cls(loc.loop_search_xy, math.radians(loc.loop_search_theta_deg), loc.loop_search_levels,
                   loc.min_points, loc.loop_min_score, loc.inlier_distance,
                   loc.loop_min_inlier_fraction, loc.min_constraint)


@dataclass(frozen=True)
class ScanMatch:
    """The result of :func:`match_scan`: the best pose, how good it is, and whether to trust it.

    ``covariance`` is over (x, y, θ) of ``pose`` in the field's frame, with every direction
    the scan does not constrain (information below ``min_constraint``) set to "unknown"
    (a variance of metres² and radians²); ``reason`` says why ``ok`` is False (empty when ok).
    """

    pose: Pose2D
    score: float
    inlier_fraction: float
    ok: bool
    covariance: np.ndarray
    reason: str = ""
    #: every check passed but the degeneracy one: the pose is good along the directions the scan
    #: constrains, and ``covariance`` is huge along the others (a wall fixes nothing along itself),
    #: so a pose graph may still use it as a partial constraint
    partial: bool = False
    #: the spread (3, 3, about ``pose``) of the other lattice poses that score nearly as well: zero when
    #: the scan fits in one place only; a pose graph adds it to ``covariance``
    ambiguity: np.ndarray = dataclass_field(default_factory=lambda: np.zeros((3, 3)))


def match_scan(field: LikelihoodField, points_local: np.ndarray, prior: Pose2D, cfg: Any) -> ScanMatch:
    """Match a scan (points in the robot frame) against ``field`` around ``prior`` (the robot's pose
    in the field's frame as predicted, e.g. by odometry)."""
    mc = MatchConfig.of(cfg)
    require_pose(prior, "prior")
    pts = require_points(points_local, "points_local")
    if len(pts) < mc.min_points:
        return ScanMatch(prior, 0.0, 0.0, False, np.eye(3) * UNKNOWN_VARIANCE,
                         f"too few points: {len(pts)} < min_points {mc.min_points}")
    searched, angle_step, lattice = _search(field, pts, prior, mc)
    pose = _refine(field, pts, searched, mc)
    world = transform_points(pose, pts)
    nearest, _, _ = field.closest(world)
    score = float(field.likelihood_at(world).mean())
    inliers = float(np.mean(np.hypot(*(world - nearest).T) < mc.inlier_distance))
    cov, weakest, direction = _information(field, pts, pose, mc)
    spread = _ambiguity(lattice, prior, pose, field.resolution, mc) if mc.ambiguity_margin > 0 else np.zeros((3, 3))
    reason = ""
    if score < mc.min_score:
        reason = f"weak: score {score:.2f} < min_score {mc.min_score}"
    elif inliers < mc.min_inlier_fraction:
        reason = f"few inliers: {inliers:.2f} < min_inlier_fraction {mc.min_inlier_fraction}"
    elif weakest < mc.min_constraint:
        reason = (f"degenerate: information {weakest:.3f} per inlier < min_constraint {mc.min_constraint} "
                  f"along (x {direction[0]:+.2f}, y {direction[1]:+.2f}, theta {direction[2]:+.2f})")
        return ScanMatch(pose, score, inliers, False, cov, reason, partial=True, ambiguity=spread)
    elif _at_edge(pose, prior, mc, field.resolution, angle_step):
        reason = "at the edge of the search window (the best pose may lie outside it)"
    return ScanMatch(pose, score, inliers, not reason, cov, reason, ambiguity=spread)


# -- the correlative search ---------------------------------------------------------------
def _search(field: LikelihoodField, pts: np.ndarray, prior: Pose2D, mc: MatchConfig) -> tuple[Pose2D, float, tuple]:
    """The best lattice pose, the angular step (rad), and the lattice (:func:`_lattice`).

    The lattice: heading ``prior.theta + a·dθ`` for ``|a·dθ| <= search_theta``, position
    ``prior + (i, j)·resolution`` for ``|i|, |j|·resolution <= search_xy``, each scored by the mean
    likelihood of the scan's points at their nearest cells. ``dθ`` moves the scan's 90th-percentile
    point by one cell. One level: every pose is scored (the exhaustive search, the reference);
    more: branch and bound over that many levels (:mod:`.correlative`), which finds the same pose.
    """
    lattice = _lattice(field, pts, prior, mc)
    _, dth, reach, base, bounds, wp = lattice
    if mc.levels == 1:
        key, _, _ = correlative.exhaustive(bounds, wp, base, reach)
    else:
        key, _, _ = correlative.branch_and_bound(bounds, wp, base, reach)
    return _lattice_pose(key, prior, field.resolution, dth, reach, base.shape[0]), dth, lattice


def _ambiguity(lattice, prior: Pose2D, pose: Pose2D, res: float, mc: MatchConfig) -> np.ndarray:
    """The spread (3, 3) about ``pose`` of the lattice poses that score within ``ambiguity_margin`` of
    the lattice's best, leaving out the best's own peak (``ambiguity_peak`` steps each way), each
    weighted by how far above that line it scores.

    This is the correlative matcher's own covariance estimate (Olson, "Real-time correlative scan
    matching", ICRA 2009; Karto's ComputePositionalCovariance), restricted to what the refinement's
    information cannot see: a second place, or a ridge running out of the peak, where the scan fits
    as well. Replayed against submaps at their true poses, one keyframe match in ten was 4 cm to
    0.35 m or up to 7° off while its information claimed millimetres, and the pose 7° away scored
    within 0.01-0.03 of the true one; a graph that believes such a match walks away from odometry
    that was right.
    """
    max_a, dth, reach, base, bounds, wp = lattice
    scores = correlative.landscape(bounds, wp, base, reach)
    floor = float(scores.max()) - mc.ambiguity_margin
    near = scores >= floor
    ba, bi, bj = np.unravel_index(int(np.argmax(scores)), scores.shape)
    r = mc.ambiguity_peak
    near[max(ba - r, 0):ba + r + 1, max(bi - r, 0):bi + r + 1, max(bj - r, 0):bj + r + 1] = False
    ka, ki, kj = np.nonzero(near)
    if len(ka) == 0:
        return np.zeros((3, 3))
    w = scores[ka, ki, kj] - floor + 1e-9
    d = np.column_stack([prior.x + (ki - reach) * res - pose.x, prior.y + (kj - reach) * res - pose.y,
                         np.angle(np.exp(1j * (prior.theta + (ka - max_a) * dth - pose.theta)))])
    # the second moment over all the near-best poses, the best's own peak counted as one pose at no
    # offset with its weight (the margin): a lone pose just inside the margin counts a little, a ridge
    # of many a lot
    share = w.sum() / (w.sum() + mc.ambiguity_margin)
    return share * ((d * w[:, None]).T @ d / w.sum())


def _lattice(field: LikelihoodField, pts: np.ndarray, prior: Pose2D, mc: MatchConfig):
    """The search lattice of ``pts`` about ``prior``: ``(max_a, dθ, reach, base, bounds, row stride)``.

    ``base`` holds the scan rotated once per heading (the precomputed rotated scans), as flat cell
    indices into ``bounds`` at offset (0, 0). A point off the field is clamped into the zero band
    around it, wide enough that no offset of any level reads past the padded raster.
    """
    res = field.resolution
    reach_m = float(np.percentile(np.hypot(pts[:, 0], pts[:, 1]), 90))
    dth = min(res / max(reach_m, res), MAX_ANGLE_STEP)
    max_a = int(math.floor(mc.search_theta / dth + 1e-9))
    reach = int(math.floor(mc.search_xy / res + 1e-9))
    levels = max(1, min(mc.levels, (2 * reach + 1).bit_length()))     # no node wider than the window
    pad = reach + 2 ** (levels - 1)
    bounds = field.bounds(levels, 2 * pad)
    h, w = field.shape
    wp = w + 4 * pad
    x0, y0 = field.origin
    th = prior.theta + np.arange(-max_a, max_a + 1) * dth
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    px, py = pts[None, :, 0], pts[None, :, 1]
    cols = np.floor((c * px - s * py + (prior.x - x0)) / res).astype(np.int64)
    rows = np.floor((s * px + c * py + (prior.y - y0)) / res).astype(np.int64)
    np.clip(cols, -pad, w + pad - 1, out=cols)
    np.clip(rows, -pad, h + pad - 1, out=rows)
    base = np.ascontiguousarray((rows + 2 * pad) * wp + (cols + 2 * pad))
    return max_a, dth, reach, base, bounds, wp


def _lattice_pose(key: int, prior: Pose2D, res: float, dth: float, reach: int, angles: int) -> Pose2D:
    a, i, j = correlative.unravel(key, reach)
    a -= (angles - 1) // 2
    return Pose2D(prior.x + i * res, prior.y + j * res, wrap_angle(prior.theta + a * dth))


# -- refinement and its information ---------------------------------------------------------
#: weight of the along-the-line residual for a map point on a line (a wall fixes nothing along itself;
#: a little keeps the step bounded without inventing information the degeneracy test would count)
TANGENT_WEIGHT_ON_LINE = 0.05


def _pairs(field: LikelihoodField) -> np.ndarray:
    """Per map point of ``field``: ``(x, y, nx, ny, τ)`` in one row, so a residual evaluation reads each
    scan point's pair with one lookup (``τ``: :data:`TANGENT_WEIGHT_ON_LINE` on a line, else 1)."""
    tau = np.where(field.planar, TANGENT_WEIGHT_ON_LINE, 1.0)
    return np.column_stack([field.points, field.normals, tau])


def _residuals(field: LikelihoodField, pts: np.ndarray, x: np.ndarray,
               pairs: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residuals (2N,) of the scan at pose ``x`` = (x, y, θ), their Jacobian (2N, 3), and whether each
    point's map point lies on a line (N,); ``pairs`` is :func:`_pairs` of the field (made if not given).

    Per point ``q`` with nearest map point ``m``, normal ``n`` and tangent ``t``: ``n·(q - m)``
    (point to line) and ``τ t·(q - m)``, ``τ`` small when ``m`` lies on a line, 1 at corners and
    lone points (point to point). ``m``, ``n`` are held fixed within a cell, as ICP holds its pairs.
    """
    if pairs is None:
        pairs = _pairs(field)
    c, s = math.cos(x[2]), math.sin(x[2])
    px, py = pts[:, 0], pts[:, 1]
    qx = c * px - s * py                                  # the rotated point; dq/dθ = (-qy, qx)
    qy = s * px + c * py
    wx, wy = qx + x[0], qy + x[1]
    idx = field.nearest_index(wx, wy)
    pair = pairs[idx]
    nx, ny, tau = pair[:, 2], pair[:, 3], pair[:, 4]      # tangent: (-ny, nx)
    dx, dy = wx - pair[:, 0], wy - pair[:, 1]
    n = len(pts)
    res = np.empty(2 * n)
    res[:n] = nx * dx + ny * dy
    res[n:] = tau * (nx * dy - ny * dx)
    jac = np.empty((2 * n, 3))
    jac[:n, 0], jac[:n, 1] = nx, ny
    jac[:n, 2] = ny * qx - nx * qy                        # n · dq/dθ
    jac[n:, 0], jac[n:, 1] = -ny * tau, nx * tau
    jac[n:, 2] = tau * (nx * qx + ny * qy)                # τ t · dq/dθ
    return res, jac, tau != 1.0


def _refine(field: LikelihoodField, pts: np.ndarray, start: Pose2D, mc: MatchConfig) -> Pose2D:
    """``start`` polished by least squares, point to line against the field's nearest map points.

    Robust by reweighting: each round fixes Cauchy weights from the residuals where it starts
    (so points on things the map has not seen yet do not drag the pose) and solves the weighted
    problem with MINPACK's Levenberg-Marquardt (``lmder``) through :func:`scipy.optimize.leastsq`
    — the solver ``least_squares(method="lm")`` wraps, without that wrapper's per-call set-up,
    which cost more than the solve here (measured 2.5x the time for the same pose). The search's
    pose is kept when the refinement ends worse or strays past a few cells (it then slid into
    another minimum than the one the search found).

    A solve that strays is first tried again held to ``start`` along the directions the scan
    leaves free there (:func:`_weak_spring`): along a lone wall the points fix nothing and the
    solve slides, and keeping the search's pose then kept the search's heading too, which the
    likelihood score biases. The second keyframe of the first spin in random world 14 (knobs
    off, exact odometry, one wall in view) came out 2.0 degrees short of the turn so: the wall's
    stretch new to the second view scores better pulled towards the end of the first view's.
    Held along the wall, the refinement fixes the heading (to 0.03 degrees there). Replayed on the
    drives of random worlds 1-10 (``bench/localisation_sim.py``), the start-aligned ATE with exact
    odometry went from 0.090 to 0.040 m, no world worse (the localiser had made exact odometry,
    0.003 m, 30 times worse); with the drift knobs on, from 0.086 to 0.097 m (two worlds worse,
    two better, six the same).
    """
    x0 = np.array([start.x, start.y, start.theta])
    pairs = _pairs(field)
    def strayed(v: np.ndarray) -> bool:
        return math.hypot(v[0] - x0[0], v[1] - x0[1]) > 3 * field.resolution

    x = _solve(field, pts, x0, mc, pairs)
    if strayed(x):
        spring = _weak_spring(field, pts, x0, mc, pairs)
        if len(spring):
            x = _solve(field, pts, x0, mc, pairs, spring)
    refined = Pose2D(float(x[0]), float(x[1]), wrap_angle(float(x[2])))
    if strayed(x) or field.score(transform_points(refined, pts)) < field.score(transform_points(start, pts)) - 0.02:
        return start
    return refined


def _solve(field: LikelihoodField, pts: np.ndarray, x0: np.ndarray, mc: MatchConfig, pairs: np.ndarray,
           spring: np.ndarray | None = None) -> np.ndarray:
    """The reweighted Levenberg-Marquardt solve of :func:`_refine` from ``x0``; ``spring`` (k, 3) rows
    add residuals ``spring @ (x - x0)`` that hold it there along those directions."""
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
    spring = np.zeros((0, 3)) if spring is None else spring

    def both(x: np.ndarray):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = _residuals(field, pts, x, pairs)[:2]
        return cache[key]

    def weighted(v: np.ndarray, sw: np.ndarray) -> np.ndarray:
        return np.concatenate((both(v)[0] * sw, spring @ (v - x0)))

    def jacobian(v: np.ndarray, sw: np.ndarray) -> np.ndarray:
        return np.vstack((both(v)[1] * sw[:, None], spring))

    scale = mc.inlier_distance / 2
    x = x0
    for _ in range(REWEIGHTS):
        sw = 1.0 / np.sqrt(1.0 + (both(x)[0] / scale) ** 2)
        # full_output: a solve stopped by maxfev is expected (a handful of steps is enough), not a warning
        x = leastsq(weighted, x, args=(sw,), Dfun=jacobian, full_output=True, maxfev=MAX_EVALUATIONS,
                    xtol=1e-4, ftol=1e-3, gtol=1e-8)[0]
    return x


#: weighted solves of the refinement (the Cauchy weights are refreshed before each)
REWEIGHTS = 2
#: the variance (m², or rad² times the scan's range²) of a direction below min_constraint: unknown
UNCONSTRAINED_VARIANCE = 1.0
#: residual evaluations the refinement may spend (it converges in a handful from the search's pose)
MAX_EVALUATIONS = 6


def _normalised_information(field: LikelihoodField, pts: np.ndarray, x: np.ndarray, mc: MatchConfig,
                            pairs: np.ndarray | None = None):
    """The information at ``x`` in the normalised frame (see :func:`_information`): its eigenvalues
    and eigenvectors (ascending), the normalising matrix, the inliers' weight and the residual
    variance."""
    res, jac, planar = _residuals(field, pts, x, pairs)
    scale = mc.inlier_distance / 2
    w = 1.0 / (1.0 + (res / scale) ** 2)
    w[len(pts):] *= ~planar
    info = (jac * w[:, None]).T @ jac
    n = len(pts)
    weight = float(w[:n].sum())
    dof = max(weight - 3.0, 1.0)
    variance = max(float(np.sum(w * res * res)) / dof, (field.resolution / 20.0) ** 2)
    reach = max(float(np.sqrt(np.average(np.sum(pts * pts, axis=1), weights=w[:n] + 1e-12))),
                field.resolution)
    norm = np.diag([1.0, 1.0, 1.0 / reach])
    weight = max(weight, 1e-9)
    vals, vecs = np.linalg.eigh(norm @ info @ norm / weight)
    return vals, vecs, norm, weight, variance


def _weak_spring(field: LikelihoodField, pts: np.ndarray, x0: np.ndarray, mc: MatchConfig,
                 pairs: np.ndarray) -> np.ndarray:
    """Rows (k, 3) that tie the refinement's position to ``x0`` along the directions its points leave
    unconstrained there (normalised information below ``min_constraint``; their translation part
    only, the heading stays free for what the points say), each as stiff as ``min_constraint``
    worth of points; none where the scan constrains every direction."""
    vals, vecs, _, weight, _ = _normalised_information(field, pts, x0, mc, pairs)
    rows = []
    for k in np.flatnonzero(vals < mc.min_constraint):
        along = vecs[:2, k]
        length = float(np.hypot(*along))
        if length > 1e-6:
            rows.append((along[0] / length, along[1] / length, 0.0))
    return math.sqrt(mc.min_constraint * weight) * np.array(rows).reshape(-1, 3)


def _information(field: LikelihoodField, pts: np.ndarray, pose: Pose2D, mc: MatchConfig):
    """Covariance (3, 3) of ``pose``, the weakest normalised information eigenvalue, and its direction.

    The information is ``Σ wᵢ JᵢᵀJᵢ`` with the Cauchy weights of the refinement, over the
    point-to-line rows and the point-to-point rows of points whose map point is not on a line (the
    small along-a-line rows only steady the refinement: counting them would invent information along
    a wall); the residual variance scales its inverse. Normalised: divided by the inliers' weight (the normal rows'),
    heading scaled by the points' RMS range, so the figure reads "fraction of a point's worth of
    constraint" (0.5 each way for a clean corner, ~0 along a lone wall).
    """
    vals, vecs, norm, weight, variance = _normalised_information(
        field, pts, np.array([pose.x, pose.y, pose.theta]), mc)
    # invert in the normalised frame, a direction below min_constraint counted as unconstrained
    spread = np.where(vals >= mc.min_constraint, variance / (weight * np.maximum(vals, 1e-12)),
                      UNCONSTRAINED_VARIANCE)
    cov_n = (vecs * spread) @ vecs.T
    cov = norm @ cov_n @ norm
    return 0.5 * (cov + cov.T), float(vals[0]), vecs[:, 0]


def _at_edge(pose: Pose2D, prior: Pose2D, mc: MatchConfig, res: float, dth: float) -> bool:
    dx, dy = abs(pose.x - prior.x), abs(pose.y - prior.y)
    dt = abs(wrap_angle(pose.theta - prior.theta))
    xy_edge = mc.search_xy > 2 * res and max(dx, dy) > mc.search_xy - res
    th_edge = mc.search_theta > 2 * dth and dt > mc.search_theta - dth
    return xy_edge or th_edge
