"""Every robust two-view estimate in one place.

- ``backends/``: the robust estimators behind one interface (PoseLib, OpenCV USAC / RANSAC, ``auto``)
  and their registry ``BACKENDS``; ``refine``: PoseLib's non-linear refinement for models a backend
  did not refine itself.
- ``fits``: ``fit_fundamental`` / ``fit_essential`` / ``fit_homography`` validate the input, refuse
  degenerate point sets, call a backend and score its models with our own residuals (``ModelFit``).
- ``pose_recovery``: ``recover_pose`` turns an E fit into a ``Pose`` with triangulated inliers.
- ``estimators``: the public ``estimate_pose`` / ``estimate_fundamental`` for correspondences the
  caller already has, with the warnings that make a found model doubtful.

``analyze`` runs the same fits. Conventions: docs/conventions.md.
"""

from epipolar.estimation.backends import BACKENDS, DEFAULT_BACKEND, Backend, RansacSettings, RawFit
from epipolar.estimation.estimators import (
    FundamentalEstimate,
    PoseEstimate,
    estimate_fundamental,
    estimate_pose,
)
from epipolar.estimation.fits import (
    MIN_POINTS,
    degeneracy,
    failed_fit,
    fit_essential,
    fit_fundamental,
    fit_homography,
    get_backend,
)
from epipolar.estimation.pose_recovery import recover_pose

__all__ = [
    "BACKENDS",
    "DEFAULT_BACKEND",
    "MIN_POINTS",
    "Backend",
    "FundamentalEstimate",
    "PoseEstimate",
    "RansacSettings",
    "RawFit",
    "degeneracy",
    "estimate_fundamental",
    "estimate_pose",
    "failed_fit",
    "fit_essential",
    "fit_fundamental",
    "fit_homography",
    "get_backend",
    "recover_pose",
]
