"""The pose graph: keyframe poses tied by odometry, scan-match and loop-closure edges, solved by gtsam.

Why gtsam and not a hand-written solver: the graph is sparse non-linear least
squares on SE(2), and an incremental smoother (ISAM2) re-solves only the part a
new edge touches, so adding a keyframe costs about the same at the hundredth
keyframe as at the first, while a loop closure still moves the whole loop.
Match and loop edges may be *robust* (a Cauchy kernel on the whitened error),
so one wrong match that slipped through the checks bends the trajectory a
little instead of folding it.

This is a thin wrapper: keys are ints, poses are :class:`Pose2D`, noise is
standard deviations (x, y in metres, θ in radians, in the frame of the edge's
second pose) or a full 3×3 covariance. Nothing reaches gtsam until
:meth:`PoseGraph.optimize`.
"""

from __future__ import annotations

from typing import Sequence

import gtsam
import numpy as np

from ..drivers.types import Pose2D, wrap_angle
from .se2 import require_pose

#: the robust kernel's width, in standard deviations of the edge's noise
ROBUST_WIDTH = 2.0


def to_gtsam(pose: Pose2D) -> gtsam.Pose2:
    return gtsam.Pose2(pose.x, pose.y, pose.theta)


def from_gtsam(pose: gtsam.Pose2) -> Pose2D:
    return Pose2D(float(pose.x()), float(pose.y()), wrap_angle(float(pose.theta())))


