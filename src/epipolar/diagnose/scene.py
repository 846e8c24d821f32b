"""Scene structure: planar / rotation-only (model competition), cheirality, parallax, pose uncertainty."""

from __future__ import annotations

import math

from epipolar.config import DiagnosisOptions
from epipolar.diagnose.calibration import SIGNIFICANCE
from epipolar.results import Reason


def homography(m: dict, calibrated: bool, opts: DiagnosisOptions) -> Reason:
    """H beside F / E: is the scene a plane (or the camera rotation-only)?

    Planar when H keeps more than ``max_h_inlier_ratio`` of F's inliers (never E's: they depend on K; COLMAP's
    ``max_H_inlier_ratio = 0.8``) and the one-to-one inliers clearly off H (more than
    ``off_plane_factor`` H thresholds) are fewer than ``min_inliers`` and less than
    ``max_off_plane_share`` of the inliers. On a plane every ``F = [e']x H`` fits, so F's free epipole
    (2 dof) absorbs a few stray matches off H; a real second depth layer brings as much evidence as any
    model needs (COLMAP's ``min_num_inliers = 15``) or, in a small match set, a sizable share of the
    inliers. Uncalibrated, every count is over distinctive matches (``metrics.plane_metrics``): F's
    epipole also lines up with ambiguous matches onto the copies of repeated structure (with K, a
    plane fixes E's epipole up to two solutions, so E cannot absorb them). ORB-SLAM's score ratio is
    reported beside.
    """
    ratio, off, n_off = m["h_inlier_ratio"], m.get("off_plane_share"), m.get("off_plane_inliers")
    if ratio is None:
        return Reason(
            "homography", None, opts.max_h_inlier_ratio, None, "Skipped: no homography was fitted.", "warn"
        )
    score, ambiguous = m.get("h_score_ratio"), m.get("ambiguous_inliers")
    extra = ""
    if ambiguous:
        extra = f" ({ambiguous} ambiguous ones, ratio test above {opts.ambiguous_ratio:g}, left out)"
    extra += "" if off is None else f"; {n_off} one-to-one inliers ({off:.1%}) lie clearly off it"
    extra += "" if score is None else f"; ORB-SLAM score ratio {score:.2f}"
    planar = ratio > opts.max_h_inlier_ratio and (
        n_off is None or (n_off < opts.min_inliers and (off or 0.0) < opts.max_off_plane_share)
    )
    if not planar:
        return Reason(
            "homography",
            ratio,
            opts.max_h_inlier_ratio,
            True,
            f"A homography keeps {ratio:.0%} of the inliers{extra}: the scene has depth.",
            severity="warn",
        )
    # Planar scenes make F ill-posed (Hartley & Zisserman 11.9). E survives a plane only through points
    # off it (a perfect plane leaves the two-fold ambiguity of Longuet-Higgins 1986): when the points
    # that decide between E's motion and the other plane solution side with E beyond chance, the
    # ambiguity is resolved (plane_choice); otherwise a calibrated pair is weak. rotation_only then
    # decides whether t exists.
    if calibrated and plane_choice_resolved(m):
        for_e, other, angle = m["plane_points_for_e"], m["plane_points_for_other"], m["plane_other_angle_deg"]
        return Reason(
            "homography",
            ratio,
            opts.max_h_inlier_ratio,
            True,
            f"A homography keeps {ratio:.0%} of the inliers{extra}: nearly planar, but {for_e} points "
            f"off the plane fit E's motion and miss the other plane solution ({angle:.0f} deg away), "
            f"{other} the reverse: more than {SIGNIFICANCE:g} sd above a coin toss, so the two-fold "
            "plane ambiguity is resolved in E's favour.",
            severity="warn",
        )
    if calibrated:
        severity = "warn"
        consequence = "the translation direction is ambiguous (two-fold plane ambiguity)."
    else:
        severity, consequence = "fail", "F is ill-posed."
    return Reason(
        "homography",
        ratio,
        opts.max_h_inlier_ratio,
        False,
        f"A homography keeps {ratio:.0%} of the inliers{extra} (fewer than {opts.min_inliers} and "
        f"{opts.max_off_plane_share:.0%}): the scene is (nearly) planar or the camera only rotated; "
        f"{consequence}",
        severity=severity,
    )


