"""Non-linear polish of any backend's model on its inliers, with PoseLib's refiners.

OpenCV's estimators stop at the best minimal (or LO) sample's model; PoseLib's robust estimators end
with a Levenberg-Marquardt refinement on the inliers (Larsson et al., PoseLib). These functions give
every backend's model that last step, so the backends differ only in how they find the inliers.
Points are (N, 2) float64 pixels (E's undistorted with the skew-free K1, K2); PoseLib's default
Cauchy loss with a 1-unit scale keeps a few wrong inliers from pulling the model.
"""

from __future__ import annotations

import numpy as np
import poselib

from epipolar.estimation.backends.poselib import pinhole_camera
from epipolar.geometry import select_pose, skew
from epipolar.geometry.homogeneous import from_homogeneous, to_homogeneous

#: Fewer inliers than this leave nothing to refine over (the minimal samples of E, F, H).
_MIN_INLIERS = {"E": 5, "F": 7, "H": 4}


def refine_pose(
    E: np.ndarray,
    R: np.ndarray | None,
    t: np.ndarray | None,
    pts1: np.ndarray,
    pts2: np.ndarray,
    K1: np.ndarray,
    K2: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Refine ``cam2_from_cam1`` on inlier pixels; the start is (R, t) or E's cheirality-selected pose.

    Args:
        E: (3, 3) essential matrix on normalized coordinates.
        R, t: the backend's pose for E, or None to decompose E (Hartley & Zisserman 9.6.3).
        pts1, pts2: (M, 2) undistorted inlier pixels; K1, K2: (3, 3) skew-free pinhole intrinsics.

    Returns:
        (R, t) with ``|t| = 1``, or None when there is too little to refine or the result is not finite.
    """
    if len(pts1) < _MIN_INLIERS["E"]:
        return None
    if R is None or t is None:
        x1n = from_homogeneous(to_homogeneous(pts1) @ np.linalg.inv(K1).T)
        x2n = from_homogeneous(to_homogeneous(pts2) @ np.linalg.inv(K2).T)
        R, t, _, _ = select_pose(E, x1n, x2n)
    start = poselib.CameraPose()
    start.R = np.asarray(R, dtype=np.float64)
    start.t = np.asarray(t, dtype=np.float64)
    pose, _ = poselib.refine_relative_pose(pts1, pts2, start, pinhole_camera(K1), pinhole_camera(K2), {})
    R, t = np.asarray(pose.R, dtype=np.float64), np.asarray(pose.t, dtype=np.float64)
    norm = np.linalg.norm(t)
    if not (np.all(np.isfinite(R)) and np.isfinite(norm) and norm > 0):
        return None
    return R, t / norm


def essential_of(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``E = [t]x R``."""
    return skew(t) @ R


def refine_fundamental(F: np.ndarray, pts1: np.ndarray, pts2: np.ndarray) -> np.ndarray | None:
    """Refine a rank-2 F on inlier pixels (PoseLib's Sampson-error refinement); None when it cannot."""
    if len(pts1) < _MIN_INLIERS["F"]:
        return None
    refined, _ = poselib.refine_fundamental(pts1, pts2, np.asarray(F, dtype=np.float64), {})
    refined = np.asarray(refined, dtype=np.float64)
    if not np.all(np.isfinite(refined)) or np.linalg.norm(refined) == 0:
        return None
    return refined


def refine_homography(H: np.ndarray, pts1: np.ndarray, pts2: np.ndarray) -> np.ndarray | None:
    """Refine H on inlier pixels (PoseLib's transfer-error refinement); None when it cannot."""
    if len(pts1) < _MIN_INLIERS["H"]:
        return None
    refined, _ = poselib.refine_homography(pts1, pts2, np.asarray(H, dtype=np.float64), {})
    refined = np.asarray(refined, dtype=np.float64)
    if not np.all(np.isfinite(refined)) or abs(np.linalg.det(refined)) < 1e-300:
        return None
    return refined
