"""The second attempt of ``analyze(..., retry=True)``: the option change a failed check asks for."""

from __future__ import annotations

from typing import Any

from epipolar.config import AnalyzeOptions
from epipolar.results import Diagnosis

#: Failures no option change can fix: the scene or the pair itself (choose another pair, or use H).
_SCENE = {
    "motion",
    "watermark",
    "homography",
    "rotation_only",
    "parallax",
    "prior",
    "units",
    "small_motion",
    "intrinsics",
}
_NO_RETRY = ("degenerate", "small_motion", "watermark", "no_overlap")
_RANK = {"reliable": 0, "weak": 1, "unreliable": 2}


def retry_overrides(diagnosis: Diagnosis, opts: AnalyzeOptions, matches_given: bool) -> dict[str, Any] | None:
    """Option overrides for a second attempt, or None when a retry cannot help.

    - too little evidence (matches, inliers, model, coverage, pose uncertainty): a richer detector
      (ORB -> SIFT) or twice the feature budget;
    - residuals piled up at the threshold: twice the threshold;
    - repeated texture: mutual nearest neighbours only (cross_check);
    - matching failed on textured images: a larger working side, or a looser mutual matcher.
    Scene-level failures (identical images, plane, rotation, parallax, prior) and misuse are not retried.
    """
    failed = {r.check for r in diagnosis.failed if r.severity != "info"}
    if diagnosis.configuration == "matching_failed" and not matches_given:
        return _rematch(opts) or None
    if not failed or failed & _SCENE or diagnosis.configuration in _NO_RETRY:
        return None
    # More and better-spread inliers also shrink the pose uncertainty.
    evidence = {
        "enough_matches",
        "model_found",
        "enough_inliers",
        "inlier_ratio",
        "coverage",
        "pose_uncertainty",
    }
    if failed & evidence and not matches_given:
        if opts.features == "orb":
            return {"features": "sift"}
        return {"max_features": min(2 * opts.max_features, 32000)}
    if "residuals" in failed:
        return {"threshold_px": 2.0 * opts.threshold_px}
    if "repeated_texture" in failed and not matches_given and not opts.cross_check:
        return {"cross_check": True}
    return None


def _rematch(opts: AnalyzeOptions) -> dict[str, Any]:
    """Textured images whose matching failed: more detail first, then a looser but mutual matcher.

    Each change is one the current options do not already have: full resolution with twice the
    features, else Lowe's looser 0.9 ratio with cross-check (mutual
    nearest neighbours keep it honest), else twice the features.
    """
    budget = min(2 * opts.max_features, 32000)
    if opts.max_image_side is not None:
        return {"max_image_side": None, "max_features": budget}
    if opts.ratio is not None and opts.ratio < 0.9:
        return {"ratio": 0.9, "cross_check": True}
    if budget > opts.max_features:
        return {"max_features": budget}
    return {"cross_check": True} if not opts.cross_check else {}


def better(first: Diagnosis, second: Diagnosis) -> bool:
    """The second attempt's verdict is strictly better than the first's."""
    return _RANK[second.verdict] < _RANK[first.verdict]
