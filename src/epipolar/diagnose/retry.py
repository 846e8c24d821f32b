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
    "depth_coverage",
    "parallax",
    "prior",
    "units",
    "small_motion",
    "intrinsics",
}
#: Configurations no option change fixes ("no_overlap" only the learned matcher may revisit).
_NO_RETRY = ("degenerate", "small_motion", "watermark")
_RANK = {"reliable": 0, "weak": 1, "unreliable": 2}


def retry_overrides(diagnosis: Diagnosis, opts: AnalyzeOptions, matches_given: bool) -> dict[str, Any] | None:
    """Option overrides for a second attempt, or None when a retry cannot help.

    - matching failed on textured images: a larger working side, or a looser mutual matcher (the
      classical change the options lack; the learned matcher when there is none left);
    - too little evidence (matches, inliers, model, coverage, pose uncertainty) with ORB: SIFT;
    - too little evidence with SIFT / AKAZE, or inliers past the viewpoint change a descriptor
      survives: the learned matcher (the ``learned`` preset) when the extra is installed;
    - otherwise too little evidence: twice the feature budget;
    - residuals piled up at the threshold: twice the threshold;
    - repeated texture: mutual nearest neighbours only (cross_check).
    Scene-level failures (identical images, plane, rotation, parallax, prior, a K that cannot be
    right) and misuse are not retried; nor is "no overlap", except by the learned matcher.
    """
    failed = {r.check for r in diagnosis.failed if r.severity != "info"}
    learned = _learned_matcher(opts) if not matches_given else None
    if diagnosis.configuration == "matching_failed" and not matches_given:
        return _rematch(opts) or learned or None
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
    thin = bool(failed & evidence) and not matches_given
    if thin and opts.features == "orb" and diagnosis.configuration != "no_overlap":
        return {"features": "sift"}
    if learned is not None and failed & (evidence | {"viewpoint"}):
        return learned  # "no overlap" judged from classical matches may be failed matching: try it
    if diagnosis.configuration == "no_overlap":
        return None
    if thin:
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


def _learned_matcher(opts: AnalyzeOptions) -> dict[str, Any] | None:
    """The ``learned`` preset's features, budget and resolution, when the extra is there and not yet used."""
    from epipolar.config import PRESETS
    from epipolar.features import DETECTORS
    from epipolar.learned import available

    if DETECTORS[opts.features].learned is not None or not available():
        return None
    preset = PRESETS["learned"]
    return {
        "features": preset.features,
        "max_features": preset.max_features,
        "max_image_side": preset.max_image_side,
    }


def better(first: Diagnosis, second: Diagnosis) -> bool:
    """The second attempt's verdict is strictly better than the first's."""
    return _RANK[second.verdict] < _RANK[first.verdict]