def depth_coverage(m: dict, calibrated: bool, depth_shown: bool | None, opts: DiagnosisOptions) -> Reason:
    """Uncalibrated, with depth shown (``depth_shown``: the homography check passed): does the
    parallax that fixes F's epipole cover the image?

    ``F = [e']x H`` for the plane H: the plane's inliers fit every epipole, so e' rests on the
    inliers clearly off H alone (``off_plane_inliers``), each of them a line through e' (the
    plane-plus-parallax of Irani & Anandan 1998). Taken from one small region those lines meet at a
    narrow angle, so e' is fixed less well along them, and F is extrapolated from that region to the
    rest of the image however well its inliers fit: the reason ``coverage`` gives for clustered
    inliers, asked of the inliers that fix the epipole (benchmarks/depth_coverage.py: on synthetic
    planes with 30 off-plane points at 0.3 px, a 120 px patch leaves the epipole 3x further off than
    the same points spread out, median 0.34 against 0.12 deg, over 2 deg on 3 scenes of 10 against
    1). A compact real second layer is therefore weak, never planar.
    The off-plane inliers' convex hull (the worse image) must cover at least ``min_hull_area_share``
    of the image, the bound the ``coverage`` check puts on all inliers. With K the plane fixes E up
    to two solutions (Longuet-Higgins 1986) and the points off it only choose between them
    (``plane_choice``): skipped.
    """
    share, n_off = m.get("off_plane_hull_share"), m.get("off_plane_inliers")
    bound = opts.min_hull_area_share
    if calibrated or depth_shown is not True or share is None:
        why = (
            "with K the plane fixes E's epipole"
            if calibrated
            else "the scene is planar or no homography was fitted"
            if depth_shown is not True
            else "fewer than 3 inliers lie clearly off the plane"
        )
        return Reason("depth_coverage", share, bound, None, f"Skipped: {why}.", severity="warn")
    text = (
        f"The {n_off} inliers clearly off the plane, which alone fix F's epipole, span a convex hull of "
        f"{share:.1%} of the image (worse image; bound {bound:.0%})"
    )
    if share >= bound:
        return Reason("depth_coverage", share, bound, True, text + ".", severity="warn")
    return Reason(
        "depth_coverage",
        share,
        bound,
        False,
        text + ": the epipole rests on the parallax of one small region; lines from there meet at a "
        "narrow angle, and F is extrapolated to the rest of the image.",
        severity="warn",
    )


def plane_choice_resolved(m: dict) -> bool:
    """The points deciding between E's motion and the other plane solution side with E (sign test).

    Each deciding point (``plane_choice``) would side with either motion with probability 1/2 if
    nothing but noise and wrong matches lay off the plane: E's count must exceed the other's by
    ``SIGNIFICANCE`` standard deviations of that binomial, ``sqrt(n)`` for n deciding points.
    """
    for_e, other = m.get("plane_points_for_e"), m.get("plane_points_for_other")
    if for_e is None or other is None or for_e + other == 0:
        return False
    return for_e - other >= SIGNIFICANCE * math.sqrt(for_e + other)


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
    # Rotation-only: H is K2 R K1^-1 itself, or the E pose has no parallax. An undetermined translation
    # counts only when the parallax is unknown: with the points' rays well apart (parallax above the
    # bound) the camera did translate, and an uncertain t is a weak pose (pose_uncertainty), not a pan.
    rotation = (
        dev <= opts.max_rotation_homography_deviation
        or (parallax is not None and parallax < opts.min_parallax_deg)
        or (parallax is None and tstd is not None and tstd > opts.max_translation_std_deg)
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


def viewpoint(m: dict, calibrated: bool, opts: DiagnosisOptions) -> Reason:
    """An implausibly large parallax: the median inlier seen under a viewpoint change no descriptor survives.

    The triangulation angle of a point is the angle between its two viewing rays, i.e. how much the
    view of its surface patch changed. SIFT-like descriptors match up to about 60 deg of viewpoint
    change (Morel & Yu 2009, ASIFT: transition tilt about 2; Mikolajczyk et al. 2005: matching collapses
    past 50-60 deg on the graffiti wall). A median inlier beyond that means the inliers are wrong
    matches that happen to fit the pose, and the pose is wrong.
    """
    median = m.get("median_triangulation_angle_deg")
    limit = opts.max_median_triangulation_angle_deg
    if not calibrated or median is None:
        return Reason("viewpoint", None, limit, None, "Skipped: needs a calibrated pose.", "fail")
    ok = median <= limit
    text = f"Median triangulation angle {median:.1f} deg" + (
        "."
        if ok
        else f", above {limit:g} deg: no local descriptor matches across such a change of view, so the "
        "inliers are wrong matches and the pose is wrong."
    )
    return Reason("viewpoint", median, limit, ok, text, severity="fail")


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
    deff = m.get("pose_design_effect")
    if deff is not None and deff > 1:
        text += f" (variance x{deff:.1f}: residuals of neighbouring matches agree instead of averaging out)"
    text += "." if ok else ": the inliers do not pin the translation down."
    return Reason("pose_uncertainty", std, opts.max_translation_std_deg, ok, text, severity="warn")
