"""From reasons to a configuration label, a verdict and suggested actions."""

from __future__ import annotations

from epipolar.results import Action, Reason

#: What to try next for each failed check (most useful first when several fail); braces name the
#: options (``epipolar.wording`` phrases them as keyword arguments or as command-line flags).
ACTIONS: dict[str, str] = {
    "h_pose_agreement": "The E pose agrees with no homography solution: on a planar scene prefer the H pose "
    "({result.pose.alternatives}), or choose a pair with more depth variation.",
    "units": "Pass pixel coordinates and a pixel threshold ({threshold_px}); normalized coordinates never "
    "enter the API.",
    "intrinsics": "Check K: the order fx, fy, cx, cy, and that it belongs to this image size (scale K with "
    "the image).",
    "enough_matches": "Raise the feature budget ({max_features}){sift}; check that the images show the same "
    "scene.",
    "model_found": "No model was found: raise the feature budget, try another detector, or choose a pair "
    "with more overlap.",
    "motion": "The images are (nearly) identical: choose frames further apart.",
    "small_motion": "Almost nothing moves between the images: choose frames further apart.",
    "matching": "Matching failed although both images have texture: raise {max_features} or "
    "{max_image_side} (None: full resolution), or loosen the ratio test with {cross_check=True}.",
    "watermark": "Mask the static overlay (logo, timestamp, border) before matching, or crop it away.",
    "enough_inliers": "Few inliers: raise the feature budget ({max_features}){sift}.",
    "inlier_ratio": "Low inlier ratio: check that the images overlap, try a stricter ratio test "
    "({ratio}){sift}, or choose another frame pair.",
    "residuals": "Inlier residuals pile up at the threshold: undistort first if the lens is not corrected, "
    "or loosen {threshold_px} (or downscale with {max_image_side} and retry).",
    "coverage": "Inliers are clustered: raise the feature budget, or choose a pair whose overlap covers "
    "more of the images.",
    "depth_coverage": "The depth that fixes F lies in one small region: give K (the plane then fixes E), "
    "or choose a pair whose depth spreads over more of the images; use {result.H} for the plane.",
    "homography": "A homography explains the matches: use {result.H} for a planar scene or a rotation-only "
    "camera, or choose a pair with more depth variation and baseline for F / E.",
    "rotation_only": "The camera only rotated: use {result.H} (panorama stitching); a translation needs "
    "another frame pair with baseline.",
    "cheirality": "Many points lie behind a camera: check the intrinsics and that image 1 and image 2 are "
    "not swapped.",
    "parallax": "Low parallax: the translation direction is not trustworthy; choose frames further apart.",
    "viewpoint": "The inliers would need a larger change of view than descriptors survive: they are wrong "
    "matches; choose frames closer together or check that the images show the same place.",
    "pose_uncertainty": "The pose is poorly constrained: choose frames further apart, or raise the feature "
    "budget for more, better-spread inliers.",
    "e_vs_f": "E explains clearly fewer matches than F: check the intrinsics (focal lengths, principal "
    "points, image size) and undistort first.",
    "focal": "The focal length implied by F disagrees with K: check the intrinsics (units, image scaling, "
    "which camera is which).",
    "distortion": "Residuals grow with the radius: calibrate the distortion and undistort first.",
    "repeated_texture": "Repeated texture: use {cross_check=True} or a stricter {ratio}{sift}.",
    "second_motion": "A second motion is present: mask moving objects, or use the second model's inliers "
    "separately.",
    "prior": "The pose disagrees with the expected one: check the calibration, the image pairing and order.",
}


def configuration(by_check: dict[str, Reason], metrics: dict, calibrated: bool) -> str:
    def failed(name: str) -> bool:
        return name in by_check and by_check[name].passed is False

    if failed("units") or failed("enough_matches") or failed("model_found") or "model_found" not in by_check:
        return "insufficient"
    if failed("motion"):
        return "degenerate"
    if failed("watermark"):
        return "watermark"
    if failed("small_motion"):
        return "small_motion"
    if failed("matching"):
        # Textured images whose matches did not survive: the matcher failed, not the overlap.
        return "matching_failed"
    hard = [by_check.get(n) for n in ("enough_inliers", "inlier_ratio")]
    if any(r is not None and r.passed is False and r.severity == "fail" for r in hard):
        # Enough matches, but no model explains more of them than chance would: different scenes.
        return "no_overlap"
    if calibrated and failed("rotation_only"):
        return "panoramic"
    if failed("homography"):
        if (
            not calibrated
            or by_check.get("rotation_only") is None
            or by_check["rotation_only"].passed is None
        ):
            return "planar_or_panoramic"
        return "panoramic" if failed("rotation_only") else "planar"
    return "calibrated" if calibrated else "uncalibrated"


def verdict(reasons: list[Reason]) -> str:
    failed = [r for r in reasons if r.passed is False and r.severity != "info"]
    if any(r.severity == "fail" for r in failed):
        return "unreliable"
    return "weak" if failed else "reliable"


def actions(reasons: list[Reason], detector: str | None = None) -> tuple[Action, ...]:
    """What to try next, hard failures first; SIFT is suggested only when another detector ran."""
    failed = [r for r in reasons if r.passed is False]
    # Hard failures first: they decide the verdict.
    ordered = [r for r in failed if r.severity == "fail"] + [r for r in failed if r.severity == "warn"]
    # "{sift}" suggests SIFT only when another detector ran (and never for the caller's own matches).
    sift = "" if detector in ("sift", "none", None) else ", or try {features='sift'}"
    unique = dict.fromkeys(
        (ACTIONS[r.check].replace("{sift}", sift), r.check) for r in ordered if r.check in ACTIONS
    )
    return tuple(Action(check, template) for template, check in unique)