class PoseGraph:
    """Nodes (int keys) with initial poses, prior and between edges, optimised incrementally by ISAM2."""

    def __init__(self, relinearize_threshold: float = 0.01) -> None:
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(relinearize_threshold)
        # relinearising at every update, not gtsam's default of every 10th: measured on the drifted
        # square (16 drives), every 10th saved 0.4 ms a keyframe (of 7) but let the keyframes' error
        # grow from 0.043 to 0.056 m mean (0.066 to 0.15 m worst)
        params.relinearizeSkip = 1
        self._isam = gtsam.ISAM2(params)
        self._new_factors = gtsam.NonlinearFactorGraph()
        self._new_values = gtsam.Values()
        self._keys: set[int] = set()
        self._loose: set[int] = set()           # nodes no edge touches yet
        self._estimate: dict[int, Pose2D] = {}
        self._rows = np.zeros((0, 3))                # the last estimate as gtsam gave it, by key
        self._row_keys = np.zeros(0, dtype=np.int64)
        self.edges = 0

    # -- building ---------------------------------------------------------------------
    def add_node(self, key: int, initial: Pose2D) -> None:
        """A new pose variable ``key`` starting at ``initial`` (it needs an edge before :meth:`optimize`)."""
        key = self._require_key(key)
        if key in self._keys:
            raise ValueError(f"node {key} is already in the pose graph")
        require_pose(initial, f"initial pose of node {key}")
        self._new_values.insert(key, to_gtsam(initial))
        self._keys.add(key)
        self._loose.add(key)
        self._estimate[key] = initial

    def add_prior(self, key: int, pose: Pose2D, sigmas: Sequence[float]) -> None:
        """Pin node ``key`` near ``pose`` with standard deviations (x, y, θ)."""
        self._require_node(key)
        require_pose(pose, f"prior of node {key}")
        self._new_factors.add(gtsam.PriorFactorPose2(key, to_gtsam(pose), _noise(sigmas, None)))
        self._loose.discard(key)
        self.edges += 1

    def add_between(self, a: int, b: int, delta: Pose2D, sigmas: Sequence[float] | None = None,
                    robust: bool = False, *, covariance: np.ndarray | None = None) -> None:
        """An edge saying node ``b`` is at ``delta`` in node ``a``'s frame (``a⁻¹ ∘ b``).

        Noise is ``sigmas`` (x, y, θ) or a 3×3 ``covariance`` (tangent space at ``b``);
        ``robust`` wraps it in a Cauchy kernel, for edges that may be outliers (matches).
        """
        self._require_node(a)
        self._require_node(b)
        if a == b:
            raise ValueError(f"an edge needs two different nodes, got {a} twice")
        require_pose(delta, f"edge {a} -> {b}")
        noise = _noise(sigmas, covariance)
        if robust:
            noise = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Cauchy.Create(ROBUST_WIDTH), noise)
        self._new_factors.add(gtsam.BetweenFactorPose2(a, b, to_gtsam(delta), noise))
        self._loose.difference_update((a, b))
        self.edges += 1

    # -- solving ----------------------------------------------------------------------
    def optimize(self, iterations: int = 1) -> dict[int, Pose2D]:
        """Add what was built since the last call and re-solve; every node's pose.

        ``iterations`` > 1 runs extra ISAM2 updates (relinearising), which a loop closure
        that moves the whole loop needs to converge.
        """
        if iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {iterations}")
        loose = sorted(self._loose)
        if loose:
            raise ValueError(f"the pose graph cannot be solved: node(s) {loose} have no edge "
                             "(add a prior or a between edge first)")
        try:
            self._isam.update(self._new_factors, self._new_values)
            for _ in range(iterations - 1):
                self._isam.update()
        except RuntimeError as exc:
            raise ValueError(f"the pose graph cannot be solved (is every node tied to the rest by an "
                             f"edge, and the first pinned by a prior?): {exc}") from exc
        finally:
            self._new_factors = gtsam.NonlinearFactorGraph()
            self._new_values = gtsam.Values()
        self._read_estimate(self._isam.calculateEstimate())
        return dict(self._estimate)

    def _read_estimate(self, values: gtsam.Values) -> None:
        """Every node's pose from ``values``, read in one call; a :class:`Pose2D` is made only for a
        node that moved (a keyframe's update moves the last few: the rest keep their objects, so the
        cost per update does not grow with the graph in Python)."""
        keys = np.asarray(values.keys(), dtype=np.int64)
        poses = gtsam.utilities.extractPose2(values)            # (n, 3), in the order of keys
        old = self._rows
        n_old = min(len(old), len(poses))
        same = np.zeros(len(poses), dtype=bool)
        if n_old and np.array_equal(self._row_keys[:n_old], keys[:n_old]):
            same[:n_old] = np.all(poses[:n_old] == old[:n_old], axis=1)
        for r in np.flatnonzero(~same):
            x, y, th = poses[r]
            self._estimate[int(keys[r])] = Pose2D(float(x), float(y), wrap_angle(float(th)))
        self._rows, self._row_keys = poses, keys

    def estimate(self, key: int) -> Pose2D:
        """Node ``key``'s pose as of the last :meth:`optimize` (its initial pose before one)."""
        self._require_node(key)
        return self._estimate[key]

    def __len__(self) -> int:
        return len(self._keys)

    # -- checks -------------------------------------------------------------------------
    @staticmethod
    def _require_key(key: int) -> int:
        if not isinstance(key, (int, np.integer)) or isinstance(key, bool) or key < 0:
            raise ValueError(f"node keys must be integers >= 0, got {key!r}")
        return int(key)

    def _require_node(self, key: int) -> None:
        if self._require_key(key) not in self._keys:
            raise ValueError(f"node {key} is not in the pose graph (add_node it first)")


def _noise(sigmas: Sequence[float] | None, covariance: np.ndarray | None):
    if (sigmas is None) == (covariance is None):
        raise ValueError("give the edge's noise as sigmas (x, y, theta) or a 3x3 covariance, exactly one")
    if covariance is not None:
        cov = np.asarray(covariance, dtype=np.float64)
        if cov.shape != (3, 3) or not np.all(np.isfinite(cov)) or not np.allclose(cov, cov.T):
            raise ValueError(f"covariance must be a finite symmetric 3x3 matrix, got {cov!r}")
        if np.linalg.eigvalsh(cov).min() <= 0:
            raise ValueError("covariance must be positive definite")
        return gtsam.noiseModel.Gaussian.Covariance(cov)
    sig = np.asarray(sigmas, dtype=np.float64).reshape(-1)
    if sig.shape != (3,) or not np.all(np.isfinite(sig)) or sig.min() <= 0:
        raise ValueError(f"sigmas must be three finite standard deviations > 0 (x m, y m, theta rad), got {sigmas!r}")
    return gtsam.noiseModel.Diagonal.Sigmas(sig)
