"""Metrics, configuration label, verdict, reasons and suggested actions for one image pair.

Reads what earlier steps stored (matches, fits, pose) and never re-estimates anything. Each check is
a small function returning a ``Reason``; the verdict follows from them: any failed "fail" check makes
the result unreliable, any failed "warn" check makes it weak.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from epipolar.config import DiagnosisOptions
from epipolar.features import first_occurrences
from epipolar.results import Diagnosis, Matches, ModelFit, Pose, Reason

ACTIONS: dict[str, str] = {
    "enough_matches": "Raise the feature budget (max_features) or try features='sift'; "
    "check that the images show the same scene.",
    "model_found": "No model was found: raise the feature budget, try another detector, or choose a pair "
    "with more overlap.",
    "enough_inliers": "Few inliers: raise the feature budget or try features='sift'.",
    "inlier_ratio": "Low inlier ratio: check that the images overlap, try features='sift' or a stricter "
    "ratio test, or choose another frame pair.",
    "residuals": "Inlier residuals sit close to the threshold: check for uncorrected lens distortion or "
    "loosen threshold_px.",
    "motion": "The images are (nearly) identical: choose frames further apart.",
    "homography": "A homography explains the matches: use result.H for a planar scene or a rotation-only "
    "camera, or choose a pair with more depth variation and baseline for F / E.",
    "cheirality": "Many points lie behind a camera: check the intrinsics and that image 1 and image 2 are "
    "not swapped.",
    "parallax": "Low parallax: the translation direction is not trustworthy; choose frames further apart.",
}


def compute_metrics(matches: Matches, models: Mapping[str, ModelFit], pose: Pose | None) -> dict:
    """Named numbers the checks use; all JSON-ready (None where not computable).

    Counts are over distinct correspondences (``num_duplicate_matches`` repeated rows are left out).
    Keys: num_keypoints1/2, num_matches, num_duplicate_matches, model (the primary model, "E" when
    calibrated else "F"), num_inliers, inlier_ratio, median_sampson_px, p90_sampson_px (of the primary
    model's inliers),
    num_inliers_F, num_inliers_H, h_inlier_ratio (H inliers / primary inliers), in_front_share,
    median_triangulation_angle_deg, median_flow_px (median |pts2 - pts1| over the matches).
    """
    primary = models.get("E") or models.get("F")
    # Evidence is counted over distinct correspondences: a repeated match (user input, or two keypoints
    # at one spot) would otherwise let a handful of random pairs pass the inlier gates.
    distinct = np.zeros(len(matches), dtype=bool)
    distinct[first_occurrences(matches.pts1, matches.pts2)] = True
    num_distinct = int(np.count_nonzero(distinct))
    num_inliers = 0 if primary is None else int(np.count_nonzero(primary.inliers & distinct))
    metrics: dict = {
        "num_keypoints1": matches.counts.get("keypoints1"),
        "num_keypoints2": matches.counts.get("keypoints2"),
        "num_matches": num_distinct,
        "num_duplicate_matches": len(matches) - num_distinct,
        "model": None if primary is None else primary.kind,
        "num_inliers": num_inliers,
        "inlier_ratio": num_inliers / num_distinct if num_distinct else 0.0,
        "median_sampson_px": None,
        "p90_sampson_px": None,
        "num_inliers_F": int(np.count_nonzero(models["F"].inliers & distinct)) if "F" in models else None,
        "num_inliers_H": int(np.count_nonzero(models["H"].inliers & distinct)) if "H" in models else None,
        "h_inlier_ratio": None,
        "in_front_share": None,
        "median_triangulation_angle_deg": None,
        "median_flow_px": float(np.median(np.linalg.norm((matches.pts2 - matches.pts1)[distinct], axis=1)))
        if num_distinct
        else None,
    }
    if num_inliers:
        residuals = primary.residuals[primary.inliers & distinct]
        metrics["median_sampson_px"] = float(np.median(residuals))
        metrics["p90_sampson_px"] = float(np.percentile(residuals, 90))
        if "H" in models:
            metrics["h_inlier_ratio"] = metrics["num_inliers_H"] / num_inliers
    if pose is not None and len(pose.in_front):
        metrics["in_front_share"] = pose.num_in_front / len(pose.in_front)
        if pose.num_in_front:
            metrics["median_triangulation_angle_deg"] = float(np.median(pose.angles_deg[pose.in_front]))
    return metrics


def diagnose(
    matches: Matches,
    models: Mapping[str, ModelFit],
    pose: Pose | None,
    calibrated: bool,
    options: DiagnosisOptions | None = None,
) -> Diagnosis:
    """Judge one pair: verdict, configuration, metrics, reasons, actions.

    Args:
        matches: the putative matches.
        models: fits by kind; "F" always, "E" when calibrated, "H" when fitted.
        pose: the pose recovered from E (None when uncalibrated or E failed).
        calibrated: both cameras were known.
        options: check thresholds.
    """
    opts = options or DiagnosisOptions()
    metrics = compute_metrics(matches, models, pose)
    primary = models.get("E") or models.get("F")
    threshold = primary.threshold_px if primary is not None else None
    reasons: list[Reason] = [_enough_matches(metrics, opts)]
    if reasons[0].passed and primary is not None:
        reasons.append(_model_found(primary))
    if all(r.passed for r in reasons):
        reasons += [
            _motion(metrics, opts),
            _enough_inliers(metrics, opts),
            _inlier_ratio(metrics, opts),
            _residuals(metrics, threshold, opts),
            _homography(metrics, calibrated, pose, opts),
            _cheirality(metrics, calibrated, opts),
            _parallax(metrics, calibrated, opts),
        ]
    configuration = _configuration(reasons, metrics, calibrated, opts)
    failed = [r for r in reasons if r.passed is False]
    if any(r.severity == "fail" for r in failed):
        verdict = "unreliable"
    elif failed:
        verdict = "weak"
    else:
        verdict = "reliable"
    actions = tuple(dict.fromkeys(ACTIONS[r.check] for r in failed if r.check in ACTIONS))
    return Diagnosis(verdict, configuration, metrics, tuple(reasons), actions)


def _configuration(reasons, metrics, calibrated, opts) -> str:
    by_check = {r.check: r for r in reasons}
    if (
        not by_check["enough_matches"].passed
        or not by_check.get("model_found", by_check["enough_matches"]).passed
    ):
        return "insufficient"
    if by_check["motion"].passed is False:
        return "degenerate"
    if by_check["enough_inliers"].severity == "fail" and by_check["enough_inliers"].passed is False:
        return "insufficient"
    if by_check["homography"].passed is False:
        angle = metrics["median_triangulation_angle_deg"]
        if not calibrated or angle is None:
            return "planar_or_panoramic"
        return "panoramic" if angle < opts.min_median_triangulation_angle_deg else "planar"
    return "calibrated" if calibrated else "uncalibrated"


def _enough_matches(m, opts) -> Reason:
    n = m["num_matches"]
    ok = n >= opts.min_matches
    text = f"{n} putative matches" + (
        "." if ok else f"; at least {opts.min_matches} are needed for any two-view model."
    )
    return Reason("enough_matches", n, opts.min_matches, ok, text)


def _model_found(fit: ModelFit) -> Reason:
    text = (
        f"{fit.kind} estimated by {fit.backend}."
        if fit.ok
        else f"No {fit.kind} could be estimated: {fit.message}."
    )
    return Reason("model_found", None, None, fit.ok, text)


def _motion(m, opts) -> Reason:
    flow = m["median_flow_px"]
    ok = flow is not None and flow >= opts.min_median_flow_px
    text = (
        f"Median match displacement {flow:.2f} px."
        if ok
        else f"Median match displacement is {flow:.2f} px: the images are the same view (or a static overlay "
        "dominates); no geometry can be recovered."
    )
    return Reason("motion", flow, opts.min_median_flow_px, ok, text)


def _enough_inliers(m, opts) -> Reason:
    n = m["num_inliers"]
    if n < opts.min_inliers:
        return Reason(
            "enough_inliers",
            n,
            opts.min_inliers,
            False,
            f"Only {n} inliers: a model fits that many random matches, so they prove nothing.",
        )
    ok = n >= opts.weak_inliers
    text = f"{n} inliers." if ok else f"Only {n} inliers (fewer than {opts.weak_inliers}): the fit is flaky."
    return Reason("enough_inliers", n, opts.weak_inliers, ok, text, severity="warn")


def _inlier_ratio(m, opts) -> Reason:
    ratio = m["inlier_ratio"]
    if ratio < opts.min_inlier_ratio:
        return Reason(
            "inlier_ratio",
            ratio,
            opts.min_inlier_ratio,
            False,
            f"Inlier ratio {ratio:.0%} is below {opts.min_inlier_ratio:.0%}: most matches disagree "
            "with the model.",
        )
    ok = ratio >= opts.weak_inlier_ratio
    text = (
        f"Inlier ratio {ratio:.0%}."
        if ok
        else f"Inlier ratio {ratio:.0%} is below {opts.weak_inlier_ratio:.0%}: many wrong matches."
    )
    return Reason("inlier_ratio", ratio, opts.weak_inlier_ratio, ok, text, severity="warn")


def _residuals(m, threshold, opts) -> Reason:
    median = m["median_sampson_px"]
    if median is None or threshold is None:
        return Reason("residuals", None, None, None, "No inliers to measure residuals on.", severity="warn")
    share = median / threshold
    ok = share <= opts.max_median_residual_share
    text = (
        f"Median Sampson distance of inliers {median:.2f} px ({share:.0%} of the {threshold:g} px threshold)."
        if ok
        else f"Median Sampson distance {median:.2f} px is {share:.0%} of the {threshold:g} px threshold: "
        "the threshold is too tight or the model does not fit."
    )
    return Reason("residuals", share, opts.max_median_residual_share, ok, text, severity="warn")


def _homography(m, calibrated, pose, opts) -> Reason:
    ratio = m["h_inlier_ratio"]
    if ratio is None:
        return Reason(
            "homography",
            None,
            opts.max_h_inlier_ratio,
            None,
            "Skipped: no homography was fitted.",
            severity="warn",
        )
    ok = ratio <= opts.max_h_inlier_ratio
    if ok:
        return Reason(
            "homography",
            ratio,
            opts.max_h_inlier_ratio,
            True,
            f"A homography explains {ratio:.0%} of the inliers: the scene has depth.",
            severity="warn",
        )
    # Planar scenes make F ill-posed (Hartley & Zisserman 11.9); E from five points survives a plane
    # but a rotation-only camera has no translation to recover at all.
    severity = "warn" if calibrated and pose is not None else "fail"
    return Reason(
        "homography",
        ratio,
        opts.max_h_inlier_ratio,
        False,
        f"A homography explains {ratio:.0%} of the inliers: the scene is planar or the camera only "
        "rotated, so F / the translation direction are ill-posed.",
        severity=severity,
    )


def _cheirality(m, calibrated, opts) -> Reason:
    share = m["in_front_share"]
    if not calibrated or share is None:
        return Reason(
            "cheirality", None, opts.min_in_front_share, None, "Skipped: needs both cameras' intrinsics."
        )
    ok = share >= opts.min_in_front_share
    text = (
        f"{share:.0%} of triangulated inliers lie in front of both cameras."
        if ok
        else f"Only {share:.0%} of triangulated inliers lie in front of both cameras."
    )
    return Reason("cheirality", share, opts.min_in_front_share, ok, text)


def _parallax(m, calibrated, opts) -> Reason:
    angle = m["median_triangulation_angle_deg"]
    if not calibrated or angle is None:
        return Reason(
            "parallax",
            None,
            opts.min_median_triangulation_angle_deg,
            None,
            "Skipped: needs both cameras' intrinsics.",
            severity="warn",
        )
    ok = angle >= opts.min_median_triangulation_angle_deg
    text = (
        f"Median triangulation angle {angle:.1f} deg."
        if ok
        else f"Median triangulation angle {angle:.2f} deg is below "
        f"{opts.min_median_triangulation_angle_deg:g} deg: too little parallax."
    )
    return Reason("parallax", angle, opts.min_median_triangulation_angle_deg, ok, text, severity="warn")
