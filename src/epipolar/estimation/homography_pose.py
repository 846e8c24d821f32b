"""Pose from a plane-induced homography, and model switching on planar scenes.

On a plane E is ill-posed (Hartley & Zisserman 11.9) and the guide switches to a homography-based
motion model. ``K2^-1 H K1 = R + t n^T / d`` has up to four decompositions (Faugeras & Lustman 1988,
``cv2.decomposeHomographyMat``); the physically possible ones put the points on the plane in front of
both cameras and both cameras on the plane's visible side (Malis & Vargas 2007, INRIA RR-6303, the
"reference point visibility" test). One or two survive: two is the two-fold plane ambiguity.

``apply_plane_model`` runs after ``diagnose``: when the diagnosis finds a dominant plane it fills
``Pose.alternatives``, adds the ``h_pose_agreement`` reason (does E's pose agree with one of them?) and,
when E agrees with none and exactly one H solution survives, returns the H pose (``Pose.model == "H"``).
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from epipolar.camera import Camera
from epipolar.config import DiagnosisOptions
from epipolar.estimation.pose_recovery import pose_from_rays
from epipolar.geometry import rotation_error_deg, to_homogeneous, translation_error_deg
from epipolar.results import Diagnosis, Matches, ModelFit, PlanePose, Pose, Reason

#: Configurations in which the diagnosis found a dominant plane (or a rotation, H = K2 R K1^-1).
PLANAR_CONFIGURATIONS = ("planar", "planar_or_panoramic", "panoramic")
#: The E pose and an H solution agree when their angle is within this many standard deviations of
#: the difference: both poses come from the same inliers with about the same first-order noise
#: (``diagnosis.metrics["rotation_std_deg"]`` / ``["translation_std_deg"]``), so the difference has
#: ``sqrt(2)`` times that std, and 3 std leaves a 0.3 % false alarm rate for Gaussian noise.
AGREEMENT_SIGMAS = 3.0 * np.sqrt(2.0)
#: Floor of the agreement bound (deg): noise-free data gives a zero std, and two SVD-based
#: decompositions of the same geometry still differ by rounding.
MIN_AGREEMENT_DEG = 0.1


def plane_poses(
    fit: ModelFit,
    pts1: np.ndarray,
    pts2: np.ndarray,
    camera1: Camera,
    camera2: Camera,
    min_share: float = DiagnosisOptions().min_in_front_share,
) -> tuple[PlanePose, ...]:
    """The physically possible decompositions of a homography fit, best supported first.

    Args:
        fit: ModelFit of kind "H" (pixels of image 1 to image 2).
        pts1, pts2: (N, 2) pixel points the fit was computed on.
        camera1, camera2: the cameras (distortion is removed before decomposing).
        min_share: share of the H inliers that must lie on the plane in front of both cameras (the
            cheirality check's ``min_in_front_share``: the few wrong matches H keeps may fail it, the
            true motion's points may not).

    Returns:
        Zero, one or two ``PlanePose`` (``cam2_from_cam1``); a solution survives when at least
        ``min_share`` of the H inliers lie on the plane in front of both cameras and camera 2 sees the
        plane's front (``d2 > 0``).
    """
    if not fit.ok or fit.matrix is None:
        return ()
    rows = np.flatnonzero(fit.inliers)
    if rows.size < 4:
        return ()
    x1 = to_homogeneous(camera1.normalize(pts1[rows]))
    x2 = to_homogeneous(camera2.normalize(pts2[rows]))
    Hn = _euclidean_homography(fit.matrix, x1, x2, camera1, camera2)
    if Hn is None:
        return ()
    try:
        count, rotations, translations, normals = cv2.decomposeHomographyMat(Hn, np.eye(3))
    except cv2.error:
        return ()
    survivors = []
    for k in range(count):
        R, t, n = rotations[k], translations[k].reshape(3), normals[k].reshape(3)
        support = _visible_support(R, t, n, x1)
        if support >= min_share * rows.size and 1.0 + (R @ n) @ t > 0:
            norm = float(np.linalg.norm(t))
            unit = t / norm if norm > 0 else np.zeros(3)
            survivors.append(PlanePose(R, unit, n / np.linalg.norm(n), norm, support))
    return tuple(sorted(survivors, key=lambda p: -p.support))


def _euclidean_homography(H, x1, x2, camera1: Camera, camera2: Camera) -> np.ndarray | None:
    """``K2^-1 H K1`` scaled to unit middle singular value (then it is ``R + t n^T / d`` exactly).

    With lens distortion the pixel H is not a homography of the rays: refit it by least squares on the
    undistorted inlier rays instead (the DLT on the inliers, no new RANSAC).
    """
    if camera1.has_distortion or camera2.has_distortion:
        Hn, _ = cv2.findHomography(x1[:, :2], x2[:, :2], 0)
    else:
        Hn = np.linalg.inv(camera2.K) @ np.asarray(H) @ camera1.K
    if Hn is None or not np.isfinite(Hn).all():
        return None
    s = np.linalg.svd(Hn, compute_uv=False)
    if s[1] <= 0:
        return None
    Hn = Hn / s[1]
    # The sign making x2 ~ +Hn x1 for the rays (positive depth ratio), as the decomposition assumes.
    if np.median(np.sum((x1 @ Hn.T) * x2, axis=1)) < 0:
        Hn = -Hn
    return Hn


def _visible_support(R: np.ndarray, t: np.ndarray, n: np.ndarray, x1: np.ndarray) -> int:
    """Rays of camera 1 that hit the plane ``n^T X = 1`` in front of camera 1 and of camera 2."""
    nx = x1 @ n
    front = nx > 0
    X1 = x1[front] / nx[front, None]  # on the plane, depth 1 / (n^T x1)
    z2 = (X1 @ R.T + t)[:, 2]
    return int(np.count_nonzero(z2 > 0))


def with_angles(alternatives: tuple[PlanePose, ...], pose: Pose | None, rotation_only: bool):
    """The alternatives with ``angle_to_e_deg`` filled in against the E pose."""
    if pose is None:
        return alternatives
    out = []
    for alt in alternatives:
        angle = rotation_error_deg(alt.R, pose.R)
        if not rotation_only and np.any(alt.t):
            angle = max(angle, translation_error_deg(alt.t, pose.t, up_to_sign=False))
        out.append(replace(alt, angle_to_e_deg=float(angle)))
    return tuple(out)


def h_pose_agreement(
    alternatives: tuple[PlanePose, ...], metrics: dict, has_e_pose: bool, opts: DiagnosisOptions
) -> Reason:
    """Does the E pose agree with one of the homography solutions (within the bound of the noise)?

    The bound is ``AGREEMENT_SIGMAS`` first-order standard deviations of the E pose (the larger of
    rotation and translation), at least ``MIN_AGREEMENT_DEG``. An E pose whose std exceeds
    ``max_translation_std_deg`` is too loose for the comparison to mean anything: skipped.
    """
    if not alternatives:
        text = "Skipped: no homography decomposition puts the plane in front of both cameras."
        return Reason("h_pose_agreement", None, None, None, text, "warn")
    if not has_e_pose:
        return Reason("h_pose_agreement", None, None, None, "Skipped: there is no E pose to compare.", "warn")
    stds = [metrics.get("rotation_std_deg"), metrics.get("translation_std_deg")]
    sigma = max((s for s in stds if s is not None), default=None)
    best = min(a.angle_to_e_deg for a in alternatives)
    if sigma is None or sigma > opts.max_translation_std_deg:
        shown = "unknown" if sigma is None else f"{sigma:.2f} deg"
        text = (
            f"Skipped: the E pose's standard deviation ({shown}) "
            f"is above {opts.max_translation_std_deg:g} deg, too loose to compare with the "
            f"{len(alternatives)} homography solution(s) (nearest {best:.2f} deg)."
        )
        return Reason("h_pose_agreement", best, None, None, text, "warn")
    bound = float(max(AGREEMENT_SIGMAS * sigma, MIN_AGREEMENT_DEG))
    ok = best <= bound
    text = (
        f"The E pose is {best:.2f} deg from the nearest of {len(alternatives)} homography solution(s) "
        f"(bound {bound:.2f} deg = {AGREEMENT_SIGMAS:.1f} x its std {sigma:.2f} deg)"
    )
    if ok and len(alternatives) == 2:
        text += (
            ": E and H tell the same motion, but two plane solutions fit equally well, so the plane alone "
            "cannot confirm which one E chose."
        )
        return Reason("h_pose_agreement", best, bound, ok, text, severity="warn")
    text += (
        ": E and H tell the same motion."
        if ok
        else ": E and H disagree, so the E pose is not supported by the plane."
    )
    return Reason("h_pose_agreement", best, bound, ok, text, severity="warn")


def pose_from_plane(
    alt: PlanePose, fit: ModelFit, pts1, pts2, camera1: Camera, camera2: Camera, min_angle_deg: float
) -> Pose:
    """A ``Pose`` (``model == "H"``) from one homography solution, triangulating the H inliers."""
    indices = np.flatnonzero(fit.inliers)
    x1n, x2n = camera1.normalize(pts1[indices]), camera2.normalize(pts2[indices])
    return pose_from_rays(np.array(alt.R), np.array(alt.t), indices, x1n, x2n, min_angle_deg, model="H")


def dominant_plane(diagnosis: Diagnosis) -> bool:
    """The diagnosis found a plane (or a rotation): the configuration says so or the H check failed."""
    h = diagnosis.reason("homography")
    return diagnosis.configuration in PLANAR_CONFIGURATIONS or (h is not None and h.passed is False)


def apply_plane_model(
    matches: Matches,
    models: dict[str, ModelFit],
    pose: Pose | None,
    diagnosis: Diagnosis,
    camera1: Camera | None,
    camera2: Camera | None,
    min_angle_deg: float,
    opts: DiagnosisOptions,
) -> tuple[Pose | None, Diagnosis]:
    """The pose and diagnosis of a calibrated planar pair with the homography model weighed in.

    Unchanged when uncalibrated, without an H fit, or when the diagnosis found no dominant plane.
    Otherwise the pose carries the surviving H solutions, the diagnosis gains ``h_pose_agreement``
    (its verdict and actions recomputed), and the pose switches to H (``model == "H"``) when E's pose
    agrees with none of them (or there is none) and exactly one H solution survives.
    """
    from epipolar.diagnose.decision import actions, verdict

    fit = models.get("H")
    if camera1 is None or camera2 is None or fit is None or not dominant_plane(diagnosis):
        return pose, diagnosis
    rotation_only = diagnosis.configuration == "panoramic"
    found = plane_poses(fit, matches.pts1, matches.pts2, camera1, camera2, opts.min_in_front_share)
    alternatives = with_angles(found, pose, rotation_only)
    reason = h_pose_agreement(alternatives, diagnosis.metrics, pose is not None, opts)
    if reason.passed is not True and len(alternatives) == 1 and not rotation_only:
        pose = pose_from_plane(
            alternatives[0], fit, matches.pts1, matches.pts2, camera1, camera2, min_angle_deg
        )
        reason = replace(reason, message=reason.message + " The pose is taken from H (the one solution).")
    if pose is not None:
        pose = replace(pose, alternatives=alternatives)
    reasons = [*diagnosis.reasons, reason]
    return pose, replace(
        diagnosis,
        verdict=verdict(reasons),
        reasons=tuple(reasons),
        actions=actions(reasons, matches.detector),
    )
