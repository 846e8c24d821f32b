"""Evidence checks: enough matches, a model, motion (identical images, watermarks), enough inliers."""

from __future__ import annotations

from epipolar.config import DiagnosisOptions
from epipolar.results import ModelFit, Reason


def enough_matches(m: dict, opts: DiagnosisOptions) -> Reason:
    n = m["num_matches"]
    ok = n >= opts.min_matches
    text = f"{n} putative matches" + (
        "." if ok else f"; at least {opts.min_matches} are needed for any two-view model."
    )
    return Reason("enough_matches", n, opts.min_matches, ok, text)


def model_found(fit: ModelFit) -> Reason:
    text = (
        f"{fit.kind} estimated by {fit.backend}."
        if fit.ok
        else f"No {fit.kind} could be estimated: {fit.message}."
    )
    return Reason("model_found", None, None, fit.ok, text)


def motion(m: dict, opts: DiagnosisOptions) -> Reason:
    flow = m["median_flow_px"]
    ok = flow is not None and flow >= opts.min_median_flow_px
    text = (
        f"Median match displacement {flow:.2f} px."
        if ok
        else f"Median match displacement is {flow:.2f} px: the images are the same view; no geometry can be "
        "recovered."
    )
    return Reason("motion", flow, opts.min_median_flow_px, ok, text)


def watermark(m: dict, opts: DiagnosisOptions) -> Reason:
    """Stationary matches along the border: a static overlay (logo, timestamp) matched to itself.

    COLMAP's test (TwoViewGeometryOptions: watermark_border_size 0.1, watermark_min_inlier_ratio 0.7,
    4 px): its WATERMARK label needs most border matches to be explained by (almost) no motion.
    """
    share, n = m.get("border_stationary_share"), m.get("border_matches", 0)
    if share is None or n < opts.min_inliers:
        return Reason(
            "watermark",
            share,
            opts.watermark_min_share,
            None,
            f"Skipped: {n} matches in the image border, too few to test for a static overlay.",
            severity="fail",
        )
    ok = share < opts.watermark_min_share
    text = (
        f"{share:.0%} of the {n} border matches are stationary."
        if ok
        else f"{share:.0%} of the {n} border matches do not move: a static overlay (watermark, timestamp, "
        "vignette) is matched to itself."
    )
    return Reason("watermark", share, opts.watermark_min_share, ok, text)


def enough_inliers(m: dict, opts: DiagnosisOptions) -> Reason:
    """Under ``min_inliers`` no evidence (fail); under ``weak_inliers`` flaky (warn) unless the pose
    covariance is known: then ``pose_uncertainty`` measures whether the inliers pin the pose down."""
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
    if not ok and m.get("translation_std_deg") is not None:
        text = f"{n} inliers; whether they fix the pose is the pose uncertainty's check."
        return Reason("enough_inliers", n, opts.min_inliers, True, text, severity="warn")
    text = f"{n} inliers." if ok else f"Only {n} inliers (fewer than {opts.weak_inliers}): the fit is flaky."
    return Reason("enough_inliers", n, opts.weak_inliers, ok, text, severity="warn")


def inlier_ratio(m: dict, opts: DiagnosisOptions) -> Reason:
    ratio = m["inlier_ratio"]
    if ratio < opts.min_inlier_ratio:
        return Reason(
            "inlier_ratio",
            ratio,
            opts.min_inlier_ratio,
            False,
            f"Inlier ratio {ratio:.0%} is below {opts.min_inlier_ratio:.0%}: most matches disagree with the "
            "model; the images may not overlap.",
        )
    ok = ratio >= opts.weak_inlier_ratio
    text = (
        f"Inlier ratio {ratio:.0%}."
        if ok
        else f"Inlier ratio {ratio:.0%} is below {opts.weak_inlier_ratio:.0%}: many wrong matches."
    )
    return Reason("inlier_ratio", ratio, opts.weak_inlier_ratio, ok, text, severity="warn")
