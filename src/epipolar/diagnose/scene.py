"""Scene structure: planar / rotation-only (model competition), cheirality, parallax, pose uncertainty."""

from __future__ import annotations

from epipolar.config import DiagnosisOptions
from epipolar.results import Reason


def homography(m: dict, calibrated: bool, opts: DiagnosisOptions) -> Reason:
    """H beside F / E: is the scene a plane (or the camera rotation-only)?

    Planar when H keeps more than ``max_h_inlier_ratio`` of the primary model's inliers (COLMAP's
    ``max_H_inlier_ratio = 0.8``) and fewer than ``max_off_plane_share`` of them lie clearly off H (more
    than ``off_plane_factor`` H thresholds): a real 3D scene with a dominant plane keeps such points,
    the parallax F needs. ORB-SLAM's score ratio is reported beside.
    """
    ratio, off, n_off = m["h_inlier_ratio"], m.get("off_plane_share"), m.get("off_plane_inliers")
    if ratio is None:
        return Reason(
            "homography", None, opts.max_h_inlier_ratio, None, "Skipped: no homography was fitted.", "warn"
        )
    score = m.get("h_score_ratio")
    extra = "" if off is None else f"; {n_off} inliers ({off:.1%}) lie clearly off it"
    extra += "" if score is None else f"; ORB-SLAM score ratio {score:.2f}"
    planar = ratio > opts.max_h_inlier_ratio and (off is None or off < opts.max_off_plane_share)
    if not planar:
        return Reason(
            "homography",
            ratio,
            opts.max_h_inlier_ratio,
            True,
            f"A homography keeps {ratio:.0%} of the inliers{extra}: the scene has depth.",
            severity="warn",
        )
    # Planar scenes make F ill-posed (Hartley & Zisserman 11.9). E survives a plane: with some points off
    # it the pose is determined (only a perfect plane leaves the two-fold ambiguity of Longuet-Higgins
    # 1986), so a calibrated pair is only told; rotation_only then decides whether t exists.
    if calibrated:
        severity = "warn" if (n_off or 0) < opts.min_inliers else "info"
        consequence = (
            "the translation direction is ambiguous (two-fold plane ambiguity)."
            if severity == "warn"
            else "E still holds through the points off the plane."
        )
    else:
        severity, consequence = "fail", "F is ill-posed."
    return Reason(
        "homography",
        ratio,
        opts.max_h_inlier_ratio,
        False,
        f"A homography keeps {ratio:.0%} of the inliers{extra}: the scene is (nearly) planar or the camera "
        f"only rotated; {consequence}",
        severity=severity,
    )


def rotation_only(m: dict, opts: DiagnosisOptions) -> Reason:
    """Calibrated and H keeps most inliers: is ``K2^-1 H K1`` a rotation (a panorama)?

    Asked whenever H keeps more than ``max_h_inlier_ratio`` of the inliers, even when points off H
    made the homography check pass: a rotating camera's few off-H inliers are wrong matches.
    """
    dev, parallax = m.get("rotation_homography_deviation"), m.get("parallax_deg")
    ratio = m.get("h_inlier_ratio")
    explains = ratio is not None and ratio > opts.max_h_inlier_ratio
    if not explains or dev is None:
        why = "H keeps too few of the inliers" if not explains else "needs K and a homography"
        return Reason("rotation_only", dev, opts.max_rotation_homography_deviation, None, f"Skipped: {why}.")
    tstd = m.get("translation_std_deg")
    # Rotation-only: H is K2 R K1^-1 itself, or the E pose has no parallax / no determined translation.
    rotation = (
        dev <= opts.max_rotation_homography_deviation
        or (parallax is not None and parallax < opts.min_parallax_deg)
        or (tstd is not None and tstd > opts.max_translation_std_deg)
    )
    text = (
        f"K2^-1 H K1 is {dev:.1%} from a rotation"
        + ("" if parallax is None else f" (50th-largest triangulation angle {parallax:.2f} deg")
        + ("" if tstd is None else f", translation std {tstd:.2f} deg")
        + ("" if parallax is None else ")")
    )
    if rotation:
        text += ": the camera only rotated, there is no translation to recover."
    else:
        text += ": a plane seen from two positions."
    return Reason("rotation_only", dev, opts.max_rotation_homography_deviation, not rotation, text)


def cheirality(m: dict, calibrated: bool, opts: DiagnosisOptions) -> Reason:
    share = m["in_front_share"]
    if not calibrated or share is None:
        return Reason(
            "cheirality", None, opts.min_in_front_share, None, "Skipped: needs both cameras' intrinsics."
        )
    ok = share >= opts.min_in_front_share
    if ok:
        text = f"{share:.0%} of the triangulated inliers lie in front of both cameras."
        return Reason("cheirality", share, opts.min_in_front_share, True, text)
    # A minority behind is wrong matches that happen to fit E (common along the radial epipolar lines of
    # forward motion); a majority behind means the pose itself is wrong.
    severity = "fail" if share < 0.5 else "warn"
    text = f"Only {share:.0%} of the triangulated inliers lie in front of both cameras: " + (
        "wrong intrinsics, swapped images or a wrong model."
        if severity == "fail"
        else "some inliers are wrong matches that fit E."
    )
    return Reason("cheirality", share, opts.min_in_front_share, False, text, severity=severity)


def parallax(m: dict, calibrated: bool, opts: DiagnosisOptions) -> Reason:
    """ORB-SLAM's initialization test: the 50th-largest triangulation angle must exceed 1 degree."""
    angle, median = m["parallax_deg"], m["median_triangulation_angle_deg"]
    if not calibrated or angle is None:
        return Reason(
            "parallax", None, opts.min_parallax_deg, None, "Skipped: needs both cameras' intrinsics.", "warn"
        )
    ok = angle >= opts.min_parallax_deg
    text = f"50th-largest triangulation angle {angle:.2f} deg (median {median:.2f} deg)" + (
        "." if ok else f", below {opts.min_parallax_deg:g} deg: too little parallax to trust the translation."
    )
    return Reason("parallax", angle, opts.min_parallax_deg, ok, text, severity="warn")


def pose_uncertainty(m: dict, calibrated: bool, opts: DiagnosisOptions) -> Reason:
    std = m.get("translation_std_deg")
    if not calibrated or std is None:
        return Reason(
            "pose_uncertainty",
            None,
            opts.max_translation_std_deg,
            None,
            "Skipped: needs a calibrated pose.",
            "warn",
        )
    rot = m.get("rotation_std_deg")
    ok = std <= opts.max_translation_std_deg
    text = (
        f"First-order standard deviation of the translation direction {std:.2f} deg, rotation {rot:.2f} deg"
    )
    text += "." if ok else ": the inliers do not pin the translation down."
    return Reason("pose_uncertainty", std, opts.max_translation_std_deg, ok, text, severity="warn")
