"""Relative pose from a fitted E, and the triangulated inliers with their quality."""

from __future__ import annotations

import numpy as np

from epipolar.camera import Camera
from epipolar.geometry import depths, select_pose, triangulate, triangulation_angles_deg
from epipolar.results import ModelFit, Pose


def recover_pose(
    fit: ModelFit,
    pts1: np.ndarray,
    pts2: np.ndarray,
    camera1: Camera,
    camera2: Camera,
    min_angle_deg: float = 2.0,
) -> Pose | None:
    """Pose ``cam2_from_cam1`` and 3D points from an essential-matrix fit.

    Uses the backend's pose when it returned one (PoseLib refines it on the inliers); otherwise
    decomposes E and keeps the candidate with most points in front of both cameras (Hartley &
    Zisserman 9.6.3). Only E inliers are triangulated.

    Args:
        fit: ModelFit of kind "E".
        pts1, pts2: (N, 2) pixel points the fit was computed on.
        camera1, camera2: cameras of image 1 and 2.
        min_angle_deg: points with a smaller triangulation angle are not ``valid`` (their depth is
            unreliable; COLMAP uses 1.5 degrees for two-view initialization, we default a bit higher).

    Returns:
        Pose, or None when the fit has no model.
    """
    if not fit.ok or fit.matrix is None:
        return None
    indices = np.flatnonzero(fit.inliers)
    x1n = camera1.normalize(pts1[indices])
    x2n = camera2.normalize(pts2[indices])
    if fit.R is not None and fit.t is not None:
        R, t = np.array(fit.R), np.array(fit.t)
        points3d = triangulate(R, t, x1n, x2n)
        z1, z2 = depths(R, t, points3d)
        in_front = np.isfinite(points3d).all(axis=1) & (z1 > 0) & (z2 > 0)
    else:
        R, t, in_front, _ = select_pose(np.array(fit.matrix), x1n, x2n)
        points3d = triangulate(R, t, x1n, x2n)
    angles = triangulation_angles_deg(R, t, points3d)  # 0 for points at infinity
    valid = in_front & (angles >= min_angle_deg)
    return Pose(
        R=R,
        t=t,
        point_indices=indices,
        points3d=points3d,
        in_front=in_front,
        angles_deg=angles,
        valid=valid,
        min_angle_deg=float(min_angle_deg),
    )
